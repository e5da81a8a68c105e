// Order statistics of samples (robust levels and noise for the photograph
// steps). The vector is taken by value: nth_element reorders it.
#pragma once
#include <algorithm>
#include <cmath>
#include <vector>

namespace neb {

inline double median_of(std::vector<float> v) {
  if (v.empty()) return 0;
  const auto mid = v.begin() + std::ptrdiff_t(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// The p-th percentile (0–100), the nearest-rank sample.
inline double percentile_of(std::vector<float> v, double p) {
  if (v.empty()) return 0;
  const auto k = v.begin() + std::ptrdiff_t(std::min(v.size() - 1, std::size_t(p / 100.0 * double(v.size() - 1))));
  std::nth_element(v.begin(), k, v.end());
  return *k;
}

// The noise σ of a sample by its median absolute deviation about `median`
// (its median, or a level found otherwise): 1.4826 MAD, the σ of a normal
// distribution's MAD.
inline double mad_sigma_of(std::vector<float> v, double median) {
  for (float& x : v) x = std::abs(x - float(median));
  return 1.4826 * median_of(std::move(v));
}

}  // namespace neb
