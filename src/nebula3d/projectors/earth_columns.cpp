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

bool EarthColumnOperator::project_nonnegative(const Field& w, const float* r, Field& x,
                                              const AcrossProcesses* across) const {
  const Index3 e = brick_.extent();
  if (across) {
    // Every process reduces the same arrays: its brick spans the image plane.
    if (e.x != geometry_.size.x || e.y != geometry_.size.y) return false;
    project_rows(w, r, x, brick_.lo.y, brick_.hi.y, across);
  } else {
    if (brick_.lo.z != 0 || brick_.hi.z != geometry_.size.z) return false;
    // One process: each row's columns apart, in cache, a thread a row.
    parallel_for(e.y, [&](std::int64_t jj) {
      const int j = brick_.lo.y + int(jj);
      project_rows(w, r, x, j, j + 1, nullptr);
    });
  }
  return true;
}

void EarthColumnOperator::project_rows(const Field& w, const float* r, Field& x, int j0, int j1,
                                       const AcrossProcesses* across) const {
  const int nx = geometry_.size.x, ny = geometry_.size.y;
  const double h = geometry_.voxel_size;
  const int ex = brick_.extent().x, rows = j1 - j0;
  const std::int64_t m = std::int64_t(ex) * rows;  // columns, row by row
  const auto each_row = [&](auto&& body) {
    if (rows == 1) {
      body(0);
    } else {
      parallel_for(rows, [&](std::int64_t q) { body(int(q)); });
    }
  };
  const auto xs_of = [&](int q, int k) { return x.data() + x.index(brick_.lo.x, j0 + q, k); };
  const auto ws_of = [&](int q, int k) { return w.data() + w.index(brick_.lo.x, j0 + q, k); };
  // Σx, then Σw, per column (this process's part of it).
  std::vector<double> sums(std::size_t(2 * m), 0.0);
  each_row([&](int q) {
    double* sum = sums.data() + std::int64_t(q) * ex;
    double* wsum = sum + m;
    for (int k = brick_.lo.z; k < brick_.hi.z; ++k) {
      const float* xs = xs_of(q, k);
      const float* ws = ws_of(q, k);
      for (int i = 0; i < ex; ++i) {
        sum[i] += xs[i];
        wsum[i] += ws[i];
      }
    }
  });
  if (across) across->sum(sums.data(), 2 * m);
  // The columns that take away, by Newton's method on
  // g(λ) = Σ max(x + λw, 0) − target, g' = Σ over the positive terms of w,
  // to the float rounding of the column's sum (converged columns keep their
  // λ; about 10 steps a row at 512³).
  std::vector<double> lambda(std::size_t(m), 0.0), target(std::size_t(m), 0.0);
  std::vector<std::uint8_t> open(std::size_t(m), 0);
  std::int64_t opened = 0;
  for (int q = 0; q < rows; ++q) {
    const float* res = r + std::int64_t(ny - 1 - (j0 + q)) * nx + brick_.lo.x;
    for (int i = 0; i < ex; ++i) {
      // The unclamped step: the answer where r ≥ 0 (nothing clamps), and
      // Newton's start where r < 0, since Σ max(x + λw, 0) ≥ Σ (x + λw) =
      // target there puts it on the root's right side.
      const std::int64_t c = std::int64_t(q) * ex + i;
      lambda[c] = sums[m + c] > 0 ? res[i] / h / sums[m + c] : 0.0;
      target[c] = sums[c] + res[i] / h;
      if (res[i] >= 0) continue;
      // A target within the float residual's rounding of the column's sum
      // (about 6·10⁻⁸ of it) is zero: Newton would crawl toward it one
      // breakpoint a step.
      if (target[c] <= 1e-7 * sums[c]) {
        lambda[c] = -HUGE_VAL;  // nothing left: the column empties
      } else {
        open[c] = 1;
        ++opened;
      }
    }
  }
  std::vector<double> g(std::size_t(2 * m));  // g, then g'
  std::vector<int> few;                        // the open columns by row, once they are few
  std::vector<std::int64_t> row_start(std::size_t(rows) + 1, 0);
  for (int step = 0; step < 64 && opened > 0; ++step) {
    // All columns in vectorised passes while many are open; then only the
    // open ones.
    const bool dense = opened * 8 > m;
    if (!dense) {
      few.clear();
      for (int q = 0; q < rows; ++q) {
        row_start[std::size_t(q)] = std::int64_t(few.size());
        for (int i = 0; i < ex; ++i)
          if (open[std::size_t(std::int64_t(q) * ex + i)]) few.push_back(i);
      }
      row_start[std::size_t(rows)] = std::int64_t(few.size());
    }
    std::fill(g.begin(), g.end(), 0.0);
    each_row([&](int q) {
      const std::int64_t c0 = std::int64_t(q) * ex;
      double* gq = g.data() + c0;
      double* slope = gq + m;
      const double* lq = lambda.data() + c0;
      const std::uint8_t* oq = open.data() + c0;
      for (int k = brick_.lo.z; k < brick_.hi.z; ++k) {
        const float* xs = xs_of(q, k);
        const float* ws = ws_of(q, k);
        if (dense) {
          for (int i = 0; i < ex; ++i) {
            const double v = xs[i] + lq[i] * ws[i];
            const bool on = oq[i] && v > 0;
            gq[i] += on ? v : 0.0;
            slope[i] += on ? double(ws[i]) : 0.0;
          }
        } else {
          for (std::int64_t f = row_start[std::size_t(q)]; f < row_start[std::size_t(q) + 1]; ++f) {
            const int i = few[std::size_t(f)];
            const double v = xs[i] + lq[i] * ws[i];
            if (v > 0) {
              gq[i] += v;
              slope[i] += ws[i];
            }
          }
        }
      }
    });
    if (across) across->sum(g.data(), 2 * m);
    opened = 0;
    for (std::int64_t c = 0; c < m; ++c) {
      if (!open[std::size_t(c)]) continue;
      const double excess = g[std::size_t(c)] - target[std::size_t(c)], slope = g[std::size_t(m + c)];
      if (excess <= 1e-7 * sums[std::size_t(c)] || !(slope > 0)) {
        open[std::size_t(c)] = 0;
        continue;
      }
      lambda[std::size_t(c)] -= excess / slope;
      ++opened;
    }
    // Every process takes as many steps (each sees the same sums).
    if (across) opened = std::int64_t(across->max(double(opened)));
  }
  each_row([&](int q) {
    const double* lq = lambda.data() + std::int64_t(q) * ex;
    for (int k = brick_.lo.z; k < brick_.hi.z; ++k) {
      float* xs = xs_of(q, k);
      const float* ws = ws_of(q, k);
      for (int i = 0; i < ex; ++i) {
        const double v = lq[i] == -HUGE_VAL ? 0.0 : xs[i] + lq[i] * ws[i];
        xs[i] = float(std::max(v, 0.0));
      }
    }
  });
}

}  // namespace neb
