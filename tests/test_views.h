// Views for the projector tests: one from its parts, and random ones
// (random direction, up and in-plane offset).
#pragma once
#include <random>

#include "nebula3d/geometry/view.h"

namespace neb::test {

inline View make_view(Vec3 d, Vec3 up, int w, int h, double s, Vec3 offset = {}) {
  View v;
  v.direction = d;
  v.up = up;
  v.width = w;
  v.height = h;
  v.pixel_size = s;
  v.offset = offset;
  validate_view(v, "test");
  return v;
}

inline View random_view(std::mt19937& rng, int w, int h, double s) {
  std::normal_distribution<double> n;
  Vec3 d{n(rng), n(rng), n(rng)};
  Vec3 up{n(rng), n(rng), n(rng)};
  std::uniform_real_distribution<double> off(-2, 2);
  return make_view(d, up, w, h, s, {off(rng), off(rng), off(rng)});
}

}  // namespace neb::test
