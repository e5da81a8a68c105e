// Shared set-ups for the benchmarks: N³ volumes and N views of N×N pixels
// evenly spread over 180° about the up axis (the CT-like set of paper Fig. 12).
#pragma once
#include <cmath>
#include <map>
#include <vector>

#include "nebula3d/geometry/view.h"
#include "nebula3d/phantoms/phantom.h"

namespace neb::bench {

// With tilt ≠ 0 (degrees) the turntable's axis leans toward the observer
// (like an axial set-up's jitter): image rows are then no longer whole-cell
// translates of one another, so the projectors walk every ray
// (projectors/ray_families.h).
inline std::vector<View> turntable_views(int n_views, int n, double tilt = 0) {
  std::vector<View> views;
  for (int k = 0; k < n_views; ++k) {
    const double phi = -M_PI / 2 + M_PI * k / n_views;
    View v = earth_view(n, n, 1.0);
    v.direction = rotate(v.direction, {0, 1, 0}, phi);
    v.direction = rotate(v.direction, {1, 0, 0}, tilt * M_PI / 180);
    v.up = rotate(v.up, {1, 0, 0}, tilt * M_PI / 180);
    validate_view(v, "bench");
    views.push_back(v);
  }
  return views;
}

}  // namespace neb::bench
