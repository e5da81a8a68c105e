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

// One tap of a family: the weights of samples base and base + 1 of the
// lowest level (base alone when the levels run along x). A family's taps are
// the corner weights of its cells, summed per sample: neighbouring cells
// share corners, so there are about half as many samples as cell corners,
// and pairs along x halve the loads again.
struct FamilyTap {
  std::int64_t base;
  float w[2];
};

// Walks family f's in-plane path through g (cells of every level) into taps.
void family_taps(const RayGrid& g, const ViewRays& r, const FamilyPlan& p, int f, std::vector<FamilyTap>& taps);

// G(ℓ) for levels ℓ in [l0, l1) (ℓ counts from g.cell_lo[a]); l1 - l0 a
// multiple of L's width.
template <class L>
void family_levels_forward(const float* v, const FamilyTap* taps, int n, std::int64_t sa, int l0, int l1, float* G) {
  constexpr int W = Lanes<L>::width;
  for (int l = l0; l < l1; l += W) {
    L a0{}, a1{}, b0{}, b1{};  // two taps per step: four independent sums
    int s = 0;
    for (; s + 1 < n; s += 2) {
      L c0, c1, d0, d1;
      lane_level_tap(v, taps[s].base + l * sa, sa, c0, c1);
      lane_level_tap(v, taps[s + 1].base + l * sa, sa, d0, d1);
      a0 += taps[s].w[0] * c0;
      a1 += taps[s].w[1] * c1;
      b0 += taps[s + 1].w[0] * d0;
      b1 += taps[s + 1].w[1] * d1;
    }
    if (s < n) {
      L c0, c1;
      lane_level_tap(v, taps[s].base + l * sa, sa, c0, c1);
      a0 += taps[s].w[0] * c0;
      a1 += taps[s].w[1] * c1;
    }
    lane_store(G + l, (a0 + a1) + (b0 + b1));
  }
}

// The transpose: adds w·V(ℓ) to the taps' samples of levels [l0, l1).
template <class L>
void family_levels_backward(float* v, const FamilyTap* taps, int n, std::int64_t sa, int l0, int l1, const float* V) {
  constexpr int W = Lanes<L>::width;
  for (int l = l0; l < l1; l += W) {
    const L value = lane_load<L>(V + l);
    if (!lane_any(value != L{})) continue;
    for (int s = 0; s < n; ++s)
      lane_level_tap_add(v, taps[s].base + l * sa, sa, taps[s].w[0] * value, taps[s].w[1] * value);
  }
}

}  // namespace neb
