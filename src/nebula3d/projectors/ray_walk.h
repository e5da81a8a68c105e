// The one ray walk that serves the forward and the back projector (ASTRA's
// DataProjectorPolicies): the walk yields, for each grid cell the ray crosses,
// the exact weights of the cell's 8 corner samples; a policy either gathers
// (forward, A) or scatters (backward, Aᵀ) with them, so the two operators are
// transposes of each other by construction.
//
// Derivation. In grid coordinates (voxel i at coordinate i) the field is
// f(p) = Σ v_ijk φ(p - (i,j,k)) with the tent φ (CONTRACT §1). Inside one cell
// [c, c+1]³ it is the trilinear interpolant of the cell's corners, and along a
// ray p(t) = o + t·d it is a product of three linear functions of t: a cubic
// (paper Eq. 5). The integral of a cubic over [t0, t1] is given exactly by the
// two-point Gauss–Legendre rule, nodes t_m ± (t1 - t0)/(2√3), weights
// (t1 - t0)/2 — one evaluation fewer than Simpson's rule, equally exact. The
// weight of corner (a, b, c) ∈ {0,1}³ is therefore
//     w_abc = (t1 - t0)/2 · Σ_nodes X_a Y_b Z_c,   X_0 = 1 - fx, X_1 = fx, …
// with (fx, fy, fz) the node's position inside the cell. Cells are visited in
// order by the voxel traversal of Amanatides & Woo (1987), "A fast voxel
// traversal algorithm for ray tracing", Eurographics.
//
// Every function here is a template over the lane type L (core/lanes.h): L =
// float walks one ray (GPU threads, the reference), L = F16 or F8 walks
// sixteen or eight rays in lock step (the CPU projectors), each lane with its
// own DDA state; a lane that has left the grid is masked off until the last
// one has.
//
// Tests: tests/projector_test.cpp (chord lengths, linear fields, single-voxel
// hat integral, adjoint dot products, bricks summing to the whole, one lane
// against eight).
#pragma once
#include <cfloat>
#include <cmath>
#include <cstdint>

#include "nebula3d/core/lanes.h"
#include "nebula3d/core/portability.h"

