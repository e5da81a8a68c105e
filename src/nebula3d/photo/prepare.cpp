#include "nebula3d/photo/prepare.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <utility>

#include <opencv2/imgproc.hpp>

#include "nebula3d/core/error.h"
#include "nebula3d/core/statistics.h"

namespace neb {

namespace {

constexpr double kPi = 3.14159265358979323846;

double wrap180(double deg) { return std::fmod(std::fmod(deg, 180.0) + 180.0, 180.0); }

// The luminance inside `mask` (everything when empty), shrunk by area
// averaging to at most 160 pixels a side: symmetry scores are smooth in the
// centre and the angle, so a small copy is as good and fast.
struct SymmetryScorer {
  cv::Mat small;
  double scale = 1;  // input pixels per small pixel

  SymmetryScorer(const Image& img, const std::vector<std::uint8_t>& mask) {
    Image lum = luminance(img);
    for (std::size_t i = 0; i < lum.data.size(); ++i)
      if (!mask.empty() && !mask[i]) lum.data[i] = 0;
    const cv::Mat full(lum.height, lum.width, CV_32F, lum.data.data());
    scale = std::max(1.0, std::max(lum.width, lum.height) / 160.0);
    if (scale > 1)
      cv::resize(full, small, cv::Size(std::max(1, int(lum.width / scale)), std::max(1, int(lum.height / scale))), 0, 0,
                 cv::INTER_AREA);
    else
      small = full.clone();
    scale = double(lum.width) / small.cols;
  }

  float sample(double x, double y) const {
    if (x < 0 || y < 0 || x > small.cols - 1 || y > small.rows - 1) return 0;
    const int c = std::max(0, std::min(int(x), small.cols - 2)), r = std::max(0, std::min(int(y), small.rows - 2));
    const float fx = float(x - c), fy = float(y - r);
    auto at = [&](int rr, int cc) { return small.at<float>(std::min(rr, small.rows - 1), std::min(cc, small.cols - 1)); };
    return (1 - fy) * ((1 - fx) * at(r, c) + fx * at(r, c + 1)) + fy * ((1 - fx) * at(r + 1, c) + fx * at(r + 1, c + 1));
  }

