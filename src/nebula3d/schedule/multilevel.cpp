#include "nebula3d/schedule/multilevel.h"

#include <algorithm>
#include <cmath>

#include "nebula3d/core/error.h"
#include "nebula3d/core/parallel.h"

namespace neb {

VolumeGeometry coarser(const VolumeGeometry& g) {
  require(g.size.x % 2 == 0 && g.size.y % 2 == 0 && g.size.z % 2 == 0, "a coarser level needs even volume sizes");
  return {{g.size.x / 2, g.size.y / 2, g.size.z / 2}, 2 * g.voxel_size};
}

View coarser(const View& v) {
  require(v.width % 2 == 0 && v.height % 2 == 0, "a coarser level needs even image sizes");
  View c = v;
  c.width /= 2;
  c.height /= 2;
  c.pixel_size *= 2;
  return c;
}

std::vector<float> coarser_image(const std::vector<float>& image, int width, int height) {
  const int w = width / 2, h = height / 2;
  std::vector<float> out(std::size_t(w) * h);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const float* p = image.data() + std::size_t(2 * r) * width + 2 * c;
      out[std::size_t(r) * w + c] = 0.25f * (p[0] + p[1] + p[width] + p[width + 1]);
    }
  return out;
}

VolumeGeometry scaled(const VolumeGeometry& g, int size) {
  require(size > 0 && g.size.x == g.size.y && g.size.y == g.size.z, "a scaled level needs a cube");
  return {{size, size, size}, g.voxel_size * g.size.x / size};
}

View scaled(const View& v, const VolumeGeometry& fine, const VolumeGeometry& coarse) {
  View c = v;
  const double s = coarse.voxel_size / fine.voxel_size;
  c.width = int(std::lround(v.width / s));
  c.height = int(std::lround(v.height / s));
  require(std::abs(c.width * s - v.width) < 1e-6 * v.width && std::abs(c.height * s - v.height) < 1e-6 * v.height,
          "a scaled level needs images that cover the same square");
  c.pixel_size *= s;
  return c;
}

std::vector<float> scaled_image(const std::vector<float>& image, int width, int height, int new_width, int new_height) {
  // Separable exact area averaging: each output pixel is the mean of the
  // piecewise-constant input over its footprint.
  auto weights = [](int n, int m) {
    std::vector<std::vector<std::pair<int, double>>> w(static_cast<std::size_t>(m));
    const double s = double(n) / m;
    for (int o = 0; o < m; ++o) {
      const double a = o * s, b = a + s;
      for (int i = int(std::floor(a)); i < std::min(n, int(std::ceil(b))); ++i) {
        const double f = std::min(b, i + 1.0) - std::max(a, double(i));
        if (f > 0) w[std::size_t(o)].emplace_back(i, f / s);
      }
    }
    return w;
  };
  const auto wx = weights(width, new_width), wy = weights(height, new_height);
  std::vector<float> out(std::size_t(new_width) * new_height);
  for (int r = 0; r < new_height; ++r)
    for (int c = 0; c < new_width; ++c) {
      double sum = 0;
      for (const auto& [ir, fy] : wy[std::size_t(r)])
        for (const auto& [ic, fx] : wx[std::size_t(c)]) sum += fy * fx * image[std::size_t(ir) * width + ic];
      out[std::size_t(r) * new_width + c] = float(sum);
    }
  return out;
}

std::vector<std::shared_ptr<const std::vector<float>>> scaled_images(
    const std::vector<std::shared_ptr<const std::vector<float>>>& images, const std::vector<View>& from,
    const std::vector<View>& to) {
  std::vector<std::pair<const void*, std::shared_ptr<const std::vector<float>>>> done;
  std::vector<std::shared_ptr<const std::vector<float>>> out;
  for (std::size_t k = 0; k < images.size(); ++k) {
    auto it = std::find_if(done.begin(), done.end(), [&](const auto& d) { return d.first == images[k].get(); });
    if (it == done.end()) {
      const View &f = from[k], &v = to[k];
      done.emplace_back(images[k].get(), std::make_shared<const std::vector<float>>(
                                             v.width * 2 == f.width && v.height * 2 == f.height
                                                 ? coarser_image(*images[k], f.width, f.height)
                                                 : scaled_image(*images[k], f.width, f.height, v.width, v.height)));
      it = done.end() - 1;
    }
    out.push_back(it->second);
  }
  return out;
}

