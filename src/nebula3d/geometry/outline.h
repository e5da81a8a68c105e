// A nebula's outline revolved about its axis (issue #23 items 4 and 5): the
// solid that holds every point of a nebula symmetric about an axis in the
// sky plane, as a ball holds a spherical one. A point at axial coordinate
// a = p·axis lies inside where its distance from the axis is at most
// radius(a). The photograph pipeline makes it from the nebula's region
// (schedule/jobs.cpp); the Earth-view constraint fills empty voxels only
// inside it (solvers/fista.h EqualityConstraint::support_outline).
// Test: solver_test Constraint.OutlinePlacesTheRestWithinIt.
#pragma once
#include <algorithm>
#include <cmath>
#include <vector>

#include "nebula3d/core/vec3.h"

namespace neb {

struct AxialOutline {
  Vec3 axis{0, 1, 0};  // unit, through the volume's centre (world origin)
  double step = 1;     // world units between samples
  // Samples at a = (i − (n − 1)/2)·step, world units; 0 beyond them.
  std::vector<double> radius;
  bool empty() const { return radius.empty(); }
  // The radius at p's axial coordinate (nearest sample), and p's squared
  // distance from the axis in *distance2.
  double radius_at(const Vec3& p, double* distance2) const {
    const double a = dot(p, axis);
    *distance2 = std::max(0.0, dot(p, p) - a * a);
    const double i = std::round(a / step + 0.5 * double(radius.size() - 1));
    return i >= 0 && i < double(radius.size()) ? radius[std::size_t(i)] : 0.0;
  }
};

}  // namespace neb
