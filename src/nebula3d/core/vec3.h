// Small 3-vector used by the geometry and by the kernels (host and device).
#pragma once
#include <cmath>

#include "nebula3d/core/portability.h"

namespace neb {

struct Vec3 {
  double x = 0, y = 0, z = 0;
  NEB_CPU_GPU constexpr double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
};

NEB_CPU_GPU constexpr Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
NEB_CPU_GPU constexpr Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
NEB_CPU_GPU constexpr Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
NEB_CPU_GPU constexpr Vec3 operator*(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
NEB_CPU_GPU constexpr Vec3 operator*(Vec3 a, double s) { return s * a; }
NEB_CPU_GPU constexpr double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
NEB_CPU_GPU constexpr Vec3 cross(Vec3 a, Vec3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
NEB_CPU_GPU inline double norm(Vec3 a) { return std::sqrt(dot(a, a)); }
NEB_CPU_GPU inline Vec3 normalized(Vec3 a) { return (1.0 / norm(a)) * a; }

// Rodrigues' rotation of v about the unit axis k by angle (radians).
NEB_CPU_GPU inline Vec3 rotate(Vec3 v, Vec3 k, double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  return c * v + s * cross(k, v) + ((1 - c) * dot(k, v)) * k;
}

}  // namespace neb