TauField scaled_tau(const TauField& tau, const VolumeGeometry& fine, const VolumeGeometry& coarse) {
  if (coarse.size.x * 2 == fine.size.x && tau.kind == TauField::Kind::volume) return coarser_tau(tau, fine);
  const double s = coarse.voxel_size / fine.voxel_size;
  TauField t = tau;
  switch (tau.kind) {
    case TauField::Kind::constant:
      t.value = s * tau.value;
      break;
    case TauField::Kind::radial:
    case TauField::Kind::axial:
      t.value = s * s * tau.value;
      break;
    case TauField::Kind::volume: {
      // τ's samples taken at the coarse voxel centres (trilinear), times s.
      Field f(fine, Box3::whole(fine)), c(coarse, Box3::whole(coarse));
      f.from_dense(tau.samples->data());
      prolong_field(f, c);
      auto samples = std::make_shared<std::vector<float>>(c.to_dense());
      for (float& v : *samples) v = float(v * s);
      t.samples = samples;
      break;
    }
  }
  return t;
}

TauField coarser_tau(const TauField& tau, const VolumeGeometry& fine) {
  TauField t = tau;
  switch (tau.kind) {
    case TauField::Kind::constant:
      t.value = 2 * tau.value;
      break;
    case TauField::Kind::radial:
    case TauField::Kind::axial:
      // K·r with r in voxels: the coarse r is half the fine r at the same point.
      t.value = 4 * tau.value;
      break;
    case TauField::Kind::volume: {
      const VolumeGeometry g = coarser(fine);
      auto s = std::make_shared<std::vector<float>>(std::size_t(g.voxel_count()));
      const auto& f = *tau.samples;
      const auto at = [&](int i, int j, int k) {
        return f[(std::size_t(k) * fine.size.y + j) * fine.size.x + i];
      };
      for (int k = 0; k < g.size.z; ++k)
        for (int j = 0; j < g.size.y; ++j)
          for (int i = 0; i < g.size.x; ++i) {
            double sum = 0;
            for (int c = 0; c < 8; ++c) sum += at(2 * i + (c & 1), 2 * j + (c >> 1 & 1), 2 * k + (c >> 2));
            (*s)[(std::size_t(k) * g.size.y + j) * g.size.x + i] = float(2 * sum / 8);
          }
      t.samples = s;
      break;
    }
  }
  return t;
}

int possible_levels(const VolumeGeometry& g, const std::vector<View>& views, int most, int min_size) {
  int levels = 1;
  VolumeGeometry cur = g;
  std::vector<std::pair<int, int>> sizes;
  for (const View& v : views) sizes.emplace_back(v.width, v.height);
  while (levels < most) {
    const bool even = cur.size.x % 2 == 0 && cur.size.y % 2 == 0 && cur.size.z % 2 == 0 &&
                      std::all_of(sizes.begin(), sizes.end(), [](auto s) { return s.first % 2 == 0 && s.second % 2 == 0; });
    if (!even || std::min({cur.size.x, cur.size.y, cur.size.z}) / 2 < min_size) break;
    cur = coarser(cur);
    for (auto& s : sizes) s = {s.first / 2, s.second / 2};
    ++levels;
  }
  return levels;
}

void restrict_field(const Field& fine, Field& coarse) {
  const Box3 cb = coarse.box();
  parallel_for(cb.extent().z, [&](std::int64_t kk) {
    const int k = cb.lo.z + int(kk);
    for (int j = cb.lo.y; j < cb.hi.y; ++j)
      for (int i = cb.lo.x; i < cb.hi.x; ++i) {
        float sum = 0;
        for (int c = 0; c < 8; ++c) sum += fine.at(2 * i + (c & 1), 2 * j + (c >> 1 & 1), 2 * k + (c >> 2));
        coarse.at(i, j, k) = sum * 0.125f;
      }
  });
}

