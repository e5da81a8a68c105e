#include "nebula3d/projectors/occupancy.h"

#include <algorithm>
#include <cfloat>
#include <cmath>

namespace neb {

Occupancy::Occupancy(const Field& f, const RayGrid& g) {
  for (int a = 0; a < 3; ++a) {
    lo_[a] = g.cell_lo[a];
    hi_[a] = g.cell_hi[a];
    n_[a] = std::max(1, (hi_[a] - lo_[a] + kBlock - 1) / kBlock);
  }
  full_.assign(std::size_t(n_[0]) * n_[1] * n_[2], 0);
  // A nonzero sample s touches the cells s − 1 and s on each axis. Blocks are
  // marked for the cells s − 2 … s + 1, one cell more on each side, so that a
  // coarse walk that rounds onto the wrong side of a block face still finds
  // every block whose cells the exact ray crosses.
  const Box3& b = f.box();
  const Index3 e = f.padded_extent();
  auto block_range = [&](int a, int s, int& b0, int& b1) {
    const int c0 = std::max(lo_[a], s - 2), c1 = std::min(hi_[a] - 1, s + 1);
    b0 = (c0 - lo_[a]) / kBlock;
    b1 = (c1 - lo_[a]) / kBlock;
    return c0 <= c1;
  };
  const float* v = f.data();
  for (int k = 0; k < e.z; ++k)
    for (int j = 0; j < e.y; ++j) {
      const float* row = v + std::int64_t(k) * f.stride_z() + std::int64_t(j) * f.stride_y();
      for (int i = 0; i < e.x; ++i) {
        if (row[i] == 0.0f) continue;
        const int s[3] = {b.lo.x - 1 + i, b.lo.y - 1 + j, b.lo.z - 1 + k};
        int r[3][2];
        bool inside = true;
        for (int a = 0; a < 3; ++a) inside = block_range(a, s[a], r[a][0], r[a][1]) && inside;
        if (!inside) continue;
        for (int bz = r[2][0]; bz <= r[2][1]; ++bz)
          for (int by = r[1][0]; by <= r[1][1]; ++by)
            for (int bx = r[0][0]; bx <= r[0][1]; ++bx) full_[(std::int64_t(bz) * n_[1] + by) * n_[0] + bx] = 1;
      }
    }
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
