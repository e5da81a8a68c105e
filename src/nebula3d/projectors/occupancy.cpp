#include "nebula3d/projectors/occupancy.h"

#include <algorithm>
#include <cfloat>
#include <cmath>

#include "nebula3d/core/parallel.h"

namespace neb {

Occupancy::Occupancy(const Field& f, const RayGrid& g) {
  for (int a = 0; a < 3; ++a) {
    lo_[a] = g.cell_lo[a];
    hi_[a] = g.cell_hi[a];
    n_[a] = std::max(1, (hi_[a] - lo_[a] + kBlock - 1) / kBlock);
  }
  full_.assign(std::size_t(n_[0]) * n_[1] * n_[2], 0);
  // Block b (cells c0 ≤ c < c1 on each axis) is occupied when a sample in
  // [c0 − 1, c1 + 1] is nonzero: the cells' own corners plus one cell more
  // on each side, so that a coarse walk that rounds onto the wrong side of a
  // block face still finds every block whose cells the exact ray crosses.
  // A block stops scanning at its first nonzero, so dense volumes cost little.
  const Box3& box = f.box();
  const int s_lo[3] = {box.lo.x - 1, box.lo.y - 1, box.lo.z - 1}, s_hi[3] = {box.hi.x, box.hi.y, box.hi.z};
  const float* v = f.data();
  parallel_for(std::int64_t(n_[1]) * n_[2], [&](std::int64_t yz) {
    const int by = int(yz % n_[1]), bz = int(yz / n_[1]);
    for (int bx = 0; bx < n_[0]; ++bx) {
      const int b[3] = {bx, by, bz};
      int r0[3], r1[3];
      for (int a = 0; a < 3; ++a) {
        r0[a] = std::max(s_lo[a], lo_[a] + b[a] * kBlock - 1);
        r1[a] = std::min(s_hi[a], std::min(hi_[a], lo_[a] + (b[a] + 1) * kBlock) + 1);
      }
      bool any = false;
      for (int k = r0[2]; k <= r1[2] && !any; ++k)
        for (int j = r0[1]; j <= r1[1] && !any; ++j) {
          const float* row = v + f.index(r0[0], j, k);
          for (int i = 0; i <= r1[0] - r0[0]; ++i) any |= row[i] != 0.0f;
        }
      full_[(std::int64_t(bz) * n_[1] + by) * n_[0] + bx] = any;
    }
  });
  for (std::uint8_t q : full_) occupied_count_ += q;
  near_ = full_;
  for (int bz = 0; bz < n_[2]; ++bz)
    for (int by = 0; by < n_[1]; ++by)
      for (int bx = 0; bx < n_[0]; ++bx) {
        if (!full_[(std::int64_t(bz) * n_[1] + by) * n_[0] + bx]) continue;
        for (int z = std::max(0, bz - 1); z <= std::min(n_[2] - 1, bz + 1); ++z)
          for (int y = std::max(0, by - 1); y <= std::min(n_[1] - 1, by + 1); ++y)
            for (int x = std::max(0, bx - 1); x <= std::min(n_[0] - 1, bx + 1); ++x)
              near_[(std::int64_t(z) * n_[1] + y) * n_[0] + x] = 1;
      }
}

float Occupancy::first_hit(const Grid& grid, const float o[3], const float d[3], float t0, float t1) const {
  int bc[3], step[3];
  float tmax[3], tdelta[3];
  for (int a = 0; a < 3; ++a) {
    const float p = o[a] + t0 * d[a];
    bc[a] = std::clamp(int(std::floor((p - float(lo_[a])) / kBlock)), 0, n_[a] - 1);
    if (d[a] > 0) {
      step[a] = 1;
      tmax[a] = (float(lo_[a] + (bc[a] + 1) * kBlock) - o[a]) / d[a];
      tdelta[a] = kBlock / d[a];
    } else if (d[a] < 0) {
      step[a] = -1;
      tmax[a] = (float(lo_[a] + bc[a] * kBlock) - o[a]) / d[a];
      tdelta[a] = -kBlock / d[a];
    } else {
      step[a] = 0;
      tmax[a] = FLT_MAX;
      tdelta[a] = 0;
    }
  }
  float t = t0;
  for (;;) {
    if (grid[(std::int64_t(bc[2]) * n_[1] + bc[1]) * n_[0] + bc[0]]) return t;
    const int a = tmax[0] <= tmax[1] ? (tmax[0] <= tmax[2] ? 0 : 2) : (tmax[1] <= tmax[2] ? 1 : 2);
    t = tmax[a];
    if (t >= t1) return FLT_MAX;
    bc[a] += step[a];
    tmax[a] += tdelta[a];
    if (bc[a] < 0 || bc[a] >= n_[a]) {  // beyond the grid (in the pad): still the outermost block
      bc[a] -= step[a];
      tmax[a] = FLT_MAX;
    }
  }
}

bool Occupancy::span(const Grid& grid, int pad, const float o[3], const float d[3], float& t_a, float& t_b) const {
  if (occupied_count_ == 0) return false;
  // Clip to the box of the cells, as walk_ray does (grown by pad; positions
  // outside the grid count as in the nearest block).
  float t0 = -FLT_MAX, t1 = FLT_MAX;
  for (int a = 0; a < 3; ++a) {
    const float lo = float(lo_[a] - pad), hi = float(hi_[a] + pad);
    if (d[a] != 0.0f) {
      const float ta = (lo - o[a]) / d[a], tb = (hi - o[a]) / d[a];
      t0 = std::max(t0, std::min(ta, tb));
      t1 = std::min(t1, std::max(ta, tb));
    } else if (!(o[a] >= lo && o[a] < hi)) {
      return false;
    }
  }
  if (!(t1 > t0)) return false;
  const float first = first_hit(grid, o, d, t0, t1);
  if (first == FLT_MAX) return false;
  const float back[3] = {-d[0], -d[1], -d[2]};
  const float last = -first_hit(grid, o, back, -t1, -t0);  // the same walk from the far end
  // A margin of many roundings: the walk may start or end a little inside an
  // empty block, which adds zeros.
  t_a = first - 1e-4f * (std::abs(first) + kBlock);
  t_b = last + 1e-4f * (std::abs(last) + kBlock);
  return true;
}

}  // namespace neb
