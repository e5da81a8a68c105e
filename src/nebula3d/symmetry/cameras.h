// Virtual cameras that express a symmetry (CONTRACT §3, paper §3). A setup
// only generates views: every camera is the Earth view turned by a rotation
// R_k, and sees the input image.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "nebula3d/geometry/view.h"

namespace neb {

enum class Symmetry { spherical, axial };
enum class Distribution { random, uniform };

struct CameraSetup {
  Symmetry symmetry = Symmetry::axial;
  Distribution distribution = Distribution::random;
  double axis_angle_deg = 0;  // axial: counter-clockwise from image up
  // axial: the axis' tilt out of the sky plane, degrees; positive brings its
  // +end (the end at axis_angle_deg) toward the observer (+z).
  double inclination_deg = 0;
  int views = 128;
  double jitter = 0;          // axial: axis tilt, degrees; spherical: centre shift, voxels
  std::uint64_t seed = 1;
  int width = 128, height = 128;
  double pixel_size = 1.0;
  double voxel_size = 1.0;
};

Symmetry parse_symmetry(const std::string& s);
Distribution parse_distribution(const std::string& s);
// The symmetry axis a = (−sin θ cos i, cos θ cos i, sin i) in world
// coordinates (θ the axis angle, i the inclination; the Earth camera looks
// along −z, so +z is toward the observer).
Vec3 axial_axis(double axis_angle_deg, double inclination_deg = 0);

// views[0] is the Earth view (marked as the constraint view); the others
// follow the distribution. The same seed gives the same views everywhere: the
// random numbers come from std::mt19937_64's specified output sequence, not
// from the library's distributions.
std::vector<View> make_symmetry_views(const CameraSetup& setup);

}  // namespace neb