  // Correlation of the image with its reflection across the line through the
  // input-pixel point (cx, cy) with direction (ax, ay) in (column, row)
  // coordinates; a zero direction reflects through the point.
  double score(double cx, double cy, double ax, double ay) const {
    // Small-image pixel centres sit at input (i + 0.5)·scale − 0.5.
    const double sx = (cx + 0.5) / scale - 0.5, sy = (cy + 0.5) / scale - 0.5;
    double num = 0, den = 0;
    for (int r = 0; r < small.rows; ++r)
      for (int c = 0; c < small.cols; ++c) {
        const float v = small.at<float>(r, c);
        if (v <= 0) continue;
        const double x = c - sx, y = r - sy;
        double mx = -x, my = -y;
        if (ax != 0 || ay != 0) {
          const double along = x * ax + y * ay;
          mx = 2 * along * ax - x;
          my = 2 * along * ay - y;
        }
        num += v * sample(sx + mx, sy + my);
        den += double(v) * v;
      }
    return den > 0 ? num / den : 0.0;
  }
  // Mirror symmetry about the axis at θ through (cx, cy); with `equator`
  // also about the perpendicular line.
  double axial(double cx, double cy, double theta, bool equator) const {
    const double t = theta * kPi / 180;
    // The axis (−sin θ, cos θ) and the equator (cos θ, sin θ), x right and y
    // up, in (column, row) coordinates, whose rows run downward.
    const double s = score(cx, cy, -std::sin(t), -std::cos(t));
    return equator ? s + score(cx, cy, std::cos(t), -std::sin(t)) : s;
  }
};

}  // namespace

std::vector<float> estimate_background(const Image& img, double frame, std::vector<float>* sigma_out) {
  const int f = std::max(1, int(frame * std::min(img.width, img.height)));
  std::vector<float> level(img.channels), sig(img.channels);
  for (int ch = 0; ch < img.channels; ++ch) {
    std::vector<float> v;
    for (int r = 0; r < img.height; ++r)
      for (int c = 0; c < img.width; ++c)
        if (r < f || r >= img.height - f || c < f || c >= img.width - f) v.push_back(img.at(c, r, ch));
    double med = 0, sigma = 0;
    for (int round = 0; round < 5; ++round) {
      med = median_of(v);
      sigma = mad_sigma_of(v, med);
      std::vector<float> kept;
      for (float x : v)
        if (std::abs(x - med) <= 3 * sigma) kept.push_back(x);
      if (kept.size() == v.size() || kept.empty()) break;
      v.swap(kept);
    }
    level[ch] = float(med);
    sig[ch] = float(sigma);
  }
  if (sigma_out) *sigma_out = sig;
  return level;
}

std::vector<float> sky_level(const Image& img, bool* frame_is_nebula) {
  std::vector<float> level = estimate_background(img);
  if (frame_is_nebula) *frame_is_nebula = false;
  const int w = img.width, h = img.height, f = std::max(1, int(0.05 * std::min(w, h)));
  if (w < 8 || h < 8) return level;
  // The frame's 16 parts: a side's band of width f cut in four, each taken
  // on a grid of about 16 000 of its pixels (the clipped median of as many is
  // the whole part's to well under the noise; a 4096² image's frame holds
  // 3.3 million).
  std::vector<Image> parts;
  for (int side = 0; side < 4; ++side)
    for (int q = 0; q < 4; ++q) {
      const bool across = side < 2;  // the top and bottom bands
      const int x0 = across ? q * w / 4 : (side == 2 ? 0 : w - f), x1 = across ? (q + 1) * w / 4 : x0 + f;
      const int y0 = across ? (side == 0 ? 0 : h - f) : q * h / 4, y1 = across ? y0 + f : (q + 1) * h / 4;
      const int step = std::max(1, int(std::sqrt(double(x1 - x0) * (y1 - y0) / 16384.0)));
      Image part((x1 - x0 + step - 1) / step, (y1 - y0 + step - 1) / step, img.channels);
      for (int r = 0; r < part.height; ++r)
        for (int c = 0; c < part.width; ++c)
          for (int ch = 0; ch < img.channels; ++ch) part.at(c, r, ch) = img.at(x0 + c * step, y0 + r * step, ch);
      parts.push_back(std::move(part));
    }
  // Each part's clipped median (its whole area is its "frame").
  std::vector<std::vector<float>> levels;
  std::vector<double> lum;
  for (const Image& part : parts) {
    levels.push_back(estimate_background(part, 1.0));
    lum.push_back(luminance_of(levels.back().data(), img.channels));
  }
  const auto [dark, bright] = std::minmax_element(lum.begin(), lum.end());
  if (!(*dark > 0) || *bright <= 2 * *dark) return level;  // the white (a pass over the image) only then
  const Image l = luminance(img);
  const double white = percentile_of(l.data, 99.9);
  if (!(white > 0) || *dark <= 0.05 * white) return level;
  if (frame_is_nebula) *frame_is_nebula = true;
  return levels[std::size_t(dark - lum.begin())];
}

void subtract_background(Image& img, const std::vector<float>& level) {
  for (std::size_t i = 0; i < img.data.size(); ++i)
    img.data[i] = std::max(0.0f, img.data[i] - level[i % img.channels]);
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

NebulaRegion find_nebula(const Image& starless) {
  Image lum = luminance(starless);
  const int w = lum.width, h = lum.height;
  cv::Mat l(h, w, CV_32F, lum.data.data()), g;
  const double blur = std::max(1.0, 0.004 * std::max(w, h));
  cv::GaussianBlur(l, g, cv::Size(0, 0), blur);
  // Threshold, on the smoothed luminance as displayed (sRGB, the 99.9th
  // percentile white) as for the stars: 5σ of the sky (border frame), and at
  // least 8 % of white, a dark grey (clipped, quantised skies have no
  // measurable noise, and a faint glow would frame the whole image).
  std::vector<float> smooth(g.begin<float>(), g.end<float>());
  const double bright = percentile_of(smooth, 99.9);
  require(bright > 0, "the image is black after background subtraction: nothing to reconstruct");
  Image shown(w, h, 1);
  for (std::size_t i = 0; i < smooth.size(); ++i) shown.data[i] = linear_to_srgb(float(smooth[i] / bright));
  std::vector<float> sigma, sigma_fine;
  const std::vector<float> sky = estimate_background(shown, 0.05, &sigma);
  // The frame's scatter is the sky's noise only where the frame is sky. A
  // nebula that fills the frame brings its smooth gradient into it, which
  // the clipped median deviation reads as noise: a noise-free glow of σ 24 px
  // in a 120 × 90 frame got a threshold of 0.99 of white, a region of its
  // core alone, and a box too small to hold it (Earth error 0.6). So the
  // scatter is capped at twice that of the frame less its smooth trend (a
  // Gaussian of 8 blur widths), which keeps a flat sky's noise (the
  // high-pass keeps nearly all of it) and drops a gradient. The trend is
  // smooth over blur widths, so it is made on the image area-averaged by
  // about one blur width and interpolated back: at full size a 4096² image's
  // kernel of σ 131 px took 4.7 s of its preparation.
  const cv::Mat d(h, w, CV_32F, shown.data.data());
  Image fine(w, h, 1);
  {
    const int step = std::max(1, int(blur));
    cv::Mat small, trend, f(h, w, CV_32F, fine.data.data());
    cv::resize(d, small, cv::Size(std::max(1, w / step), std::max(1, h / step)), 0, 0, cv::INTER_AREA);
    cv::GaussianBlur(small, small, cv::Size(0, 0), 8 * blur / step);
    cv::resize(small, trend, cv::Size(w, h), 0, 0, cv::INTER_LINEAR);
    cv::subtract(d, trend, f);
  }
  estimate_background(fine, 0.05, &sigma_fine);
  const double scatter = std::min(double(sigma[0]), 2.0 * sigma_fine[0]);
  const double threshold = sky[0] + std::max(5.0 * scatter, 0.08);
  cv::Mat labels, stats, centroids;
  const int count = cv::connectedComponentsWithStats(d > threshold, labels, stats, centroids, 8, CV_32S);
  std::vector<double> flux(count, 0.0);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) flux[labels.at<int>(r, c)] += g.at<float>(r, c);
  int main = 0;
  for (int k = 1; k < count; ++k)
    if (flux[k] > (main ? flux[main] : 0)) main = k;
  // Detached parts (lobes) join the main region when they are substantial
  // and near it: within 1.5 of its radius (from its centroid and extent).
  // When nothing stands out (a faint, frame-filling nebula or a star field),
  // the whole image is the region.
  std::vector<std::uint8_t> keep(count, main == 0);
  if (main > 0) {
    const double mx = centroids.at<double>(main, 0), my = centroids.at<double>(main, 1);
    const double main_radius =
        0.5 * std::hypot(stats.at<int>(main, cv::CC_STAT_WIDTH), stats.at<int>(main, cv::CC_STAT_HEIGHT));
    for (int k = 1; k < count; ++k)
      keep[k] = k == main || (flux[k] >= 0.03 * flux[main] && stats.at<int>(k, cv::CC_STAT_AREA) >= 16 &&
                              std::hypot(centroids.at<double>(k, 0) - mx, centroids.at<double>(k, 1) - my) <=
                                  1.5 * main_radius);
  }
  NebulaRegion region;
  region.mask.assign(std::size_t(w) * h, 0);
  double s = 0, sx = 0, sy = 0;
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      if (keep[labels.at<int>(r, c)]) {
        region.mask[std::size_t(r) * w + c] = 1;
        const double v = l.at<float>(r, c);
        s += v;
        sx += v * c;
        sy += v * r;
      }
  require(s > 0, "the image is black after background subtraction: nothing to reconstruct");
  region.flux = s;
  region.cx = sx / s;
  region.cy = sy / s;
  return region;
}

namespace {

double region_radius(const NebulaRegion& region, int w, double cx, double cy) {
  double r2 = 0;
  for (std::size_t i = 0; i < region.mask.size(); ++i)
    if (region.mask[i]) {
      const double dx = double(i % w) - cx, dy = double(i / w) - cy;
      r2 = std::max(r2, dx * dx + dy * dy);
    }
  return std::sqrt(r2) + 0.5;
}

// PreparedImage::axial_extent of the region (whose region_radius about the
// centre is `radius`, input pixels) at `scale` output pixels an input pixel.
std::vector<double> axial_extent(const NebulaRegion& region, int w, double cx, double cy, double radius,
                                 double axis_deg, double scale) {
  const double t = axis_deg * kPi / 180, sn = std::sin(t), cs = std::cos(t);
  const int half = int(std::ceil(radius * scale)) + 1;
  std::vector<double> extent(std::size_t(2 * half + 1), -1.0);
  for (std::size_t i = 0; i < region.mask.size(); ++i)
    if (region.mask[i]) {
      // The axis is (−sin t, cos t) with y up (geometry/view.h), rows down.
      const double x = (double(i % w) - cx) * scale, y = (cy - double(i / w)) * scale;
      const long b = std::lround(-x * sn + y * cs) + half;
      if (b >= 0 && b <= 2 * half) extent[std::size_t(b)] = std::max(extent[std::size_t(b)], std::abs(x * cs + y * sn));
    }
  return extent;
}

}  // namespace

double estimate_axis_angle(const Image& img, double cx, double cy, const std::vector<std::uint8_t>& mask) {
  const Image lum = luminance(img);
  // The start: the major axis of the second moments, in display
  // coordinates (x right, y up), weighted by the linear light or by its
  // square root (near how it is displayed), whichever is more elongated. The
  // linear moments follow the brightest parts: IC 418's (stellarium's 256²
  // image) are nearly round (eccentricity 0.04) because of its bright inner
  // ellipse, and started the search near its minor axis, while its rim, as
  // seen, is elongated (0.09) along the other mirror line.
  double theta0 = 0, elongation = -1;
  for (const bool stretched : {false, true}) {
    double sxx = 0, syy = 0, sxy = 0;
    for (int r = 0; r < lum.height; ++r)
      for (int c = 0; c < lum.width; ++c) {
        if (!mask.empty() && !mask[std::size_t(r) * lum.width + c]) continue;
        const double l = std::max(0.0f, lum.at(c, r)), v = stretched ? std::sqrt(l) : l, x = c - cx, y = cy - r;
        sxx += v * x * x;
        syy += v * y * y;
        sxy += v * x * y;
      }
    const double e = sxx + syy > 0 ? std::hypot(sxx - syy, 2 * sxy) / (sxx + syy) : 0;
    if (e <= elongation) continue;
    elongation = e;
    // Major axis direction (cos α, sin α) from the x axis; θ from up, CCW:
    // the axis a = (−sin θ, cos θ) so θ = α − 90°.
    theta0 = wrap180(0.5 * std::atan2(2 * sxy, sxx - syy) * 180.0 / kPi - 90.0);
  }
  const SymmetryScorer scorer(img, mask);
  double best = theta0, best_score = scorer.axial(cx, cy, theta0, false);
  auto search = [&](double from, double span, double step) {
    for (double d = -span; d <= span + 1e-9; d += step) {
      const double th = wrap180(from + d), sc = scorer.axial(cx, cy, th, false);
      if (sc > best_score + 1e-9) {
        best_score = sc;
        best = th;
      }
    }
  };
  search(theta0, 20, 1.0);
  search(best, 1, 0.1);
  return best;
}

double estimate_axis_angle(const Image& img) {
  const auto [cx, cy] = intensity_centroid(img);
  return estimate_axis_angle(img, cx, cy);
}

std::pair<double, double> refine_centre(const Image& img, double cx, double cy, double reach,
                                        std::optional<double> axis_angle, const std::vector<std::uint8_t>& mask) {
  const SymmetryScorer scorer(img, mask);
  auto score = [&](double x, double y) {
    return axis_angle ? scorer.axial(x, y, *axis_angle, true) : scorer.score(x, y, 0, 0);
  };
  double bx = cx, by = cy, best = score(cx, cy);
  // Coarse to fine: 9 × 9 candidates per level, the step shrinking 4× each time.
  for (double step = reach / 4; step >= 0.1 * scorer.scale; step /= 4) {
    const double ox = bx, oy = by;
    for (int i = -4; i <= 4; ++i)
      for (int j = -4; j <= 4; ++j) {
        const double x = ox + i * step, y = oy + j * step;
        if (std::hypot(x - cx, y - cy) > reach) continue;
        const double s = score(x, y);
        if (s > best + 1e-9) {
          best = s;
          bx = x;
          by = y;
        }
      }
  }
  return {bx, by};
}

CropBox parse_crop_box(const std::string& text, int image_width, int image_height) {
  int v[4];
  char extra = 0;
  require(std::sscanf(text.c_str(), "%d,%d,%d,%d%c", &v[0], &v[1], &v[2], &v[3], &extra) == 4,
          "--crop must be auto, none or X0,Y0,X1,Y1 in input pixels, not '" + text + "'");
  CropBox b{v[0], v[1], v[2], v[3]};
  require(b.x1 > b.x0 && b.y1 > b.y0, "--crop " + text + " is empty (X1 must exceed X0 and Y1 exceed Y0)");
  require(b.x0 < image_width && b.y0 < image_height && b.x1 > 0 && b.y1 > 0,
          "--crop " + text + " lies outside the " + std::to_string(image_width) + "x" + std::to_string(image_height) +
              " image");
  return b;
}

CropBox square_box(double cx, double cy, double half) {
  // Edge coordinates: pixel c spans [c, c + 1), so the centre is at cx + 0.5.
  const double ex = cx + 0.5, ey = cy + 0.5;
  int side = std::max(1, int(std::ceil(2 * half - 1e-9)));
  // An even side centres on a pixel edge, an odd one on a pixel centre: take
  // the parity whose centre is nearer the symmetry centre.
  auto miss = [](double e, int s) {
    const double target = s % 2 ? std::floor(e) + 0.5 : std::round(e);
    return std::abs(target - e);
  };
  if (miss(ex, side + 1) + miss(ey, side + 1) < miss(ex, side) + miss(ey, side)) ++side;
  return square_box_of_side(cx, cy, side);
}

CropBox square_box_of_side(double cx, double cy, int side) {
  const double ex = cx + 0.5, ey = cy + 0.5;
  auto start = [&](double e) { return int(std::lround((side % 2 ? std::floor(e) + 0.5 : std::round(e)) - side / 2.0)); };
  CropBox b;
  b.x0 = start(ex);
  b.y0 = start(ey);
  b.x1 = b.x0 + side;
  b.y1 = b.y0 + side;
  return b;
}

namespace {

// Area averaging of the square [x0, x0 + side) × [y0, y0 + side) (pixel-edge
// coordinates) to n × n.
Image resample_square(const Image& img, double x0, double y0, double side, int n) {
  require(n > 0, "--size must be positive");
  const double scale = side / n;
  Image out(n, n, img.channels);
#pragma omp parallel for schedule(dynamic, 4)
  for (int r = 0; r < n; ++r) {
    const double ya = y0 + r * scale, yb = ya + scale;
    std::vector<double> acc(img.channels);
    for (int c = 0; c < n; ++c) {
      const double xa = x0 + c * scale, xb = xa + scale;
      std::fill(acc.begin(), acc.end(), 0.0);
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

}  // namespace

Image resample_box(const Image& img, const CropBox& box, int n) {
  require(box.width() == box.height() && box.width() > 0, "the resampled box must be a non-empty square");
  return resample_square(img, box.x0, box.y0, box.width(), n);
}

Image square_and_resample(const Image& img, int n, std::optional<std::pair<double, double>> centre) {
  const double cx = centre ? centre->first + 0.5 : img.width * 0.5;
  const double cy = centre ? centre->second + 0.5 : img.height * 0.5;
  const double half = std::max({cx, img.width - cx, cy, img.height - cy});
  return resample_square(img, cx - half, cy - half, 2 * half, n);
}

int automatic_size(int region_pixels, int max_size) {
  const int n = (std::max(1, region_pixels) + 15) / 16 * 16;
  return std::max(16, std::min(n, max_size / 16 * 16));
}

PreparedImage prepare_photograph(const Image& photo, const PrepareOptions& o) {
  require(o.size >= 0, "--size must be positive");
  PreparedImage out;
  Image img = photo;
  if (o.background) subtract_background(img, sky_level(img, &out.frame_is_nebula));

  // Stars first, so that the region, the centre and the axis see the nebula alone.
  StarField stars = detect_stars(img);
  out.fwhm = stars.fwhm;
  out.stars_found = int(stars.stars.size());
  // The image less the halos of `field`'s stars, filled over `mask`.
  const auto without_stars = [&img](const StarField& field, const std::vector<std::uint8_t>& mask) {
    Image out = img;
    subtract_halos(out, field);
    inpaint(out, mask, true);
    return out;
  };
  Image starless = without_stars(stars, stars.mask());
  // A lone compact nebula on black sky (a small planetary's Gaussian
  // blob) can be the only source, and so star-like: its own width sets the
  // PSF. Removed, it left a black image, refused as "black after background
  // subtraction" even with --keep-stars. Kept stars leave it whole; removal
  // says what happened (Prepare.LoneCompactSourceIsNotLost).
  // Whether the 99.9th percentile of the image's luminance is above 0,
  // counted in one pass without a copy of the image: the k-th smallest of n
  // values is positive when at least n − k of them are.
  const auto holds_light = [](const Image& im) {
    const std::size_t n = std::size_t(im.width) * im.height;
    if (n == 0) return false;
    const std::size_t k = std::min(n - 1, std::size_t(99.9 / 100.0 * double(n - 1)));
    std::size_t positive = 0;
    for (std::size_t i = 0; i < n; ++i) positive += luminance_of(im.data.data() + i * im.channels, im.channels) > 0;
    return positive >= n - k;
  };
  if (!holds_light(starless) && holds_light(img)) {
    require(o.keep_stars,
            "every source in the image was taken for a star, and nothing is left to reconstruct once they are "
            "removed (--keep-stars keeps them)");
    starless = img;
  }
  NebulaRegion region = find_nebula(starless);

  // Centre: the user's, the crop box's, or the region's refined by symmetry.
  double cx = region.cx, cy = region.cy;
  const double reach = std::max(2.0, 0.15 * region_radius(region, img.width, cx, cy));
  // --crop none is CONTRACT §6's framing: the whole image padded about its
  // own centre, which is then the symmetry centre.
  const bool estimate_centre = !o.centre && o.crop == CropMode::automatic;
  if (o.centre) {
    cx = o.centre->first;
    cy = o.centre->second;
  } else if (o.crop == CropMode::box) {
    cx = 0.5 * (o.box.x0 + o.box.x1) - 0.5;
    cy = 0.5 * (o.box.y0 + o.box.y1) - 0.5;
  } else if (o.crop == CropMode::none) {
    cx = 0.5 * (img.width - 1);
    cy = 0.5 * (img.height - 1);
  }
  double theta = o.axis_angle;
  if (o.axial && o.auto_axis) theta = estimate_axis_angle(starless, cx, cy, region.mask);
  if (estimate_centre) {
    std::tie(cx, cy) = refine_centre(starless, cx, cy, reach, o.axial ? std::optional<double>(theta) : std::nullopt,
                                     region.mask);
    if (o.axial && o.auto_axis) theta = estimate_axis_angle(starless, cx, cy, region.mask);
  }
  // A star's light-weighted centroid: the image less its starless copy over
  // its footprint (the two luminances made on first use: most photographs
  // keep no star).
  std::optional<std::pair<Image, Image>> lum_bare;
  const auto light_centroid = [&](const StarField& field, int k) {
    if (!lum_bare) lum_bare.emplace(luminance(img), luminance(starless));
    const Image &lum = lum_bare->first, &bare = lum_bare->second;
    double s = 0, sx = 0, sy = 0;
    for (std::size_t i = 0; i < field.owner.size(); ++i)
      if (field.owner[i] == k + 1) {
        const double v = std::max(0.0f, lum.data[i] - bare.data[i]);
        s += v;
        sx += v * double(i % img.width);
        sy += v * double(i / img.width);
      }
    return s > 0 ? std::optional<std::pair<double, double>>({sx / s, sy / s}) : std::nullopt;
  };
  // A planetary nebula's central star belongs to it, and marks its centre:
  // every virtual camera then sees the star at its own centre, so the star
  // is consistent in 3D and draws no lines through the volume.
  if (estimate_centre) {
    // Only a star close to the symmetry centre (within a FWHM, 2 px at
    // least) moves it: a field star a little further off must not.
    int central = -1;
    double best = std::max(2.0, stars.fwhm);
    for (std::size_t k = 0; k < stars.stars.size(); ++k) {
      const double d = std::hypot(stars.stars[k].x - cx, stars.stars[k].y - cy);
      if (d <= best) {
        best = d;
        central = int(k);
      }
    }
    if (central >= 0)
      if (const auto c = light_centroid(stars, central)) std::tie(cx, cy) = *c;
  }
  out.axis_angle = theta;
  out.centre_x = cx;
  out.centre_y = cy;
  // Knots in mirror pairs about the centre or the axis are the nebula's
  // (photo/stars.h keep_mirror_pairs): they go back into the image, and the
  // region is found again with them (a bipolar nebula's ansae reach beyond
  // its lobes, and the frame must hold them).
  if (keep_mirror_pairs(stars, img, cx, cy, o.axial ? std::optional<double>(theta) : std::nullopt) > 0) {
    starless = without_stars(stars, stars.mask());
    region = find_nebula(starless);
  }

  if (!o.keep_stars) {
    const StarField before = stars;
    const std::vector<std::uint8_t> mask = keep_central_star(stars, img, cx, cy);
    // The kept stars (those keep_central_star dropped from the field) and
    // their footprints less the spikes that are filled.
    for (std::size_t k = 0; k < before.stars.size(); ++k) {
      const Star& b = before.stars[k];
      if (std::any_of(stars.stars.begin(), stars.stars.end(),
                      [&](const Star& s) { return s.x == b.x && s.y == b.y; }))
        continue;
      const auto c = light_centroid(before, int(k));
      out.kept_stars.push_back({c ? c->first : b.x, c ? c->second : b.y});
    }
    if (!out.kept_stars.empty()) {
      out.kept_star_mask.assign(mask.size(), 0);
      for (std::size_t i = 0; i < mask.size(); ++i) out.kept_star_mask[i] = before.owner[i] != 0 && !mask[i];
    }
    out.stars_removed = int(stars.stars.size());
    // The starless image serves unless a central star stays; the fills
    // then take their surroundings' grain.
    Image filled = out.stars_removed == out.stars_found ? starless : without_stars(stars, mask);
    match_texture(filled, img, mask);
    img = std::move(filled);
  }
  out.cleaned = img;

  // Framing.
  const double radius = region_radius(region, img.width, cx, cy);
  switch (o.crop) {
    case CropMode::automatic:
      out.input_box = square_box(cx, cy, radius * (1 + o.margin) + 2);
      break;
    case CropMode::none:
      out.input_box = square_box(cx, cy, std::max({cx + 0.5, img.width - cx - 0.5, cy + 0.5, img.height - cy - 0.5}));
      break;
    case CropMode::box: {
      // The side as given (a replayed box is then the very box that was
      // recorded), centred on the symmetry centre.
      const int side = std::max(o.box.width(), o.box.height());
      out.input_box = square_box_of_side(cx, cy, side);
      break;
    }
  }
  const int n = o.size > 0 ? o.size : automatic_size(out.input_box.width(), o.max_size);
  // --size auto with the automatic crop: the box grows to N pixels, so that
  // a voxel is a pixel of the photograph and its resampling the identity
  // (no blur; the Earth view is the photograph's own sampling).
  if (o.size == 0 && o.crop == CropMode::automatic && n >= out.input_box.width())
    out.input_box = square_box_of_side(cx, cy, n);
  out.image = resample_box(img, out.input_box, n);
  out.nebula_radius = radius * n / out.input_box.width();
  if (o.axial)
    out.axial_extent = axial_extent(region, img.width, cx, cy, radius, theta, double(n) / out.input_box.width());
  return out;
}

}  // namespace neb
