// Proves the virtual cameras of CONTRACT §3: axial views are perpendicular to
// their (jittered) axis and within ±90° of the Earth view; without jitter they
// are rotations about the axis itself; spherical directions are uniform (a
// χ² test over octants and a mean-vector test); the Earth view is view 0; the
// same seed gives the same views.
#include <gtest/gtest.h>

#include <cmath>

#include "nebula3d/symmetry/cameras.h"

namespace neb {
namespace {

TEST(Cameras, AxialViewsAreFrontViewsPerpendicularToTheAxis) {
  for (double jitter : {0.0, 4.0})
    for (double theta : {0.0, 30.0, 95.0}) {
      CameraSetup s;
      s.axis_angle_deg = theta;
      s.views = 200;
      s.jitter = jitter;
      const auto views = make_symmetry_views(s);
      ASSERT_EQ(views.size(), 200u);
      EXPECT_TRUE(views[0].constraint);
      EXPECT_NEAR(views[0].direction.z, -1.0, 1e-12);
      const Vec3 a = axial_axis(theta);
      for (const View& v : views) {
        // Rotation about a tilted axis keeps the direction ⟂ to that axis; the
        // tilt is at most J, so |d·a| ≤ sin J.
        EXPECT_LE(std::abs(dot(v.direction, a)), std::sin(jitter * M_PI / 180.0) + 1e-9);
        EXPECT_LE(v.direction.z, 1e-9);  // a front view: within ±90° of the Earth view
        EXPECT_NEAR(dot(v.direction, v.up), 0.0, 1e-12);
      }
    }
}

TEST(Cameras, UniformAxialViewsAreEvenlySpaced) {
  CameraSetup s;
  s.distribution = Distribution::uniform;
  s.views = 8;
  const auto views = make_symmetry_views(s);
  ASSERT_EQ(views.size(), 8u);
  std::vector<double> angles;
  for (const View& v : views) angles.push_back(std::atan2(-v.direction.x, -v.direction.z) * 180 / M_PI);
  std::sort(angles.begin(), angles.end());
  for (std::size_t i = 1; i < angles.size(); ++i) EXPECT_NEAR(angles[i] - angles[i - 1], 22.5, 1e-9);
  EXPECT_NEAR(angles.front(), -90.0, 1e-9);
}

TEST(Cameras, SphericalDirectionsAreUniform) {
  for (Distribution dist : {Distribution::random, Distribution::uniform}) {
    CameraSetup s;
    s.symmetry = Symmetry::spherical;
    s.distribution = dist;
    s.views = 4000;
    const auto views = make_symmetry_views(s);
    int octant[8] = {};
    Vec3 mean{};
    for (const View& v : views) {
      octant[(v.direction.x > 0) + 2 * (v.direction.y > 0) + 4 * (v.direction.z > 0)]++;
      mean = mean + v.direction;
    }
    double chi2 = 0;
    for (int o : octant) chi2 += (o - 500.0) * (o - 500.0) / 500.0;
    EXPECT_LT(chi2, 24.3);  // χ²(7) at p = 0.001
    EXPECT_LT(norm((1.0 / views.size()) * mean), 4.0 / std::sqrt(double(views.size())));
  }
}

TEST(Cameras, SameSeedSameViews) {
  CameraSetup s;
  s.symmetry = Symmetry::spherical;
  s.jitter = 2;
  s.seed = 99;
  const auto a = make_symmetry_views(s), b = make_symmetry_views(s);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].direction.x, b[i].direction.x);
    EXPECT_EQ(a[i].offset.y, b[i].offset.y);
  }
  s.seed = 100;
  EXPECT_NE(make_symmetry_views(s)[3].direction.x, a[3].direction.x);
  // Centre jitter stays within J voxels, in the image plane.
  for (const View& v : a) {
    EXPECT_LE(norm(v.offset), 2.0 + 1e-12);
    EXPECT_NEAR(dot(v.offset, v.direction), 0.0, 1e-12);
  }
}

}  // namespace
}  // namespace neb
