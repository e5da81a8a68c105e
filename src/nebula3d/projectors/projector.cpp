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
  // Components below 1e-12 of their vector are rounding left by rotations
  // (cos 90° = 6e-17): they move no ray by a float's resolution, and zeroing
  // them lets axis-aligned views share walks (ray_families.h).
  auto clean = [](Vec3 x, float out[3]) {
    const double tiny = 1e-12 * std::sqrt(dot(x, x));
    for (int a = 0; a < 3; ++a) out[a] = std::abs(x[a]) < tiny ? 0.0f : float(x[a]);
  };
  for (int a = 0; a < 3; ++a) r.origin[a] = float(o[a]);
  clean(du, r.du);
  clean(dv, r.dv);
  clean(v.direction, r.dir);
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

// Packets of lanes address storage with 32-bit indices.
bool lanes_fit(const Field& f) { return f.storage_size() < (std::size_t(1) << 31) - 1; }

// Rows [r0, r1) of one view's image (first points at row r0), in packets of
// P's width of neighbouring pixels of a row (P = float: one pixel, 64-bit
// indices). Packets go down a column of the block before moving right:
// vertically adjacent rays share half their cells' samples, which are then
// still in L1 (a whole row's rays touch more samples than L1 holds).
constexpr int kRowBlock = 8;

template <class P>
void project_rows(const RayGrid& g, const float* field, const ViewRays& vr, int r0, int r1, float* first,
                  const Occupancy* occupancy) {
  using M = typename Lanes<P>::Mask;
  constexpr int W = Lanes<P>::width;
  const P last = P{} + float(vr.width - 1);
  // The packet's rays are at most (W - 1)/2 pixels from its middle one.
  const float du = std::sqrt(vr.du[0] * vr.du[0] + vr.du[1] * vr.du[1] + vr.du[2] * vr.du[2]);
  const bool packet_span = 0.5f * (W - 1) * du < 0.99f * Occupancy::kBlock;
  for (int c0 = 0; c0 < vr.width; c0 += W) {
    const P c = lane_min(lane_iota<P>() + float(c0), last);  // a short row's spare lanes repeat its last pixel
    for (int r = r0; r < r1; ++r) {
      P s{};
      if (!occupancy) {
        s = project_pixels<P>(g, field, vr, c, r);
      } else if (packet_span) {
        // One span for the packet, from the ray through its middle.
        float o[3], d[3], ta = 0, tb = 0;
        pixel_rays(vr, 0.5f * (float(c0) + std::min(float(c0 + W - 1), float(vr.width - 1))), r, o, d);
        if (occupancy->span_near(o, d, ta, tb)) s = project_pixels<P>(g, field, vr, c, r, P{} + ta, P{} + tb);
      } else {
        P t_a{}, t_b{};
        M start{};
        for (int l = 0; l < W; ++l) {
          float o[3], d[3], ta = 0, tb = 0;
          pixel_rays(vr, lane_get(c, l), r, o, d);
          lane_set(start, l, occupancy->span(o, d, ta, tb));
          lane_set(t_a, l, ta);
          lane_set(t_b, l, tb);
        }
        if (lane_any(start)) s = project_pixels<P>(g, field, vr, c, r, t_a, t_b, start);
      }
      float* out = first + std::int64_t(r - r0) * vr.width;
      for (int l = 0; l < W && c0 + l < vr.width; ++l) out[c0 + l] = lane_get(s, l);
    }
  }
}

template <class P>
void backproject_rows(const RayGrid& g, float* field, const ViewRays& vr, int r0, int r1, const float* first) {
  constexpr int W = Lanes<P>::width;
  const P last = P{} + float(vr.width - 1);
  for (int c0 = 0; c0 < vr.width; c0 += W) {
    const P c = lane_min(lane_iota<P>() + float(c0), last);  // spare lanes repeat the last pixel with value 0
    for (int r = r0; r < r1; ++r) {
      const float* in = first + std::int64_t(r - r0) * vr.width;
      P value{};
      bool any = false;
      for (int l = 0; l < W && c0 + l < vr.width; ++l) {
        lane_set(value, l, in[c0 + l]);
        any |= in[c0 + l] != 0.0f;
      }
      if (any) backproject_pixels<P>(g, field, vr, c, r, value);
    }
  }
}

