#include "nebula3d/solvers/regularization.h"

#include <cmath>

#include "nebula3d/core/error.h"
#include "nebula3d/core/parallel.h"

namespace neb {

double TauField::at(const VolumeGeometry& g, int i, int j, int k) const {
  switch (kind) {
    case Kind::constant:
      return value;
    case Kind::radial:
      return value * norm(g.voxel_position(i, j, k) - centre) / g.voxel_size;
    case Kind::axial: {
      const Vec3 d = g.voxel_position(i, j, k) - centre;
      return value * norm(d - dot(d, axis) * axis) / g.voxel_size;
    }
    case Kind::volume:
      return (*samples)[(std::size_t(k) * g.size.y + j) * g.size.x + i];
  }
  return 0.0;
}

std::string TauField::describe() const {
  switch (kind) {
    case Kind::constant: return "tau = " + std::to_string(value);
    case Kind::radial: return "tau = r*" + std::to_string(value) + " (r: distance to the centre, voxels)";
    case Kind::axial: return "tau = r*" + std::to_string(value) + " (r: distance to the axis, voxels)";
    case Kind::volume: return "tau from a volume file";
  }
  return "";
}

void prox_nonnegative_l1(Field& x, const TauField& tau, double step) {
  float* d = x.data();
  const VolumeGeometry& g = x.geometry();
  for_each_row(x, [&](int i0, int i1, int j, int k, std::int64_t row) {
    float* p = d + row;
    if (tau.kind == TauField::Kind::constant) {
      const float s = float(step * tau.value);
      for (int i = 0; i < i1 - i0; ++i) p[i] = std::max(p[i] - s, 0.0f);
    } else {
      for (int i = i0; i < i1; ++i) p[i - i0] = std::max(p[i - i0] - float(step * tau.at(g, i, j, k)), 0.0f);
    }
  });
}

double l1_penalty(const Field& x, const TauField& tau) {
  const VolumeGeometry& g = x.geometry();
  const Box3 b = x.box();
  const auto e = b.extent();
  double total = 0;
#pragma omp parallel for reduction(+ : total) schedule(static)
  for (std::int64_t r = 0; r < std::int64_t(e.z) * e.y; ++r) {
    const int k = b.lo.z + int(r / e.y), j = b.lo.y + int(r % e.y);
    const float* p = x.data() + x.index(b.lo.x, j, k);
    double s = 0;
    for (int i = b.lo.x; i < b.hi.x; ++i) s += double(p[i - b.lo.x]) * tau.at(g, i, j, k);
    total += s;
  }
  return total;
}

}  // namespace neb
