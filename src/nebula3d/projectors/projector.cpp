#include "nebula3d/projectors/projector.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <optional>

#include "nebula3d/core/parallel.h"
#include "nebula3d/projectors/occupancy.h"

namespace neb {

ViewRays make_view_rays(const VolumeGeometry& g, const View& v) {
  ViewRays r{};
  const Vec3 o = g.to_grid(v.ray_origin(0, 0));
  const Vec3 du = (v.pixel_size / g.voxel_size) * v.right();
  const Vec3 dv = (-v.pixel_size / g.voxel_size) * v.up;
  for (int a = 0; a < 3; ++a) {
    r.origin[a] = float(o[a]);
    r.du[a] = float(du[a]);
    r.dv[a] = float(dv[a]);
    r.dir[a] = float(v.direction[a]);
  }
  r.width = v.width;
  r.height = v.height;
  r.scale = float(g.voxel_size);
  return r;
}

RayGrid ray_grid(const Field& f) {
  RayGrid g{};
  g.stride[0] = 1;
  g.stride[1] = f.stride_y();
  g.stride[2] = f.stride_z();
  const Box3& b = f.box();
  for (int a = 0; a < 3; ++a) {
    g.origin[a] = b.lo[a] - 1;
    g.cell_lo[a] = b.lo[a] - 1;
    g.cell_hi[a] = b.hi[a];
  }
  return g;
}

namespace {

// Eight lanes address storage with 32-bit indices.
bool lanes_fit(const Field& f) { return f.storage_size() < (std::size_t(1) << 31) - 1; }

// Rows [r0, r1) of one view's image (first points at row r0). Packets go down
// a column of the block before moving right: vertically adjacent rays share
// half their cells' samples, which are then still in L1 (a whole row's rays
// touch more samples than L1 holds).
constexpr int kRowBlock = 8;

void project_rows(const RayGrid& g, const float* field, const ViewRays& vr, int r0, int r1, float* first,
                  bool lanes, const Occupancy* occupancy) {
#ifdef NEB_HAVE_F8
  if (lanes) {
    const F8 last = F8{} + float(vr.width - 1);
    // The packet's rays are at most 3.5 pixels from its middle one.
    const float du = std::sqrt(vr.du[0] * vr.du[0] + vr.du[1] * vr.du[1] + vr.du[2] * vr.du[2]);
    const bool packet_span = 3.5f * du < 0.99f * Occupancy::kBlock;
    for (int c0 = 0; c0 < vr.width; c0 += 8) {
      const F8 c = lane_min(f8_iota() + float(c0), last);  // a short row's spare lanes repeat its last pixel
      for (int r = r0; r < r1; ++r) {
        F8 s{};
        if (!occupancy) {
          s = project_pixels<F8>(g, field, vr, c, r);
        } else if (packet_span) {
          // One span for the packet, from the ray through its middle.
          float o[3], d[3], ta = 0, tb = 0;
          pixel_rays(vr, 0.5f * (float(c0) + std::min(float(c0 + 7), float(vr.width - 1))), r, o, d);
          if (occupancy->span_near(o, d, ta, tb))
            s = project_pixels<F8>(g, field, vr, c, r, F8{} + ta, F8{} + tb);
        } else {
          F8 t_a, t_b;
          I8 start;
          for (int l = 0; l < 8; ++l) {
            float o[3], d[3], ta = 0, tb = 0;
            pixel_rays(vr, c[l], r, o, d);
            lane_set(start, l, occupancy->span(o, d, ta, tb));
            lane_set(t_a, l, ta);
            lane_set(t_b, l, tb);
          }
          if (lane_any(start)) s = project_pixels<F8>(g, field, vr, c, r, t_a, t_b, start);
        }
        float* out = first + std::int64_t(r - r0) * vr.width;
        for (int l = 0; l < 8 && c0 + l < vr.width; ++l) out[c0 + l] = s[l];
      }
    }
    return;
  }
#endif
  (void)lanes;
  (void)occupancy;
  for (int r = r0; r < r1; ++r)
    for (int c = 0; c < vr.width; ++c) first[std::int64_t(r - r0) * vr.width + c] = project_pixel(g, field, vr, c, r);
}

void backproject_rows(const RayGrid& g, float* field, const ViewRays& vr, int r0, int r1, const float* first,
                      bool lanes) {
#ifdef NEB_HAVE_F8
  if (lanes) {
    const F8 last = F8{} + float(vr.width - 1);
    for (int c0 = 0; c0 < vr.width; c0 += 8) {
      const F8 c = lane_min(f8_iota() + float(c0), last);  // spare lanes repeat the last pixel with value 0
      for (int r = r0; r < r1; ++r) {
        const float* in = first + std::int64_t(r - r0) * vr.width;
        F8 value{};
        bool any = false;
        for (int l = 0; l < 8 && c0 + l < vr.width; ++l) any |= (value[l] = in[c0 + l]) != 0.0f;
        if (any) backproject_pixels<F8>(g, field, vr, c, r, value);
      }
    }
    return;
  }
#endif
  (void)lanes;
  for (int r = r0; r < r1; ++r)
    for (int c = 0; c < vr.width; ++c) {
      const float value = first[std::int64_t(r - r0) * vr.width + c];
      if (value != 0.0f) backproject_pixel(g, field, vr, c, r, value);
    }
}

}  // namespace

Projector::Projector(const VolumeGeometry& g, const Box3& brick, std::vector<View> views)
    : geometry_(g), brick_(brick), views_(std::move(views)) {
  offsets_.push_back(0);
  for (const View& v : views_) {
    rays_.push_back(make_view_rays(g, v));
    offsets_.push_back(offsets_.back() + v.pixel_count());
  }
}

void Projector::forward(const Field& x, float* images) const {
  const RayGrid grid = ray_grid(x);
  // One task per block of image rows of every view: rays write disjoint pixels.
  std::vector<std::int64_t> first{0};
  for (const View& v : views_) first.push_back(first.back() + (v.height + kRowBlock - 1) / kRowBlock);
  const float* field = x.data();
  const bool lanes = lanes_fit(x);
  // Rays skip the empty blocks before and after the object (exact: they hold
  // only zeros); a volume with no empty block is walked whole. The occupancy
  // scan reads the volume up to ~3× (where it is empty), so it is made only
  // when the rays walk it many times over: not for a single view of about
  // one pixel per voxel column, such as the Earth-view constraint's B.
  int longest = 0;
  for (int a = 0; a < 3; ++a) longest = std::max(longest, grid.cell_hi[a] - grid.cell_lo[a]);
  std::optional<Occupancy> occupancy;
  if (range_size() * longest >= 4 * std::int64_t(x.storage_size())) occupancy.emplace(x, grid);
  const Occupancy* skip = occupancy && !occupancy->all_occupied() ? &*occupancy : nullptr;
  parallel_for(first.back(), [&](std::int64_t i) {
    const int k = int(std::upper_bound(first.begin(), first.end(), i) - first.begin()) - 1;
    const ViewRays& vr = rays_[k];
    const int r0 = int(i - first[k]) * kRowBlock, r1 = std::min(vr.height, r0 + kRowBlock);
    project_rows(grid, field, vr, r0, r1, images + offsets_[k] + std::int64_t(r0) * vr.width, lanes, skip);
  });
}

void Projector::backward(const float* images, Field& x) const {
  std::memset(x.data(), 0, x.storage_size() * sizeof(float));
  const RayGrid whole = ray_grid(x);
  const int cells_z = whole.cell_hi[2] - whole.cell_lo[2];
  // Slabs of z-cells; slab s writes sample planes [z_s, z_{s+1}], so slabs of
  // one parity never share a plane. Each task takes one slab through every
  // view: two barriers per call, and with several slabs per thread the
  // dynamic schedule evens out slabs that rays cross unequally.
  const int slabs = std::max(1, std::min(4 * thread_count(), cells_z));
  std::vector<int> bounds(slabs + 1);
  for (int s = 0; s <= slabs; ++s) bounds[s] = whole.cell_lo[2] + int(std::int64_t(cells_z) * s / slabs);
  float* field = x.data();
  const bool lanes = lanes_fit(x);
  for (int parity = 0; parity < 2; ++parity) {
    parallel_for((slabs + 1 - parity) / 2, [&](std::int64_t task) {
      const int s = 2 * int(task) + parity;
      RayGrid g = whole;
      g.cell_lo[2] = bounds[s];
      g.cell_hi[2] = bounds[s + 1];
      for (int k = 0; k < int(views_.size()); ++k) {
        const ViewRays& vr = rays_[k];
        const float* img = images + offsets_[k];
        for (int r0 = 0; r0 < vr.height; r0 += kRowBlock)
          backproject_rows(g, field, vr, r0, std::min(vr.height, r0 + kRowBlock), img + std::int64_t(r0) * vr.width,
                           lanes);
      }
    });
  }
  x.zero_halo();
}

}  // namespace neb