// Member k of a family: its cell level (from g.cell_lo[a]) and its fraction
// along a, as pixel_rays and walk_ray place the ray; false if it misses g.
bool member_level(const RayGrid& g, const ViewRays& r, const FamilyPlan& p, int k, int& level, float& frac) {
  const float y = r.origin[p.axis] + float(k) * p.step;
  const float j = std::floor(y);
  if (!(j >= float(g.cell_lo[p.axis]) && j < float(g.cell_hi[p.axis]))) return false;
  level = int(j) - g.cell_lo[p.axis];
  frac = y - j;
  return true;
}

int level_count(const RayGrid& g, int axis) { return g.cell_hi[axis] - g.cell_lo[axis] + 1; }

// Families walked side by side (see over_levels); 8 to 64 made no
// measurable difference (docs/performance.md).
constexpr int kFamilyBlock = 32;

// A block of neighbouring families (kFamilyBlock of them) and their walks.
struct FamilyBlock {
  int count = 0, per_family = 0;
  std::vector<std::vector<FamilyTap>> taps;
  std::vector<float> levels;  // per family, per_family sums: G (forward) or V (backward)
  void reset(int families, int levels_per_family) {
    count = families;
    per_family = levels_per_family;
    taps.resize(std::size_t(families));
    levels.assign(std::size_t(families) * levels_per_family, 0.0f);
  }
  float* of(int f) { return levels.data() + std::size_t(f) * per_family; }
};

// Runs kernel(lane type, l, l_end, family) over levels [l0, l1) of the block's
// families: eight levels at a time for all families, then the rest. The
// block's families walk side by side, so a block of levels' samples that one
// family reads are still cached for its neighbours (at N = 256 a family's
// levels span 10 MB, far beyond L2).
template <class Kernel>
void over_levels(const FamilyBlock& b, int l0, int l1, bool lanes, Kernel&& kernel) {
  int l = l0;
#ifdef NEB_HAVE_F8
  if (lanes)
    for (; l + 8 <= l1; l += 8)
      for (int f = 0; f < b.count; ++f)
        if (!b.taps[f].empty()) kernel(F8{}, l, l + 8, f);
#endif
  (void)lanes;
  if (l < l1)
    for (int f = 0; f < b.count; ++f)
      if (!b.taps[f].empty()) kernel(0.0f, l, l1, f);
}

// Families [f0, f1) of a view that shares walks: one walk each, the levels'
// sums G, then every member pixel from its two levels.
void project_families(const RayGrid& g, const float* field, const ViewRays& r, const FamilyPlan& p, int f0, int f1,
                      bool lanes, float* image) {
  thread_local FamilyBlock b;
  const int levels = level_count(g, p.axis);
  b.reset(f1 - f0, levels);
  for (int f = 0; f < b.count; ++f) family_taps(g, r, p, f0 + f, b.taps[f]);
  const std::int64_t sa = g.stride[p.axis];
  over_levels(b, 0, levels, lanes, [&](auto lane, int l, int l_end, int f) {
    family_levels_forward<decltype(lane)>(field, b.taps[f].data(), int(b.taps[f].size()), sa, l, l_end, b.of(f));
  });
  for (int f = 0; f < b.count; ++f) {
    const float* G = b.of(f);
    for (int k = 0; k < p.members; ++k) {
      int l;
      float fr;
      image[(f0 + f) * p.family_stride + k * p.member_stride] =
          member_level(g, r, p, k, l, fr) ? r.scale * ((1.0f - fr) * G[l] + fr * G[l + 1]) : 0.0f;
    }
  }
}

// The transpose over levels [l0, l1) of g: each family's pixels spread onto
// their two levels, V, then onto the cells of the family's walk.
void backproject_families(const RayGrid& g, float* field, const ViewRays& r, const FamilyPlan& p, int l0, int l1,
                          bool lanes, const float* image) {
  thread_local FamilyBlock b;
  const int levels = level_count(g, p.axis);
  const std::int64_t sa = g.stride[p.axis];
  for (int f0 = 0; f0 < p.families; f0 += kFamilyBlock) {
    b.reset(std::min(p.families, f0 + kFamilyBlock) - f0, levels);
    for (int f = 0; f < b.count; ++f) {
      float* V = b.of(f);
      bool any = false;
      for (int k = 0; k < p.members; ++k) {
        const float value = image[(f0 + f) * p.family_stride + k * p.member_stride];
        int l;
        float fr;
        if (value == 0.0f || !member_level(g, r, p, k, l, fr)) continue;
        V[l] += r.scale * value * (1.0f - fr);
        V[l + 1] += r.scale * value * fr;
        any |= (l + 1 >= l0 && l < l1);
      }
      if (any)
        family_taps(g, r, p, f0 + f, b.taps[f]);
      else
        b.taps[f].clear();
    }
    over_levels(b, l0, l1, lanes, [&](auto lane, int l, int l_end, int f) {
      family_levels_backward<decltype(lane)>(field, b.taps[f].data(), int(b.taps[f].size()), sa, l, l_end, b.of(f));
    });
  }
}

}  // namespace

