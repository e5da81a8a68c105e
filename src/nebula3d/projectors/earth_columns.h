// The Earth view of a grid-aligned image as what it exactly is: the sum of
// each voxel column along z.
//
// When the view is the Earth view (d = −z, up = +y), its pixel is the voxel
// edge h, its offset is zero and its image is Nx × Ny, pixel (c, r)'s ray
// runs through the centres of voxels (c, Ny−1−r, k) for every k (CONTRACT
// §2). There the trilinear field is Σₖ v_k φ((z − z_k)/h), and each hat
// integrates to h along z, so
//     B x = h Σₖ x(c, Ny−1−r, k)        exactly (CONTRACT §1),
// with no walk at all. Each voxel feeds one pixel with weight h, so the rows
// of B have disjoint supports and B W Bᵀ = diag(h² Σₖ w) for any diagonal
// W: the Earth-view constraint's weighted projection (solvers/fista.h) is
// then exact in one step instead of a few conjugate-gradient steps, and
// with x ≥ 0 too (project_nonnegative; across MPI ranks as well).
// Cost per call: one pass over the brick (memory bound), against a walk of
// every cell for the general projector.
// Test: tests/projector_test.cpp (EarthColumns.*: equal to the projector,
// adjoint dot product, bricks, the normal diagonal, the exact projection;
// solver_test Constraint.ExactEarthColumnsProjectInOneStep).
#pragma once
#include <cstdint>

#include "nebula3d/geometry/view.h"
#include "nebula3d/solvers/operator.h"

namespace neb {

// Whether view v of geometry g is the grid-aligned Earth view above.
bool is_grid_earth_view(const VolumeGeometry& g, const View& v);

class EarthColumnOperator : public LinearOperator {
 public:
  // The brick of g that this process holds (a Field's box).
  EarthColumnOperator(const VolumeGeometry& g, const Box3& brick);
  std::int64_t range_size() const override { return std::int64_t(geometry_.size.x) * geometry_.size.y; }
  Field make_domain() const override { return Field(geometry_, brick_); }
  void apply(const Field& x, float* y) const override;
  void adjoint(const float* y, Field& x) const override;
  bool normal_diagonal(const Field& w, float* d) const override;
  // Per column, λ for Σₖ max(x + λw, 0) = Σₖ x + r/h: for r ≥ 0 directly
  // (nothing clamps), for r < 0 by Newton's method from that unclamped
  // step (all of a row's columns in one pass while many are open). The sum is
  // convex and piecewise linear in λ, so the iterates stay on the side of
  // the root where it is too large and reach it in finitely many steps (one
  // per breakpoint passed, at most). Where the brick holds whole columns, or,
  // with `across`, where it spans the image plane (a slab of z-planes: the
  // sums of every step are added up over the processes).
  bool project_nonnegative(const Field& w, const float* r, Field& x, const AcrossProcesses* across) const override;

 private:
  // d[pixel] = scale · Σₖ x over the brick's columns (0 outside the brick's x, y range).
  void column_sums(const Field& x, float scale, float* d) const;
  // project_nonnegative over the columns of rows [j0, j1) of the brick.
  void project_rows(const Field& w, const float* r, Field& x, int j0, int j1, const AcrossProcesses* across) const;
  VolumeGeometry geometry_;
  Box3 brick_;
};

}  // namespace neb
