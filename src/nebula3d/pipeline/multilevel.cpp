#include "nebula3d/pipeline/multilevel.h"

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

void prolong_field(const Field& coarse, Field& fine) {
  const Box3 fb = fine.box();
  const Index3 n = coarse.geometry().size;
  // Fine voxel i lies at coarse coordinate (i − ½)/2: weights of the two
  // coarse samples around it; a sample beyond the volume reads the halo (0).
  struct Tap {
    int i0;
    float w0, w1;
  };
  auto taps = [](int lo, int hi, int size) {
    std::vector<Tap> t;
    for (int i = lo; i < hi; ++i) {
      const double u = (i - 0.5) / 2;
      const int i0 = int(std::floor(u));
      const float f = float(u - i0);
      t.push_back({std::clamp(i0, -1, size - 1), 1 - f, f});
    }
    return t;
  };
  const auto tx = taps(fb.lo.x, fb.hi.x, n.x), ty = taps(fb.lo.y, fb.hi.y, n.y), tz = taps(fb.lo.z, fb.hi.z, n.z);
  parallel_for(fb.extent().z, [&](std::int64_t kk) {
    const Tap z = tz[std::size_t(kk)];
    for (int jj = 0; jj < fb.extent().y; ++jj) {
      const Tap y = ty[std::size_t(jj)];
      for (int ii = 0; ii < fb.extent().x; ++ii) {
        const Tap x = tx[std::size_t(ii)];
        float v = 0;
        for (int c = 0; c < 8; ++c) {
          const float w = ((c & 1) ? x.w1 : x.w0) * ((c >> 1 & 1) ? y.w1 : y.w0) * ((c >> 2) ? z.w1 : z.w0);
          v += w * coarse.at(x.i0 + (c & 1), y.i0 + (c >> 1 & 1), z.i0 + (c >> 2));
        }
        fine.at(fb.lo.x + ii, fb.lo.y + jj, fb.lo.z + kk) = v;
      }
    }
  });
}

}  // namespace neb