namespace neb {

// Where a walk may go: cells [cell_lo, cell_hi) of the global grid (cell c
// spans grid coordinates [c, c+1]), and how to address a field's storage:
// storage index of voxel v is Σ_a (v_a - origin_a)·stride_a.
struct RayGrid {
  std::int64_t stride[3];
  int origin[3];
  int cell_lo[3], cell_hi[3];
};

// One crossed cell: the positions of the two Gauss nodes inside the cell (in
// [0,1]³) and the rule's weight len/2 (0 in lanes that cross no cell).
template <class L>
struct Segment {
  L a[3], b[3];
  L half;
  // The 8 corner weights, corner (α,β,γ) at w[α + 2β + 4γ].
  NEB_CPU_GPU NEB_INLINE void weights(L w[8]) const {
    const L ya1 = a[1] * half, ya0 = half - ya1, yb1 = b[1] * half, yb0 = half - yb1;
    const L qa[4] = {ya0 * (1.0f - a[2]), ya1 * (1.0f - a[2]), ya0 * a[2], ya1 * a[2]};
    const L qb[4] = {yb0 * (1.0f - b[2]), yb1 * (1.0f - b[2]), yb0 * b[2], yb1 * b[2]};
    for (int q = 0; q < 4; ++q) {
      w[2 * q] = (1.0f - a[0]) * qa[q] + (1.0f - b[0]) * qb[q];
      w[2 * q + 1] = a[0] * qa[q] + b[0] * qb[q];
    }
  }
};
using CellSegment = Segment<float>;

// Walks the rays o + t·d (grid units, |d| = 1) through the cells of g and calls
// visit(base, segment, mask) for each step in which some lane crosses a cell:
// base is the storage index of each lane's cell's (0,0,0) corner, mask the
// lanes that cross one (for L = float it is always true).
// Only t_min ≤ t ≤ t_max is walked (t_min = 0 for a camera inside or near the
// volume; the span of occupied blocks, occupancy.h), and only the lanes in start.
template <class L, class Visit>
NEB_CPU_GPU NEB_INLINE void walk_ray(const RayGrid& g, const L o[3], const L d[3], Visit&& visit,
                                     L t_min = L{} - FLT_MAX, L t_max = L{} + FLT_MAX,
                                     typename Lanes<L>::Mask start = L{} == L{}) {
  using M = typename Lanes<L>::Mask;
  using I = typename Lanes<L>::Int;
  using IE = typename Lanes<L>::IntElem;
  const L zero = L{}, one = zero + 1.0f;
  const I izero = I{};

  // Clip to the box of the cells (slab method).
  L t0 = t_min, t1 = t_max;
  M active = start;
  M moving[3];
  for (int a = 0; a < 3; ++a) {
    const L lo = zero + float(g.cell_lo[a]), hi = zero + float(g.cell_hi[a]);
    moving[a] = d[a] != zero;
    const L inv = one / lane_select(moving[a], d[a], one);
    const L ta = (lo - o[a]) * inv, tb = (hi - o[a]) * inv;
    t0 = lane_select(moving[a], lane_max(t0, lane_min(ta, tb)), t0);
    t1 = lane_select(moving[a], lane_min(t1, lane_max(ta, tb)), t1);
    // Half-open, so that a ray lying in the plane between two slabs of cells
    // is walked by one of them only. (On the outer face the field is zero.)
    active = active && (moving[a] || (o[a] >= lo && o[a] < hi));
  }
  active = active && t1 > t0;
  if (!lane_any(active)) return;
  t0 = lane_select(active, t0, zero);  // keeps the lanes off the walk finite

  // Set up the 3D DDA at the entry point. rem counts the cell steps left
  // along an axis before the walk would leave g.
  I base = izero, jump[3], rem[3];
  L tmax[3], tdelta[3], frac0[3], stepf[3];
  for (int a = 0; a < 3; ++a) {
    const L p = o[a] + t0 * d[a];
    const M pos = d[a] > zero, neg = d[a] < zero;
    const I lo = izero + IE(g.cell_lo[a]), hi1 = izero + IE(g.cell_hi[a] - 1);
    I c = lane_to_int(lane_select(neg, lane_ceil(p) - 1.0f, lane_floor(p)));
    c = lane_select(c < lo, lo, lane_select(c > hi1, hi1, c));
    const L cf = lane_to_float(c);
    tmax[a] = lane_select(moving[a], (cf + lane_select(pos, one, zero) - o[a]) / lane_select(moving[a], d[a], one),
                          zero + FLT_MAX);
    tdelta[a] = lane_select(moving[a], one / lane_abs(lane_select(moving[a], d[a], one)), zero);
    const IE stride = IE(g.stride[a]);
    base += (c - IE(g.origin[a])) * stride;
    jump[a] = lane_select(pos, izero + stride, lane_select(neg, izero - stride, izero));
    stepf[a] = lane_select(pos, one, lane_select(neg, -one, zero));
    rem[a] = lane_select(pos, hi1 - c, lane_select(neg, c - lo, izero + IE(1 << 30)));
    frac0[a] = o[a] - cf;
  }

  constexpr float kGauss = 0.28867513459481287f;  // 1/(2√3)
  L t = t0;
  for (;;) {
    // Branch-free choice of the axis whose boundary comes first.
    const M a01 = tmax[1] < tmax[0];
    const L m01 = lane_select(a01, tmax[1], tmax[0]);
    const M a2 = tmax[2] < m01;
    const L tn = lane_min(lane_select(a2, tmax[2], m01), t1);
    const L len = tn - t;
    const M crossing = active && len > zero;
    if (lane_any(crossing)) {
      // Exact segment integral by two-point Gauss–Legendre.
      const L tm = 0.5f * (t + tn), hw = len * kGauss;
      const L ta = tm - hw, tb = tm + hw;
      const Segment<L> s{{frac0[0] + ta * d[0], frac0[1] + ta * d[1], frac0[2] + ta * d[2]},
                         {frac0[0] + tb * d[0], frac0[1] + tb * d[1], frac0[2] + tb * d[2]},
                         lane_select(crossing, 0.5f * len, zero)};
      visit(base, s, crossing);
    }
    active = active && !(tn >= t1);
    const M next[3] = {active && !a2 && !a01, active && !a2 && a01, active && a2};
    active = active && !((next[0] && rem[0] == izero) || (next[1] && rem[1] == izero) ||
                         (next[2] && rem[2] == izero));
    if (!lane_any(active)) break;
    t = tn;
    for (int a = 0; a < 3; ++a) {
      const M go = next[a] && active;
      base += lane_select(go, jump[a], izero);
      rem[a] -= lane_select(go, izero + IE(1), izero);
      frac0[a] -= lane_select(go, stepf[a], zero);
      tmax[a] += lane_select(go, tdelta[a], zero);
    }
  }
}

// Forward policy: the segment's integral, len/2·(f(node a) + f(node b)),
// with f the trilinear interpolant of the cell's corners — the same sum as
// Σ w·v over the corner weights, in fewer operations.
template <class L>
struct GatherCorners {
  using I = typename Lanes<L>::Int;
  using IE = typename Lanes<L>::IntElem;
  const float* v;
  IE sy, sz;
  L sum = L{};
  NEB_CPU_GPU NEB_INLINE static L trilinear(const L c[8], const L f[3]) {
    const L x00 = c[0] + f[0] * (c[1] - c[0]), x10 = c[2] + f[0] * (c[3] - c[2]);
    const L x01 = c[4] + f[0] * (c[5] - c[4]), x11 = c[6] + f[0] * (c[7] - c[6]);
    const L y0 = x00 + f[1] * (x10 - x00), y1 = x01 + f[1] * (x11 - x01);
    return y0 + f[2] * (y1 - y0);
  }
  NEB_CPU_GPU NEB_INLINE void operator()(I base, const Segment<L>& s, typename Lanes<L>::Mask m) {
    const I b1 = base + sy, b2 = base + sz, b3 = b2 + sy;
    L c[8];
    lane_gather_pair(v, base, m, c[0], c[1]);
    lane_gather_pair(v, b1, m, c[2], c[3]);
    lane_gather_pair(v, b2, m, c[4], c[5]);
    lane_gather_pair(v, b3, m, c[6], c[7]);
    sum += s.half * (trilinear(c, s.a) + trilinear(c, s.b));
  }
};

// Backward policy: the transpose scatters value·w onto the same corners.
template <class L>
struct ScatterCorners {
  using I = typename Lanes<L>::Int;
  using IE = typename Lanes<L>::IntElem;
  float* v;
  IE sy, sz;
  L value;
  NEB_CPU_GPU NEB_INLINE void operator()(I base, const Segment<L>& s, typename Lanes<L>::Mask m) {
    L w[8];
    s.weights(w);
    for (int k = 0; k < 8; ++k) w[k] = value * w[k];
    lane_scatter_add_corners(v, base, sy, sz, w, m);
  }
};

}  // namespace neb
