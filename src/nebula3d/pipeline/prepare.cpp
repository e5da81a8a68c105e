#include "nebula3d/pipeline/prepare.h"

#include <algorithm>
#include <cmath>

#include "nebula3d/core/error.h"

namespace neb {

namespace {

double median(std::vector<float>& v) {
  if (v.empty()) return 0;
  const auto mid = v.begin() + v.size() / 2;
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

std::vector<float> estimate_background(const Image& img, double frame) {
  const int f = std::max(1, int(frame * std::min(img.width, img.height)));
  std::vector<float> level(img.channels);
  for (int ch = 0; ch < img.channels; ++ch) {
    std::vector<float> v;
    for (int r = 0; r < img.height; ++r)
      for (int c = 0; c < img.width; ++c)
        if (r < f || r >= img.height - f || c < f || c >= img.width - f) v.push_back(img.at(c, r, ch));
    double med = 0;
    for (int round = 0; round < 5; ++round) {
      std::vector<float> w = v;
      med = median(w);
      std::vector<float> dev;
      for (float x : v) dev.push_back(std::abs(x - float(med)));
      const double sigma = 1.4826 * median(dev);
      std::vector<float> kept;
      for (float x : v)
        if (std::abs(x - med) <= 3 * sigma) kept.push_back(x);
      if (kept.size() == v.size() || kept.empty()) break;
      v.swap(kept);
    }
    level[ch] = float(med);
  }
  return level;
}

void subtract_background(Image& img, const std::vector<float>& level) {
  for (std::size_t i = 0; i < img.data.size(); ++i)
    img.data[i] = std::max(0.0f, img.data[i] - level[i % img.channels]);
}

int remove_stars(Image& img, double sigma, int window) {
  const Image lum = luminance(img);
  const int h = window / 2, w = img.width, ht = img.height;
  // Median filter of the luminance and of each channel.
  auto median_filter = [&](const Image& src, int ch) {
    Image out(w, ht, 1);
#pragma omp parallel for schedule(dynamic, 8)
    for (int r = 0; r < ht; ++r) {
      std::vector<float> buf;
      for (int c = 0; c < w; ++c) {
        buf.clear();
        for (int dr = -h; dr <= h; ++dr)
          for (int dc = -h; dc <= h; ++dc) {
            const int rr = std::clamp(r + dr, 0, ht - 1), cc = std::clamp(c + dc, 0, w - 1);
            buf.push_back(src.at(cc, rr, ch));
          }
        out.at(c, r) = float(median(buf));
      }
    }
    return out;
  };
  const Image med = median_filter(lum, 0);
  std::vector<float> resid(lum.data.size()), absr;
  for (std::size_t i = 0; i < resid.size(); ++i) resid[i] = lum.data[i] - med.data[i];
  absr.reserve(resid.size());
  for (float x : resid) absr.push_back(std::abs(x));
  const double robust = std::max(1e-12, 1.4826 * median(absr));
  // Candidates above the threshold, grouped into 8-connected components; only
  // compact ones (at most a quarter of the filter window) are stars, broad
  // ones are nebular structure that the median filter does not follow.
  std::vector<unsigned char> hot(resid.size(), 0), mask(resid.size(), 0);
  // A star also stands out by at least 10% over its local median: the
  // curvature of a bright smooth peak leaves small residuals that noise would
  // otherwise push over the threshold.
  for (std::size_t i = 0; i < resid.size(); ++i)
    hot[i] = resid[i] > sigma * robust && resid[i] > 0.1f * std::abs(med.data[i]);
  const std::size_t max_star = std::size_t(window * window / 4);
  std::vector<int> stack, comp;
  std::vector<unsigned char> seen(resid.size(), 0);
  for (std::size_t start = 0; start < hot.size(); ++start) {
    if (!hot[start] || seen[start]) continue;
    comp.clear();
    stack.assign(1, int(start));
    seen[start] = 1;
    while (!stack.empty()) {
      const int p = stack.back();
      stack.pop_back();
      comp.push_back(p);
      const int pr = p / w, pc = p % w;
      for (int dr = -1; dr <= 1; ++dr)
        for (int dc = -1; dc <= 1; ++dc) {
          const int rr = pr + dr, cc = pc + dc;
          if (rr < 0 || rr >= ht || cc < 0 || cc >= w) continue;
          const std::size_t q = std::size_t(rr) * w + cc;
          if (hot[q] && !seen[q]) {
            seen[q] = 1;
            stack.push_back(int(q));
          }
        }
    }
    if (comp.size() > max_star) continue;
    for (int p : comp) {
      const int r = p / w, c = p % w;
      for (int dr = -1; dr <= 1; ++dr)
          for (int dc = -1; dc <= 1; ++dc) {
            const int rr = r + dr, cc = c + dc;
            if (rr >= 0 && rr < ht && cc >= 0 && cc < w) mask[std::size_t(rr) * w + cc] = 1;
          }
    }
  }
  int replaced = 0;
  for (unsigned char m : mask) replaced += m;
  if (!replaced) return 0;
  for (int ch = 0; ch < img.channels; ++ch) {
    const Image mc = img.channels == 1 ? med : median_filter(img, ch);
    for (std::size_t i = 0; i < mask.size(); ++i)
      if (mask[i]) img.data[i * img.channels + ch] = mc.data[i];
  }
  return replaced;
}

std::pair<double, double> intensity_centroid(const Image& img) {
  const Image lum = luminance(img);
  double s = 0, sx = 0, sy = 0;
  for (int r = 0; r < lum.height; ++r)
    for (int c = 0; c < lum.width; ++c) {
      const double v = std::max(0.0f, lum.at(c, r));
      s += v;
      sx += v * c;
      sy += v * r;
    }
  require(s > 0, "the image is black after background subtraction: nothing to reconstruct");
  return {sx / s, sy / s};
}

double estimate_axis_angle(const Image& img) {
  const Image lum = luminance(img);
  const auto [cx, cy] = intensity_centroid(img);
  // Second moments in display coordinates (x right, y up).
  double sxx = 0, syy = 0, sxy = 0;
  for (int r = 0; r < lum.height; ++r)
    for (int c = 0; c < lum.width; ++c) {
      const double v = std::max(0.0f, lum.at(c, r)), x = c - cx, y = cy - r;
      sxx += v * x * x;
      syy += v * y * y;
      sxy += v * x * y;
    }
  // Major axis direction (cos α, sin α) from the x axis; θ from up, CCW: the
  // axis a = (−sin θ, cos θ) so θ = α − 90°.
  const double alpha = 0.5 * std::atan2(2 * sxy, sxx - syy);
  double theta0 = std::fmod(alpha * 180.0 / M_PI - 90.0 + 360.0, 180.0);
  // Mirror-symmetry score of the axis at θ: correlation of the image with its
  // reflection across the axis line (sampled on a coarse grid).
  auto score = [&](double theta) {
    const double t = theta * M_PI / 180.0, ax = -std::sin(t), ay = std::cos(t);
    double num = 0, den = 0;
    const int step = std::max(1, std::max(lum.width, lum.height) / 96);
    for (int r = 0; r < lum.height; r += step)
      for (int c = 0; c < lum.width; c += step) {
        const double x = c - cx, y = cy - r, along = x * ax + y * ay;
        const double mx = 2 * along * ax - x, my = 2 * along * ay - y;  // reflection across the axis
        const int mc = int(std::lround(cx + mx)), mr = int(std::lround(cy - my));
        if (mc < 0 || mr < 0 || mc >= lum.width || mr >= lum.height) continue;
        const double v = lum.at(c, r), m = lum.at(mc, mr);
        num += v * m;
        den += v * v;
      }
    return den > 0 ? num / den : 0.0;
  };
  double best = theta0, best_score = score(theta0);
  for (double d = -20; d <= 20; d += 1.0) {
    const double th = std::fmod(theta0 + d + 180.0, 180.0), sc = score(th);
    if (sc > best_score + 1e-9) {
      best_score = sc;
      best = th;
    }
  }
  for (double d = -1; d <= 1; d += 0.1) {
    const double th = std::fmod(best + d + 180.0, 180.0), sc = score(th);
    if (sc > best_score + 1e-9) {
      best_score = sc;
      best = th;
    }
  }
  return best;
}

Image square_and_resample(const Image& img, int n, std::optional<std::pair<double, double>> centre) {
  require(n > 0, "--size must be positive");
  // Square [x0, x0 + side) × [y0, y0 + side) in pixel-edge coordinates.
  const double cx = centre ? centre->first + 0.5 : img.width * 0.5;
  const double cy = centre ? centre->second + 0.5 : img.height * 0.5;
  const double half = std::max({cx, img.width - cx, cy, img.height - cy});
  const double side = 2 * half, x0 = cx - half, y0 = cy - half, scale = side / n;
  Image out(n, n, img.channels);
  // Exact area averaging: each output pixel is the mean over its footprint of
  // the piecewise-constant input (zero outside).
#pragma omp parallel for schedule(dynamic, 4)
  for (int r = 0; r < n; ++r) {
    const double ya = y0 + r * scale, yb = ya + scale;
    for (int c = 0; c < n; ++c) {
      const double xa = x0 + c * scale, xb = xa + scale;
      std::vector<double> acc(img.channels, 0.0);
      for (int ir = std::max(0, int(std::floor(ya))); ir < std::min(img.height, int(std::ceil(yb))); ++ir) {
        const double wy = std::min(yb, ir + 1.0) - std::max(ya, double(ir));
        if (wy <= 0) continue;
        for (int ic = std::max(0, int(std::floor(xa))); ic < std::min(img.width, int(std::ceil(xb))); ++ic) {
          const double wx = std::min(xb, ic + 1.0) - std::max(xa, double(ic));
          if (wx <= 0) continue;
          for (int ch = 0; ch < img.channels; ++ch) acc[ch] += wx * wy * img.at(ic, ir, ch);
        }
      }
      for (int ch = 0; ch < img.channels; ++ch) out.at(c, r, ch) = float(acc[ch] / (scale * scale));
    }
  }
  return out;
}

}  // namespace neb
