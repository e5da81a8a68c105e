// Rays that are translates of one another by whole cells share one walk.
//
// In a view whose up vector lies along a grid axis a and whose pixel size is
// a whole number m of voxels (the CT turntable about an image axis, unjittered
// axial symmetry about +y, the Earth view), the ray of pixel (c, r + 1) is
// the ray of (c, r) moved by m cells along a, and the ray runs
// perpendicular to a. All rays of one image column (a "family") then cross
// the same cells of the plane ⟂ a at the same parameters; only the level
// (the layer of cells along a) differs. With the field inside one cell
//     f = (1 - fa)·B_j + fa·B_{j+1},
// B_j the bilinear interpolant of level j's four in-plane corners and fa the
// ray's (constant) fraction along a, the exact integral of ray_walk.h splits:
//     pixel(r) = (1 - fa)·G(j_r) + fa·G(j_r + 1),   G(j) = Σ_cells Σ_corners W·v_j,
// where W = len/2·Σ_nodes P_α·Q_β are the in-plane corner weights of the
// two-point Gauss rule. One walk per family gives the W; G is then a sum over
// the walk's cells for every level at once, eight levels per step in SIMD
// lanes, with no DDA per ray. The transpose spreads each pixel onto its two
// levels, V(j) = Σ_r value_r·(weight of level j in pixel r), then adds W·V(j)
// to each level's corners. The same holds with rows and columns swapped
// (right vector along a).
//
// Tests: tests/projector_test.cpp (Projector.TranslatedRaysShareOneWalk,
// and the adjoint, brick and lane tests, whose axis-aligned views take this
// path).
#pragma once
#include <cstdint>
#include <vector>

#include "nebula3d/core/lanes.h"
#include "nebula3d/projectors/ray_walk.h"

namespace neb {

struct ViewRays;

// How a view's rays fall into families; shared = false when they do not.
struct FamilyPlan {
  bool shared = false;
  int axis = 0;          // grid axis a of the translation
  float step = 0;        // cells (a whole number ≠ 0) per pixel along the family
  bool columns = true;   // a family is an image column (dv along a), else a row (du along a)
  int families = 0, members = 0;
  std::int64_t family_stride = 0, member_stride = 0;  // image index = f·family_stride + k·member_stride
  int plane[2] = {0, 0};  // the two grid axes ⟂ a, in increasing order
};
FamilyPlan plan_families(const ViewRays& r);

// One cell of a family's walk: its storage index at the lowest level of the
// grid, and the weights of its in-plane corners (0, sp, sq, sp + sq).
struct FamilyCell {
  std::int64_t base;
  float w[4];
};

// Walks family f's in-plane path through g (cells of every level) into cells.
void family_cells(const RayGrid& g, const ViewRays& r, const FamilyPlan& p, int f, std::vector<FamilyCell>& cells);

// G(ℓ) for levels ℓ in [l0, l1) (ℓ counts from g.cell_lo[a]); l1 - l0 a
// multiple of L's width.
template <class L>
void family_levels_forward(const float* v, const FamilyCell* cells, int n, std::int64_t sa, std::int64_t sp,
                           std::int64_t sq, int l0, int l1, float* G) {
  constexpr int W = Lanes<L>::width;
  for (int l = l0; l < l1; l += W) {
    L acc[4] = {};
    for (int s = 0; s < n; ++s) {
      L c[4];
      lane_level_corners(v, cells[s].base + l * sa, sa, sp, sq, c);
      for (int k = 0; k < 4; ++k) acc[k] += cells[s].w[k] * c[k];
    }
    lane_store(G + l, (acc[0] + acc[1]) + (acc[2] + acc[3]));
  }
}

// The transpose: adds W·V(ℓ) to the corners of levels [l0, l1).
template <class L>
void family_levels_backward(float* v, const FamilyCell* cells, int n, std::int64_t sa, std::int64_t sp,
                            std::int64_t sq, int l0, int l1, const float* V) {
  constexpr int W = Lanes<L>::width;
  for (int l = l0; l < l1; l += W) {
    const L value = lane_load<L>(V + l);
    if (!lane_any(value != L{})) continue;
    for (int s = 0; s < n; ++s) {
      L add[4];
      for (int k = 0; k < 4; ++k) add[k] = cells[s].w[k] * value;
      lane_level_add(v, cells[s].base + l * sa, sa, sp, sq, add);
    }
  }
}

}  // namespace neb
