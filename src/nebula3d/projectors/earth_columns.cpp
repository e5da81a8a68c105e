#include "nebula3d/projectors/earth_columns.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "nebula3d/core/parallel.h"

namespace neb {

bool is_grid_earth_view(const VolumeGeometry& g, const View& v) {
  const double h = g.voxel_size, tol = 1e-9;
  auto near = [&](Vec3 a, Vec3 b) { return std::abs(a.x - b.x) < tol && std::abs(a.y - b.y) < tol && std::abs(a.z - b.z) < tol; };
  return near(v.direction, {0, 0, -1}) && near(v.up, {0, 1, 0}) && std::abs(v.pixel_size - h) < tol * h &&
         near(v.offset, {0, 0, 0}) && v.width == g.size.x && v.height == g.size.y;
}

EarthColumnOperator::EarthColumnOperator(const VolumeGeometry& g, const Box3& brick) : geometry_(g), brick_(brick) {}

void EarthColumnOperator::column_sums(const Field& x, float scale, float* d) const {
  const int nx = geometry_.size.x, ny = geometry_.size.y;
  std::fill(d, d + range_size(), 0.0f);
  const Index3 e = brick_.extent();
  // Rows of the image by rows j of the brick; each thread owns whole image
  // rows, and runs along x (contiguous) for every k.
  parallel_for(e.y, [&](std::int64_t jj) {
    const int j = brick_.lo.y + int(jj);
    float* row = d + std::int64_t(ny - 1 - j) * nx + brick_.lo.x;
    for (int k = brick_.lo.z; k < brick_.hi.z; ++k) {
      const float* src = x.data() + x.index(brick_.lo.x, j, k);
      for (int i = 0; i < e.x; ++i) row[i] += src[i];
    }
    for (int i = 0; i < e.x; ++i) row[i] *= scale;
  });
}

void EarthColumnOperator::apply(const Field& x, float* y) const { column_sums(x, float(geometry_.voxel_size), y); }

bool EarthColumnOperator::normal_diagonal(const Field& w, float* d) const {
  const double h = geometry_.voxel_size;
  column_sums(w, float(h * h), d);
  return true;
}

void EarthColumnOperator::adjoint(const float* y, Field& x) const {
  const int nx = geometry_.size.x, ny = geometry_.size.y;
  const float h = float(geometry_.voxel_size);
  const Index3 e = brick_.extent();
  x.zero_halo();
  parallel_for(e.z, [&](std::int64_t kk) {
    const int k = brick_.lo.z + int(kk);
    for (int j = brick_.lo.y; j < brick_.hi.y; ++j) {
      const float* row = y + std::int64_t(ny - 1 - j) * nx + brick_.lo.x;
      float* dst = x.data() + x.index(brick_.lo.x, j, k);
      for (int i = 0; i < e.x; ++i) dst[i] = h * row[i];
    }
  });
}

bool EarthColumnOperator::project_nonnegative(const Field& w, const float* r, Field& x) const {
  if (brick_.lo.z != 0 || brick_.hi.z != geometry_.size.z) return false;
  const int nx = geometry_.size.x, ny = geometry_.size.y;
  const double h = geometry_.voxel_size;
  const Index3 e = brick_.extent();
  parallel_for(e.y, [&](std::int64_t jj) {
    const int j = brick_.lo.y + int(jj);
    const float* res = r + std::int64_t(ny - 1 - j) * nx + brick_.lo.x;
    std::vector<double> sum(std::size_t(e.x), 0.0), wsum(std::size_t(e.x), 0.0), lambda(std::size_t(e.x), 0.0);
    for (int k = 0; k < e.z; ++k) {
      const float* xs = x.data() + x.index(brick_.lo.x, j, k);
      const float* ws = w.data() + w.index(brick_.lo.x, j, k);
      for (int i = 0; i < e.x; ++i) {
        sum[i] += xs[i];
        wsum[i] += ws[i];
      }
    }
    // The columns that take away, by Newton's method on
    // g(λ) = Σ max(x + λw, 0) − target, g' = Σ over the positive terms of w
    // (converged columns keep their λ; about 10 steps a row at 512³).
    std::vector<double> target(std::size_t(e.x), 0.0);
    std::vector<std::uint8_t> open(std::size_t(e.x), 0);
    int opened = 0;
    for (int i = 0; i < e.x; ++i) {
      // The unclamped step: the answer where r ≥ 0 (nothing clamps), and
      // Newton's start where r < 0, since Σ max(x + λw, 0) ≥ Σ (x + λw) =
      // target there puts it on the root's right side.
      lambda[i] = wsum[i] > 0 ? res[i] / h / wsum[i] : 0.0;
      target[i] = sum[i] + res[i] / h;
      if (res[i] >= 0) continue;
      if (target[i] <= 0) {
        lambda[i] = -HUGE_VAL;  // nothing left: the column empties
      } else {
        open[i] = 1;
        ++opened;
      }
    }
    std::vector<double> g(std::size_t(e.x)), slope(std::size_t(e.x));
    std::vector<int> few;  // the open columns, once they are few
    for (int step = 0; step < 64 && opened > 0; ++step) {
      // All columns of the row in one vectorised pass while many are open;
      // then only the open ones.
      const bool dense = opened * 8 > e.x;
      if (!dense) {
        few.clear();
        for (int i = 0; i < e.x; ++i)
          if (open[i]) few.push_back(i);
      }
      std::fill(g.begin(), g.end(), 0.0);
      std::fill(slope.begin(), slope.end(), 0.0);
      for (int k = 0; k < e.z; ++k) {
        const float* xs = x.data() + x.index(brick_.lo.x, j, k);
        const float* ws = w.data() + w.index(brick_.lo.x, j, k);
        if (dense) {
          for (int i = 0; i < e.x; ++i) {
            const double v = xs[i] + lambda[i] * ws[i];
            const bool on = open[i] && v > 0;
            g[i] += on ? v : 0.0;
            slope[i] += on ? double(ws[i]) : 0.0;
          }
        } else {
          for (int i : few) {
            const double v = xs[i] + lambda[i] * ws[i];
            if (v > 0) {
              g[i] += v;
              slope[i] += ws[i];
            }
          }
        }
      }
      opened = 0;
      for (int i = 0; i < e.x; ++i) {
        if (!open[i]) continue;
        const double excess = g[i] - target[i];
        if (excess <= 1e-7 * target[i] || !(slope[i] > 0)) {
          open[i] = 0;
          continue;
        }
        lambda[i] -= excess / slope[i];
        ++opened;
      }
    }
    for (int k = 0; k < e.z; ++k) {
      float* xs = x.data() + x.index(brick_.lo.x, j, k);
      const float* ws = w.data() + w.index(brick_.lo.x, j, k);
      for (int i = 0; i < e.x; ++i) {
        const double v = lambda[i] == -HUGE_VAL ? 0.0 : xs[i] + lambda[i] * ws[i];
        xs[i] = float(std::max(v, 0.0));
      }
    }
  });
  return true;
}

}  // namespace neb
