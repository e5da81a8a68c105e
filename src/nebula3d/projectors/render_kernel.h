// The render's per-pixel kernel, written once for the CPU (lanes of one image
// row) and the GPU (one thread per pixel; gpu/projector_cuda.cu): each
// pixel's camera ray, then the exact emission–absorption integral along it.
// Test: tests/render_test.cpp (CPU) and tests/backend_test.cpp (GPU = CPU).
// It lives beside ray_walk.h, the walk it integrates along, so that gpu/
// and render/ both look down to it.
#pragma once
#include <cfloat>
#include <cmath>

#include "nebula3d/core/lanes.h"
#include "nebula3d/projectors/ray_walk.h"

namespace neb {

// A camera's rays in grid coordinates (all of a view's pixels from a few
// numbers, so that the GPU gets them in one small struct).
struct RenderRays {
  int projection;           // 0 orthographic, 1 perspective, 2 fisheye (Projection's order)
  int width, height;
  float origin[3];          // orthographic: start of pixel (0, 0)'s ray
  float du[3], dv[3];       // orthographic: steps to the next column and row
  float dir[3], right[3], up[3];
  float eye[3];             // perspective and fisheye
  float tan_half;           // perspective: tan(fov / 2)
  float h;                  // voxel size: grid-unit integrals to world units
  float kappa;              // optical depth per unit of integrated emission
};

// Pixel (c, row)'s ray: origin, unit direction and where it starts; false
// outside a fisheye's disc (the pixel stays black).
NEB_CPU_GPU NEB_INLINE bool camera_ray(const RenderRays& r, int c, int row, float o[3], float d[3], float& t_min) {
  if (r.projection == 0) {
    for (int a = 0; a < 3; ++a) {
      o[a] = r.origin[a] + float(c) * r.du[a] + float(row) * r.dv[a];
      d[a] = r.dir[a];
    }
    t_min = -FLT_MAX;
    return true;
  }
  float sx, sy, sz;  // the direction in the camera's frame (right, up, forward)
  if (r.projection == 1) {
    sx = (2.0f * (float(c) + 0.5f) / float(r.width) - 1.0f) * r.tan_half * float(r.width) / float(r.height);
    sy = (1.0f - 2.0f * (float(row) + 0.5f) / float(r.height)) * r.tan_half;
    sz = 1.0f;
    const float len = sqrtf(sx * sx + sy * sy + 1.0f);
    sx /= len;
    sy /= len;
    sz /= len;
  } else {
    // Azimuthal-equidistant: distance from the image centre ∝ angle from the
    // view direction, 90° at the rim of the inscribed disc.
    const float u = 2.0f * (float(c) + 0.5f) / float(r.width) - 1.0f;
    const float v = 1.0f - 2.0f * (float(row) + 0.5f) / float(r.height);
    const float rho = sqrtf(u * u + v * v);
    if (rho > 1.0f) return false;
    const float theta = rho * 1.57079632679f, phi = atan2f(v, u);
    sx = sinf(theta) * cosf(phi);
    sy = sinf(theta) * sinf(phi);
    sz = cosf(theta);
  }
  for (int a = 0; a < 3; ++a) {
    o[a] = r.eye[a];
    d[a] = sz * r.dir[a] + sx * r.right[a] + sy * r.up[a];
  }
  t_min = 0;
  return true;
}

// Front to back along each lane's ray: each cell segment's exact emission
// integral, dimmed by the transmittance accumulated in front of it
// (absorption ∝ density, factor kappa). With kappa = 0 it is the forward
// projector's line integral.
template <class L>
struct EmissionAbsorption {
  const RayGrid& grid;
  const float* data;
  float h, kappa;
  L sum{}, transmittance = L{} + 1.0f;
  NEB_CPU_GPU NEB_INLINE void operator()(typename Lanes<L>::Int base, const Segment<L>& seg,
                                         typename Lanes<L>::Mask m) {
    using IE = typename Lanes<L>::IntElem;
    GatherCorners<L> gc{data, IE(grid.stride[1]), IE(grid.stride[2])};
    gc(base, seg, m);
    const L e = gc.sum * h;
    sum += transmittance * e;
    if (kappa > 0) transmittance *= lane_exp(-kappa * e);
  }
};
template <class L>
NEB_CPU_GPU NEB_INLINE L emission_absorption(const RayGrid& grid, const float* data, const L o[3], const L d[3], L t_min,
                                             typename Lanes<L>::Mask start, float h, float kappa) {
  EmissionAbsorption<L> acc{grid, data, h, kappa};
  walk_ray(grid, o, d, acc, t_min, L{} + FLT_MAX, start);
  return acc.sum;
}

}  // namespace neb
