// The projection operator A of a view set restricted to one brick: forward
// (exact line integrals of the trilinear field, paper §5) and its exact
// transpose. Images of all views are stored one after another, view k at
// image_offset(k), rows top to bottom (CONTRACT §2).
#pragma once
#include <cstdint>
#include <vector>

#include "nebula3d/geometry/grid.h"
#include "nebula3d/geometry/view.h"
#include "nebula3d/projectors/ray_families.h"
#include "nebula3d/projectors/ray_walk.h"

namespace neb {

// Per-view ray parameters in grid coordinates, ready for the kernels.
struct ViewRays {
  float origin[3];  // start of pixel (0, 0)'s ray
  float du[3];      // step to the next column
  float dv[3];      // step to the next row (down)
  float dir[3];     // unit direction (grid units: world length / h)
  int width, height;
  float scale;      // h: grid-unit integrals to world units
};
ViewRays make_view_rays(const VolumeGeometry& g, const View& v);

// RayGrid over all cells that touch a field's samples (its halo included).
RayGrid ray_grid(const Field& f);

class Projector {
 public:
  Projector(const VolumeGeometry& g, const Box3& brick, std::vector<View> views);

  const std::vector<View>& views() const { return views_; }
  const std::vector<ViewRays>& view_rays() const { return rays_; }
  const Box3& brick() const { return brick_; }
  const VolumeGeometry& geometry() const { return geometry_; }
  std::int64_t range_size() const { return offsets_.back(); }
  std::int64_t image_offset(int k) const { return offsets_[k]; }
  // Whether view k's rays are whole-cell translates that share walks
  // (ray_families.h); such views take that path on the CPU.
  const FamilyPlan& family_plan(int k) const { return plans_[k]; }

  // images = A x: the brick's (partial) projection into every view.
  void forward(const Field& x, float* images) const;
  // x = Aᵀ images over the brick; the halo is left at zero. Race-free without
  // atomics: rays walked one by one go by z-slabs of cells in two phases (even,
  // then odd slabs), so that no two threads ever touch the same sample plane;
  // views that share walks go by slabs of levels, which share no sample.
  void backward(const float* images, Field& x) const;

 private:
  VolumeGeometry geometry_;
  Box3 brick_;
  std::vector<View> views_;
  std::vector<ViewRays> rays_;
  std::vector<FamilyPlan> plans_;
  std::vector<std::int64_t> offsets_;
};

// The rays of pixels (c, row), one per lane.
template <class L>
NEB_CPU_GPU NEB_INLINE void pixel_rays(const ViewRays& r, L c, int row, L o[3], L d[3]) {
  for (int a = 0; a < 3; ++a) {
    o[a] = r.origin[a] + c * r.du[a] + float(row) * r.dv[a];
    d[a] = L{} + r.dir[a];
  }
}

// Pixels' line integrals (forward kernel, write-once: L = float on the GPU,
// L = CpuLanes for 16 or 8 pixels of a row on the CPU). Test: tests/projector_test.cpp.
// Only rays' stretches t_min ≤ t ≤ t_max (all of them by default) of the
// lanes in start are walked: the CPU skips empty space (occupancy.h).
template <class L>
NEB_CPU_GPU NEB_INLINE L project_pixels(const RayGrid& g, const float* field, const ViewRays& r, L c, int row,
                                        L t_min = L{} - FLT_MAX, L t_max = L{} + FLT_MAX,
                                        typename Lanes<L>::Mask start = L{} == L{}) {
  using IE = typename Lanes<L>::IntElem;
  L o[3], d[3];
  pixel_rays(r, c, row, o, d);
  GatherCorners<L> gather{field, IE(g.stride[1]), IE(g.stride[2])};
  walk_ray(g, o, d, gather, t_min, t_max, start);
  return gather.sum * r.scale;
}
NEB_CPU_GPU inline float project_pixel(const RayGrid& g, const float* field, const ViewRays& r, int c, int row) {
  return project_pixels<float>(g, field, r, float(c), row);
}

// Pixels' transposes: scatter value·(weights) into the field (backward
// kernel; the CPU caller guarantees exclusive access to g's cells, the GPU
// uses atomic adds). Test: tests/projector_test.cpp.
template <class L>
NEB_CPU_GPU NEB_INLINE void backproject_pixels(const RayGrid& g, float* field, const ViewRays& r, L c, int row,
                                               L value) {
  using IE = typename Lanes<L>::IntElem;
  L o[3], d[3];
  pixel_rays(r, c, row, o, d);
  ScatterCorners<L> scatter{field, IE(g.stride[1]), IE(g.stride[2]), value * r.scale};
  walk_ray(g, o, d, scatter);
}
NEB_CPU_GPU inline void backproject_pixel(const RayGrid& g, float* field, const ViewRays& r, int c, int row,
                                          float value) {
  backproject_pixels<float>(g, field, r, float(c), row, value);
}

}  // namespace neb
