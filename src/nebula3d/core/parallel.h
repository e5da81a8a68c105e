// The one parallel loop of the CPU build (pbrt's ParallelFor): kernels are
// written as functions of an index and handed to parallel_for, which runs them
// on OpenMP threads; the CUDA build launches the same functions on the GPU.
#pragma once
#include <cstdint>

#include <omp.h>

namespace neb {

inline int thread_count() { return omp_get_max_threads(); }

// Runs body(i) for i in [0, n) with dynamic scheduling in chunks of `grain`.
template <class Body>
void parallel_for(std::int64_t n, Body&& body, std::int64_t grain = 1) {
#pragma omp parallel for schedule(dynamic, grain)
  for (std::int64_t i = 0; i < n; ++i) body(i);
}

}  // namespace neb