Projector::Projector(const VolumeGeometry& g, const Box3& brick, std::vector<View> views)
    : geometry_(g), brick_(brick), views_(std::move(views)) {
  offsets_.push_back(0);
  for (const View& v : views_) {
    rays_.push_back(make_view_rays(g, v));
    plans_.push_back(plan_families(rays_.back()));
    offsets_.push_back(offsets_.back() + v.pixel_count());
  }
}

void Projector::forward(const Field& x, float* images) const {
  const RayGrid grid = ray_grid(x);
  // One task per block of image rows of every view (or of families of
  // views that share walks): rays write disjoint pixels.
  std::vector<std::int64_t> first{0};
  std::int64_t walked = 0;  // pixels of views that walk ray by ray
  for (std::size_t k = 0; k < views_.size(); ++k) {
    const int units = plans_[k].shared ? plans_[k].families : views_[k].height;
    const int block = plans_[k].shared ? kFamilyBlock : kRowBlock;
    first.push_back(first.back() + (units + block - 1) / block);
    if (!plans_[k].shared) walked += views_[k].pixel_count();
  }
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
  if (walked * longest >= 4 * std::int64_t(x.storage_size())) occupancy.emplace(x, grid);
  const Occupancy* skip = occupancy && !occupancy->all_occupied() ? &*occupancy : nullptr;
  parallel_for(first.back(), [&](std::int64_t i) {
    const int k = int(std::upper_bound(first.begin(), first.end(), i) - first.begin()) - 1;
    const ViewRays& vr = rays_[k];
    const FamilyPlan& plan = plans_[k];
    if (plan.shared) {
      const int f0 = int(i - first[k]) * kFamilyBlock;
      project_families(grid, field, vr, plan, f0, std::min(plan.families, f0 + kFamilyBlock), lanes,
                       images + offsets_[k]);
      return;
    }
    const int r0 = int(i - first[k]) * kRowBlock, r1 = std::min(vr.height, r0 + kRowBlock);
    float* out = images + offsets_[k] + std::int64_t(r0) * vr.width;
    if (lanes)
      project_rows<CpuLanes>(grid, field, vr, r0, r1, out, skip);
    else
      project_rows<float>(grid, field, vr, r0, r1, out, skip);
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
        if (plans_[k].shared) continue;
        const ViewRays& vr = rays_[k];
        const float* img = images + offsets_[k];
        for (int r0 = 0; r0 < vr.height; r0 += kRowBlock) {
          const int r1 = std::min(vr.height, r0 + kRowBlock);
          if (lanes)
            backproject_rows<CpuLanes>(g, field, vr, r0, r1, img + std::int64_t(r0) * vr.width);
          else
            backproject_rows<float>(g, field, vr, r0, r1, img + std::int64_t(r0) * vr.width);
        }
      }
    });
  }
  // Views that share walks, by the axis of their levels: each task owns a
  // slab of levels (whole multiples of 8, the lanes' width) of every view.
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<int> group;
    for (int k = 0; k < int(views_.size()); ++k)
      if (plans_[k].shared && plans_[k].axis == axis) group.push_back(k);
    if (group.empty()) continue;
    const int levels = level_count(whole, axis);
    const int tasks = std::max(1, std::min(thread_count(), levels / 8));
    parallel_for(tasks, [&](std::int64_t task) {
      const int l0 = int(levels / 8 * task / tasks) * 8;
      const int l1 = task + 1 == tasks ? levels : int(levels / 8 * (task + 1) / tasks) * 8;
      for (int k : group) backproject_families(whole, field, rays_[k], plans_[k], l0, l1, lanes, images + offsets_[k]);
    });
  }
  x.zero_halo();
}

}  // namespace neb
