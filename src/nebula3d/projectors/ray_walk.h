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
// Tests: tests/projector_test.cpp (chord lengths, linear fields, single-voxel
// hat integral, adjoint dot products, bricks summing to the whole).
#pragma once
#include <cfloat>
#include <cmath>
#include <cstdint>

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
// [0,1]³) and the rule's weight len/2.
struct CellSegment {
  float a[3], b[3];
  float half;
  // The 8 corner weights, corner (α,β,γ) at w[α + 2β + 4γ].
  NEB_CPU_GPU NEB_INLINE void weights(float w[8]) const {
    const float ya1 = a[1] * half, ya0 = half - ya1, yb1 = b[1] * half, yb0 = half - yb1;
    const float qa[4] = {ya0 * (1 - a[2]), ya1 * (1 - a[2]), ya0 * a[2], ya1 * a[2]};
    const float qb[4] = {yb0 * (1 - b[2]), yb1 * (1 - b[2]), yb0 * b[2], yb1 * b[2]};
    for (int q = 0; q < 4; ++q) {
      w[2 * q] = (1 - a[0]) * qa[q] + (1 - b[0]) * qb[q];
      w[2 * q + 1] = a[0] * qa[q] + b[0] * qb[q];
    }
  }
};

// Walks the ray o + t·d (grid units, |d| = 1) through the cells of g and calls
// visit(base, segment) for each crossed cell with the storage index of its
// (0,0,0) corner and the segment's Gauss nodes.
// Only t ≥ t_min is walked (0 for a camera inside or near the volume).
template <class Visit>
NEB_CPU_GPU NEB_INLINE void walk_ray(const RayGrid& g, const float o[3], const float d[3], Visit&& visit,
                                     float t_min = -FLT_MAX) {
  // Clip to the box of the cells (slab method).
  float t0 = t_min, t1 = FLT_MAX;
  for (int a = 0; a < 3; ++a) {
    if (d[a] != 0.0f) {
      const float inv = 1.0f / d[a];
      const float ta = (float(g.cell_lo[a]) - o[a]) * inv, tb = (float(g.cell_hi[a]) - o[a]) * inv;
      t0 = fmaxf(t0, fminf(ta, tb));
      t1 = fminf(t1, fmaxf(ta, tb));
    } else if (!(o[a] >= float(g.cell_lo[a]) && o[a] < float(g.cell_hi[a]))) {
      // Half-open, so that a ray lying in the plane between two slabs of cells
      // is walked by one of them only. (On the outer face the field is zero.)
      return;
    }
  }
  if (!(t1 > t0)) return;

  // Set up the 3D DDA at the entry point.
  int cell[3], step[3];
  float tmax[3], tdelta[3], frac0[3];
  std::int64_t base = 0, jump[3];
  for (int a = 0; a < 3; ++a) {
    const float p = o[a] + t0 * d[a];
    int c;
    if (d[a] > 0.0f) {
      c = int(floorf(p));
      step[a] = 1;
    } else if (d[a] < 0.0f) {
      c = int(ceilf(p)) - 1;
      step[a] = -1;
    } else {
      c = int(floorf(p));
      step[a] = 0;
    }
    c = c < g.cell_lo[a] ? g.cell_lo[a] : (c >= g.cell_hi[a] ? g.cell_hi[a] - 1 : c);
    cell[a] = c;
    tmax[a] = step[a] == 0 ? FLT_MAX : (float(c + (step[a] > 0)) - o[a]) / d[a];
    tdelta[a] = step[a] == 0 ? 0.0f : 1.0f / fabsf(d[a]);
    base += std::int64_t(c - g.origin[a]) * g.stride[a];
    jump[a] = step[a] * g.stride[a];
    frac0[a] = o[a] - float(c);
  }

  constexpr float kGauss = 0.28867513459481287f;  // 1/(2√3)
  float t = t0;
  for (;;) {
    // Branch-free choice of the axis whose boundary comes first.
    const int a01 = tmax[1] < tmax[0];
    const float m01 = a01 ? tmax[1] : tmax[0];
    const int a = tmax[2] < m01 ? 2 : a01;
    const float tn = fminf(tmax[a], t1);
    const float len = tn - t;
    if (len > 0.0f) {
      // Exact segment integral by two-point Gauss–Legendre.
      const float tm = 0.5f * (t + tn), hw = len * kGauss;
      const float ta = tm - hw, tb = tm + hw;
      const float xa = frac0[0] + ta * d[0], xb = frac0[0] + tb * d[0];
      const float ya = frac0[1] + ta * d[1], yb = frac0[1] + tb * d[1];
      const float za = frac0[2] + ta * d[2], zb = frac0[2] + tb * d[2];
      visit(base, CellSegment{{xa, ya, za}, {xb, yb, zb}, 0.5f * len});
    }
    if (tn >= t1) break;
    t = tn;
    cell[a] += step[a];
    if (cell[a] < g.cell_lo[a] || cell[a] >= g.cell_hi[a]) break;
    base += jump[a];
    frac0[a] -= float(step[a]);
    tmax[a] += tdelta[a];
  }
}

// Forward policy: the segment's integral, len/2·(f(node a) + f(node b)),
// with f the trilinear interpolant of the cell's corners — the same sum as
// Σ w·v over the corner weights, in fewer operations.
struct GatherCorners {
  const float* v;
  std::int64_t sy, sz;
  float sum = 0.0f;
  NEB_CPU_GPU NEB_INLINE static float trilinear(const float c[8], const float f[3]) {
    const float x00 = c[0] + f[0] * (c[1] - c[0]), x10 = c[2] + f[0] * (c[3] - c[2]);
    const float x01 = c[4] + f[0] * (c[5] - c[4]), x11 = c[6] + f[0] * (c[7] - c[6]);
    const float y0 = x00 + f[1] * (x10 - x00), y1 = x01 + f[1] * (x11 - x01);
    return y0 + f[2] * (y1 - y0);
  }
  NEB_CPU_GPU NEB_INLINE void operator()(std::int64_t base, const CellSegment& s) {
    const float* p = v + base;
    const float c[8] = {p[0], p[1], p[sy], p[sy + 1], p[sz], p[sz + 1], p[sy + sz], p[sy + sz + 1]};
    sum += s.half * (trilinear(c, s.a) + trilinear(c, s.b));
  }
};

// Adds to a sample: plainly on the CPU, where the caller owns the cells it
// walks; atomically on the GPU, where rays of one view run concurrently.
NEB_CPU_GPU NEB_INLINE void add_to_sample(float* p, float x) {
#ifdef NEB_IS_GPU_CODE
  atomicAdd(p, x);
#else
  *p += x;
#endif
}

// Backward policy: the transpose scatters value·w onto the same corners.
struct ScatterCorners {
  float* v;
  std::int64_t sy, sz;
  float value;
  NEB_CPU_GPU NEB_INLINE void operator()(std::int64_t base, const CellSegment& s) {
    float w[8];
    s.weights(w);
    float* p = v + base;
    add_to_sample(p, value * w[0]);
    add_to_sample(p + 1, value * w[1]);
    add_to_sample(p + sy, value * w[2]);
    add_to_sample(p + sy + 1, value * w[3]);
    add_to_sample(p + sz, value * w[4]);
    add_to_sample(p + sz + 1, value * w[5]);
    add_to_sample(p + sy + sz, value * w[6]);
    add_to_sample(p + sy + sz + 1, value * w[7]);
  }
};

}  // namespace neb
