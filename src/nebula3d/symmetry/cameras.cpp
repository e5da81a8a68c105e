#include "nebula3d/symmetry/cameras.h"

#include <cmath>
#include <random>

#include "nebula3d/core/error.h"

namespace neb {

namespace {

constexpr double kPi = 3.14159265358979323846;

// Uniform in [0, 1) from the 53 high bits: identical on every platform.
struct Random {
  std::mt19937_64 engine;
  explicit Random(std::uint64_t seed) : engine(seed) {}
  double uniform() { return double(engine() >> 11) * (1.0 / 9007199254740992.0); }
};

// A rotation as the images of the Earth view's direction and up.
struct Frame {
  Vec3 d, w;
};

Vec3 any_perpendicular(Vec3 a) {
  const Vec3 t = std::abs(a.x) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
  return normalized(cross(a, t));
}

View camera(const CameraSetup& s, Frame f, Vec3 offset) {
  View v = earth_view(s.width, s.height, s.pixel_size);
  v.direction = f.d;
  v.up = f.w;
  v.offset = offset;
  validate_view(v, "camera");
  return v;
}

}  // namespace

Symmetry parse_symmetry(const std::string& s) {
  if (s == "axial") return Symmetry::axial;
  if (s == "spherical") return Symmetry::spherical;
  fail("unknown symmetry '" + s + "' (use axial or spherical)");
}

Distribution parse_distribution(const std::string& s) {
  if (s == "random") return Distribution::random;
  if (s == "uniform") return Distribution::uniform;
  fail("unknown distribution '" + s + "' (use random or uniform)");
}

Vec3 axial_axis(double deg, double inclination_deg) {
  const double t = deg * kPi / 180.0, i = inclination_deg * kPi / 180.0;
  return {-std::sin(t) * std::cos(i), std::cos(t) * std::cos(i), std::sin(i)};
}

std::vector<View> make_symmetry_views(const CameraSetup& s) {
  require(s.views >= 1, "the number of views must be at least 1");
  require(s.width > 0 && s.height > 0, "image size must be positive");
  require(s.jitter >= 0, "--jitter must not be negative");
  Random rng(s.seed);
  const Vec3 d0{0, 0, -1}, w0{0, 1, 0};
  std::vector<View> views;
  View earth = camera(s, {d0, w0}, {});
  earth.constraint = true;
  views.push_back(earth);
  const int n = s.views;
  if (s.symmetry == Symmetry::axial) {
    require(std::abs(s.inclination_deg) < 90, "--inclination must lie between -90 and 90 degrees");
    const Vec3 a = axial_axis(s.axis_angle_deg, s.inclination_deg);
    // Turns about an axis in the sky plane by φ and φ + 180° see the same
    // lines (the second from behind), so [−90°, 90°) covers them; about an
    // inclined axis they do not, and the turns cover [−180°, 180°).
    const double span = s.inclination_deg == 0 ? kPi : 2 * kPi;
    for (int k = 0; k < n; ++k) {
      double phi;
      if (s.distribution == Distribution::uniform) {
        const int idx = k - n / 2;  // evenly spaced over the span, 0 at k = n/2
        if (idx == 0) continue;     // that one is the Earth view
        phi = span * idx / n;
      } else {
        if (k == 0) continue;
        phi = span * (rng.uniform() - 0.5);
      }
      // R_k = (rotation by φ about the tilted axis) · (the tilt T taking a to
      // the tilted axis), so every camera is a front view perpendicular to
      // its own axis, which lies within J of a.
      Vec3 axis = a, d = d0, w = w0;
      if (s.jitter > 0) {
        const double psi = 2 * kPi * rng.uniform(), tilt = s.jitter * kPi / 180.0 * rng.uniform();
        const Vec3 e1 = any_perpendicular(a), e2 = cross(a, e1);
        const Vec3 about = std::cos(psi) * e1 + std::sin(psi) * e2;
        axis = normalized(rotate(a, about, tilt));
        d = rotate(d0, about, tilt);
        w = rotate(w0, about, tilt);
      }
      views.push_back(camera(s, {rotate(d, axis, phi), rotate(w, axis, phi)}, {}));
    }
  } else {
    const double golden = kPi * (3.0 - std::sqrt(5.0));
    for (int k = 1; k < n; ++k) {
      Frame f;
      if (s.distribution == Distribution::uniform) {
        // Fibonacci sphere of n points (point 0 at the pole d0 is the Earth view),
        // with a golden-angle roll about each direction.
        const double z = 1.0 - 2.0 * (k + 0.5) / n, r = std::sqrt(std::max(0.0, 1 - z * z));
        const Vec3 d = normalized({r * std::cos(golden * k), r * std::sin(golden * k), -z});
        const Vec3 e1 = any_perpendicular(d), e2 = cross(d, e1);
        const double roll = golden * k * 1.618;
        f = {d, std::cos(roll) * e1 + std::sin(roll) * e2};
      } else {
        // Haar-random rotation from a uniform unit quaternion (Shoemake 1992).
        const double u1 = rng.uniform(), u2 = 2 * kPi * rng.uniform(), u3 = 2 * kPi * rng.uniform();
        const double qx = std::sqrt(1 - u1) * std::sin(u2), qy = std::sqrt(1 - u1) * std::cos(u2);
        const double qz = std::sqrt(u1) * std::sin(u3), qw = std::sqrt(u1) * std::cos(u3);
        auto rot = [&](Vec3 v) {
          const Vec3 q{qx, qy, qz};
          const Vec3 t = 2.0 * cross(q, v);
          return v + qw * t + cross(q, t);
        };
        f = {rot(d0), rot(w0)};
      }
      Vec3 offset{};
      if (s.jitter > 0) {
        const double rad = s.jitter * s.voxel_size * std::sqrt(rng.uniform()), ang = 2 * kPi * rng.uniform();
        offset = rad * std::cos(ang) * cross(f.d, f.w) + rad * std::sin(ang) * f.w;
      }
      views.push_back(camera(s, f, offset));
    }
  }
  return views;
}

}  // namespace neb
