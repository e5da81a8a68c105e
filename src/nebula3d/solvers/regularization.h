// The per-voxel ℓ1 weight τ of F(x) = ‖Ax − b‖² + Σ τᵢ|xᵢ| (paper §4) and the
// proximal step of g(x) = Σ τᵢ xᵢ + ι(x ≥ 0). Expression weights (constant,
// K·r to a centre or an axis) are evaluated on the fly, never stored.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "nebula3d/core/vec3.h"
#include "nebula3d/geometry/grid.h"

namespace neb {

struct TauField {
  enum class Kind { constant, radial, axial, volume };
  Kind kind = Kind::constant;
  double value = 0.0;                     // the constant, or K
  Vec3 centre{0, 0, 0};                   // world units (radial, axial)
  Vec3 axis{0, 1, 0};                     // unit (axial)
  std::shared_ptr<const std::vector<float>> samples;  // dense over the volume (volume)

  // τ at voxel (i, j, k) of geometry g; r is measured in voxel units.
  double at(const VolumeGeometry& g, int i, int j, int k) const;
  std::string describe() const;
};

// x ← max(z − step·τ, 0) element-wise over the field's interior (z given in x).
void prox_nonnegative_l1(Field& x, const TauField& tau, double step);
// Σ τᵢ xᵢ over the interior (x ≥ 0).
double l1_penalty(const Field& x, const TauField& tau);

}  // namespace neb
