// Independent reference evaluations of CONTRACT §1–2, written from the
// definitions and not from the projector's code: the field as a sum of tents,
// and its line integral by fine composite Simpson quadrature.
#pragma once
#include <cmath>
#include <functional>
#include <vector>

#include "nebula3d/geometry/grid.h"
#include "nebula3d/geometry/view.h"

namespace neb::test {

inline double tent(double x) { return std::max(0.0, 1.0 - std::abs(x)); }

// f(p) from dense samples (x fastest) at world point p.
inline double field_at(const VolumeGeometry& g, const std::vector<float>& v, Vec3 p) {
  const Vec3 q = g.to_grid(p);
  double sum = 0;
  const int i0 = int(std::floor(q.x)), j0 = int(std::floor(q.y)), k0 = int(std::floor(q.z));
  for (int k = k0; k <= k0 + 1; ++k)
    for (int j = j0; j <= j0 + 1; ++j)
      for (int i = i0; i <= i0 + 1; ++i) {
        if (i < 0 || j < 0 || k < 0 || i >= g.size.x || j >= g.size.y || k >= g.size.z) continue;
        sum += v[(std::size_t(k) * g.size.y + j) * g.size.x + i] * tent(q.x - i) * tent(q.y - j) * tent(q.z - k);
      }
  return sum;
}

// ∫ f(o + t d) dt over the whole line, by composite Simpson with n intervals on
// the span that can meet the support.
inline double line_integral(const VolumeGeometry& g, const std::vector<float>& v, Vec3 o, Vec3 d, int n = 40000) {
  const double reach = 0.5 * g.voxel_size * std::sqrt(double(g.size.x + 2) * (g.size.x + 2) +
                                                      double(g.size.y + 2) * (g.size.y + 2) +
                                                      double(g.size.z + 2) * (g.size.z + 2));
  const double t_c = -dot(o, d);  // closest approach to the centre
  const double a = t_c - reach, b = t_c + reach, hstep = (b - a) / n;
  double s = 0;
  for (int i = 0; i <= n; ++i) {
    const double w = (i == 0 || i == n) ? 1 : (i % 2 ? 4 : 2);
    s += w * field_at(g, v, o + (a + i * hstep) * d);
  }
  return s * hstep / 3;
}

}  // namespace neb::test
