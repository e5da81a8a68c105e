// The one parallel loop of the CPU build (pbrt's ParallelFor): kernels are
// written as functions of an index and handed to parallel_for, which runs them
// on OpenMP threads; the CUDA build launches the same functions on the GPU.
#pragma once
#include <cstdint>
#include <utility>

#include <omp.h>

namespace neb {

inline int thread_count() { return omp_get_max_threads(); }

// Runs body(i) for i in [0, n) with dynamic scheduling in chunks of `grain`.
template <class Body>
void parallel_for(std::int64_t n, Body&& body, std::int64_t grain = 1) {
#pragma omp parallel for schedule(dynamic, grain)
  for (std::int64_t i = 0; i < n; ++i) body(i);
}

// Element-wise vector work (solvers/fista.cpp), where every index costs the
// same: body(i) for i in [0, n) in equal static chunks, one per thread.
template <class Body>
void parallel_for_static(std::int64_t n, Body&& body) {
#pragma omp parallel for schedule(static)
  for (std::int64_t i = 0; i < n; ++i) body(i);
}

// Σ term(i) over [0, n) in double, in static chunks (the solvers' dot
// products and norms).
template <class Term>
double parallel_sum(std::int64_t n, Term&& term) {
  double s = 0;
#pragma omp parallel for reduction(+ : s) schedule(static)
  for (std::int64_t i = 0; i < n; ++i) s += term(i);
  return s;
}

// Two such sums in one pass: term(i) returns the pair of terms.
template <class Term>
std::pair<double, double> parallel_sum2(std::int64_t n, Term&& term) {
  double s = 0, t = 0;
#pragma omp parallel for reduction(+ : s, t) schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    const auto [a, b] = term(i);
    s += a;
    t += b;
  }
  return {s, t};
}

}  // namespace neb