namespace {

// Fine voxel i lies at coarse grid coordinate (i − (N−1)/2)·h_f/h_c +
// (M−1)/2 ((i − ½)/2 for a ratio of 2): the weights of the two coarse
// samples around it; a sample beyond the volume reads the halo (0).
struct Tap {
  int i0;
  float w0, w1;
};

std::vector<Tap> prolong_taps(int lo, int hi, int size, int fine_size, double ratio) {
  std::vector<Tap> t;
  for (int i = lo; i < hi; ++i) {
    const double u = ratio == 0.5 ? (i - 0.5) / 2 : (i - 0.5 * (fine_size - 1)) * ratio + 0.5 * (size - 1);
    const int i0 = int(std::floor(u));
    const float f = float(u - i0);
    if (i0 < -1 || i0 >= size) {
      t.push_back({-1, 0.0f, 0.0f});  // beyond the coarse field: both taps on the halo
      continue;
    }
    t.push_back({i0, 1 - f, f});
  }
  return t;
}

// The trilinear field of the coarse samples that `value(ci, cj, ck, out)`
// gives (`width` floats each, the halo included: index −1 … n) at each of
// fine's voxels, handed to `put(sum, fine voxel)`. Separably: per fine slice
// the two coarse slices blended in z, per fine row that slab's two rows
// blended in y, then two taps per voxel along x (8 taps per voxel done
// directly were 7 % of a 512³ run).
template <int width, class Value, class Put>
void prolong_separably(const Field& coarse, Field& fine, Value&& value, Put&& put) {
  const Box3 fb = fine.box();
  const Index3 n = coarse.geometry().size;
  const double ratio = fine.geometry().voxel_size / coarse.geometry().voxel_size;
  const auto tx = prolong_taps(fb.lo.x, fb.hi.x, n.x, fine.geometry().size.x, ratio),
             ty = prolong_taps(fb.lo.y, fb.hi.y, n.y, fine.geometry().size.y, ratio),
             tz = prolong_taps(fb.lo.z, fb.hi.z, n.z, fine.geometry().size.z, ratio);
  const int sx = n.x + 2, sy = n.y + 2;
  parallel_for(fb.extent().z, [&](std::int64_t kk) {
    const Tap z = tz[std::size_t(kk)];
    std::vector<float> slab(std::size_t(sx) * sy * width), row(std::size_t(sx) * width);
    float a[width], b[width];
    for (int cj = -1; cj <= n.y; ++cj)
      for (int ci = -1; ci <= n.x; ++ci) {
        value(ci, cj, z.i0, a);
        value(ci, cj, z.i0 + 1, b);
        float* s = &slab[(std::size_t(cj + 1) * sx + ci + 1) * width];
        for (int c = 0; c < width; ++c) s[c] = z.w0 * a[c] + z.w1 * b[c];
      }
    for (int jj = 0; jj < fb.extent().y; ++jj) {
      const Tap y = ty[std::size_t(jj)];
      const float* r0 = &slab[std::size_t(y.i0 + 1) * sx * width];
      const float* r1 = r0 + std::size_t(sx) * width;
      for (std::size_t q = 0; q < std::size_t(sx) * width; ++q) row[q] = y.w0 * r0[q] + y.w1 * r1[q];
      const int j = fb.lo.y + jj, k = fb.lo.z + int(kk);
      float* out = &fine.at(fb.lo.x, j, k);
      for (int ii = 0; ii < fb.extent().x; ++ii) {
        const Tap x = tx[std::size_t(ii)];
        const float* p0 = &row[std::size_t(x.i0 + 1) * width];
        const float* p1 = p0 + width;
        float v[width];
        for (int c = 0; c < width; ++c) v[c] = x.w0 * p0[c] + x.w1 * p1[c];
        put(v, out[ii], fine.index(fb.lo.x + ii, j, k));
      }
    }
  });
}

}  // namespace

void prolong_field(const Field& coarse, Field& fine, bool add) {
  prolong_separably<1>(
      coarse, fine, [&](int i, int j, int k, float* v) { v[0] = coarse.at(i, j, k); },
      [add](const float* v, float& out, std::int64_t) { out = add ? std::max(0.0f, out + v[0]) : v[0]; });
}

void prolong_by_side(const Field& coarse, const std::vector<std::uint8_t>& coarse_side, Field& fine,
                     const std::vector<std::uint8_t>& fine_side) {
  require(coarse_side.size() == coarse.storage_size() && fine_side.size() == fine.storage_size(),
          "prolong_by_side: a side mask is not its field's size");
  // Per coarse sample: (c·m, m, c·(1 − m), 1 − m), m its side. The halo
  // (c = 0) is outside, as plain weights read it beyond the grid's edge.
  prolong_separably<4>(
      coarse, fine,
      [&](int i, int j, int k, float* v) {
        const float c = coarse.at(i, j, k), m = coarse_side[std::size_t(coarse.index(i, j, k))] ? 1.0f : 0.0f;
        v[0] = c * m;
        v[1] = m;
        v[2] = c * (1 - m);
        v[3] = 1 - m;
      },
      [&](const float* v, float& out, std::int64_t at) {
        const bool in = fine_side[std::size_t(at)] != 0;
        const float w = in ? v[1] : v[3], sum = in ? v[0] : v[2];
        // No coarse sample on this side among the eight: no correction.
        const float c = w == 1.0f ? sum : w > 1e-6f ? sum / w : 0.0f;
        out = std::max(0.0f, out + c);
      });
}

}  // namespace neb
