#include "nebula3d/photo/photo_metrics.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "nebula3d/core/error.h"
#include "nebula3d/photo/stars.h"
#include "nebula3d/render/render.h"

namespace neb {

double displayed_error(const Image& render, const Image& photo, bool quantise,
                       const std::vector<std::uint8_t>& exclude) {
  require(render.width == photo.width && render.height == photo.height && render.channels == photo.channels,
          "displayed_error: the render and the photograph differ in size or channels");
  require(exclude.empty() || exclude.size() == std::size_t(photo.width) * photo.height,
          "displayed_error: the mask differs in size");
  const auto counted = [&](std::size_t i) { return exclude.empty() || !exclude[i / std::size_t(photo.channels)]; };
  Image r = render;
  if (quantise) {
    r = tone_map(render, {});
    for (float& v : r.data) v = srgb_to_linear(std::round(v * 255.0f) / 255.0f);
  }
  double rp = 0, rr = 0;
  for (std::size_t i = 0; i < r.data.size(); ++i) {
    if (!counted(i)) continue;
    rp += double(r.data[i]) * photo.data[i];
    rr += double(r.data[i]) * r.data[i];
  }
  const double s = rr > 0 ? rp / rr : 0;
  double num = 0, den = 0;
  for (std::size_t i = 0; i < r.data.size(); ++i) {
    if (!counted(i)) continue;
    const double p = linear_to_srgb(std::max(0.0f, photo.data[i]));
    const double d = linear_to_srgb(float(s * r.data[i])) - p;
    num += d * d;
    den += p * p;
  }
  return den > 0 ? std::sqrt(num / den) : 0.0;
}

namespace {

template <class F>
void for_pixels_outside(const Image& view, double radius, F&& f) {
  const double cx = 0.5 * (view.width - 1), cy = 0.5 * (view.height - 1);
  for (int r = 0; r < view.height; ++r)
    for (int c = 0; c < view.width; ++c) {
      float lum = 0;
      for (int ch = 0; ch < view.channels; ++ch) lum += std::max(0.0f, view.at(c, r, ch));
      f(std::hypot(c - cx, r - cy) > radius, lum / view.channels);
    }
}

}  // namespace

double outside_flux_fraction(const Image& view, double radius) {
  double out = 0, all = 0;
  for_pixels_outside(view, radius, [&](bool outside, float v) {
    all += v;
    if (outside) out += v;
  });
  return all > 0 ? out / all : 0.0;
}

double outside_peak(const Image& view, double radius) {
  double peak = 0;
  for_pixels_outside(view, radius, [&](bool outside, float v) {
    if (outside) peak = std::max(peak, double(v));
  });
  return peak / luminance_level(view, ToneMap{}.percentile);
}

double angular_fine_structure(const Image& view, double radius) {
  const Image lum = luminance(view);
  const double cx = 0.5 * (lum.width - 1), cy = 0.5 * (lum.height - 1);
  constexpr int kAngles = 240, kHalf = 3;  // 1.5° steps, a 9° running mean
  auto sample = [&](double x, double y) {
    const int c = int(std::floor(x)), r = int(std::floor(y));
    if (c < 0 || r < 0 || c + 1 >= lum.width || r + 1 >= lum.height) return 0.0;
    const double fx = x - c, fy = y - r;
    return (1 - fy) * ((1 - fx) * lum.at(c, r) + fx * lum.at(c + 1, r)) +
           fy * ((1 - fx) * lum.at(c, r + 1) + fx * lum.at(c + 1, r + 1));
  };
  double fine = 0, all = 0;
  std::vector<double> ring(kAngles);
  for (double rho = 0.15 * radius; rho <= 0.95 * radius; rho += 1.0) {
    for (int a = 0; a < kAngles; ++a) {
      const double phi = 2 * 3.14159265358979323846 * a / kAngles;
      ring[a] = sample(cx + rho * std::cos(phi), cy + rho * std::sin(phi));
    }
    for (int a = 0; a < kAngles; ++a) {
      double mean = 0;
      for (int d = -kHalf; d <= kHalf; ++d) mean += ring[(a + d + kAngles) % kAngles];
      mean /= 2 * kHalf + 1;
      fine += (ring[a] - mean) * (ring[a] - mean) * rho;
      all += ring[a] * ring[a] * rho;
    }
  }
  return all > 0 ? fine / all : 0.0;
}

LineEnergy line_energy(const Image& view, double radius, double length) {
  const Image lum = luminance(view);
  const float white = float(luminance_level(view, ToneMap{}.percentile));
  cv::Mat shown(lum.height, lum.width, CV_32F), fine, coarse, band;
  for (int y = 0; y < lum.height; ++y)
    for (int x = 0; x < lum.width; ++x)
      shown.at<float>(y, x) = white > 0 ? linear_to_srgb(std::clamp(lum.at(x, y) / white, 0.0f, 1.0f)) : 0.0f;
  cv::GaussianBlur(shown, fine, cv::Size(0, 0), 1.0, 1.0, cv::BORDER_REPLICATE);
  cv::GaussianBlur(shown, coarse, cv::Size(0, 0), 3.0, 3.0, cv::BORDER_REPLICATE);
  band = fine - coarse;
  // Each segment in thirds, each third's kernel points every ¼ pixel along
  // it, splatted bilinearly, the weights summing to 1.
  constexpr int kOrientations = 16;
  constexpr double kPi = 3.14159265358979323846;
  const int half = std::max(2, int(std::lround(0.5 * length)));
  const int side = 2 * half + 1;
  std::vector<cv::Mat> energy(kOrientations);
  for (int k = 0; k < kOrientations; ++k) {
    const double theta = kPi * k / kOrientations;
    cv::Mat third[3];
    for (int part = 0; part < 3; ++part) {
      cv::Mat kernel = cv::Mat::zeros(side, side, CV_32F);
      const double from = -half + part * (2.0 * half / 3), to = from + 2.0 * half / 3;
      for (double t = from + 0.125; t < to; t += 0.25) {
        const double x = half + t * std::cos(theta), y = half + t * std::sin(theta);
        const int c = std::min(side - 2, int(std::floor(x))), r = std::min(side - 2, int(std::floor(y)));
        const float fx = float(x - c), fy = float(y - r);
        kernel.at<float>(r, c) += (1 - fx) * (1 - fy);
        kernel.at<float>(r, c + 1) += fx * (1 - fy);
        kernel.at<float>(r + 1, c) += (1 - fx) * fy;
        kernel.at<float>(r + 1, c + 1) += fx * fy;
      }
      kernel /= cv::sum(kernel)[0];
      cv::filter2D(band, third[part], CV_32F, kernel, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
    }
    // A line runs through all three thirds with one sign; a point or a blob
    // lies in one.
    energy[k] = cv::Mat::zeros(band.size(), CV_32F);
    for (int y = 0; y < band.rows; ++y)
      for (int x = 0; x < band.cols; ++x) {
        const float a = third[0].at<float>(y, x), b = third[1].at<float>(y, x), c = third[2].at<float>(y, x);
        if ((a > 0 && b > 0 && c > 0) || (a < 0 && b < 0 && c < 0)) {
          const float m = std::min({std::abs(a), std::abs(b), std::abs(c)});
          energy[k].at<float>(y, x) = m * m;
        }
      }
  }
  const double cx = 0.5 * (lum.width - 1), cy = 0.5 * (lum.height - 1);
  std::vector<double> global(kOrientations, 0.0);
  double radial = 0, any = 0;
  long count = 0;
  for (int y = 0; y < lum.height; ++y)
    for (int x = 0; x < lum.width; ++x) {
      const double rho = std::hypot(x - cx, y - cy);
      if (rho > radius) continue;
      double mean = 0;
      for (int k = 0; k < kOrientations; ++k) {
        const double e = energy[k].at<float>(y, x);
        global[k] += e;
        mean += e / kOrientations;
      }
      // The orientation of the radius through the pixel (image rows run down).
      double phi = std::atan2(y - cy, x - cx);
      if (phi < 0) phi += kPi;
      const int kr = int(std::lround(phi / kPi * kOrientations)) % kOrientations;
      if (rho >= 2) radial += energy[kr].at<float>(y, x) - mean;
      any += mean;
      ++count;
    }
  LineEnergy out;
  if (count == 0) return out;
  double peak = 0, mean = 0;
  for (double g : global) {
    peak = std::max(peak, g);
    mean += g / kOrientations;
  }
  out.bands = (peak - mean) / count;
  out.radial = radial / count;
  out.all = any / count;
  return out;
}

double line_artefacts(const LineEnergy& view, const LineEnergy& earth) {
  auto share = [](double part, double all) { return all > 0 ? part / all : 0.0; };
  return std::max(0.0, share(view.bands, view.all) - share(earth.bands, earth.all)) +
         std::max(0.0, share(view.radial, view.all) - share(earth.radial, earth.all));
}

double detail_ratio(const Image& render, const Image& photo, const std::vector<std::uint8_t>& exclude) {
  require(render.width == photo.width && render.height == photo.height,
          "detail_ratio: the render and the photograph differ in size");
  const Image r = luminance(render), p = luminance(photo);
  const std::size_t n = r.data.size();
  require(exclude.empty() || exclude.size() == n, "detail_ratio: the mask differs in size");
  // The exposure over the same pixels (the stars, absent from the render,
  // would pull it).
  double rp = 0, rr = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!exclude.empty() && exclude[i]) continue;
    rp += double(r.data[i]) * p.data[i];
    rr += double(r.data[i]) * r.data[i];
  }
  const double s = rr > 0 ? rp / rr : 0;
  auto band_energy = [&](const Image& img) {
    cv::Mat m(img.height, img.width, CV_32F, const_cast<float*>(img.data.data())), a, b;
    cv::GaussianBlur(m, a, cv::Size(0, 0), 0.7, 0.7, cv::BORDER_REPLICATE);
    cv::GaussianBlur(m, b, cv::Size(0, 0), 2.0, 2.0, cv::BORDER_REPLICATE);
    double e = 0;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) {
        if (!exclude.empty() && exclude[std::size_t(y) * img.width + x]) continue;
        const double d = double(a.at<float>(y, x)) - b.at<float>(y, x);
        e += d * d;
      }
    return e;
  };
  const double ep = band_energy(p);
  return ep > 0 ? s * s * band_energy(r) / ep : 0.0;
}

std::vector<std::uint8_t> point_source_mask(const Image& photo, int margin) {
  std::vector<std::uint8_t> out = detect_stars(photo).mask();
  // The footprints grown by a square of 2·margin + 1, as stars.cpp grows its masks.
  cv::Mat m(photo.height, photo.width, CV_8U, out.data());
  cv::dilate(m, m, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * margin + 1, 2 * margin + 1)));
  return out;
}

PointSourceCount point_sources_left(const Image& photo, const CropBox& box, const Image& render, double keep_radius,
                                    std::optional<double> axis_angle,
                                    std::optional<std::pair<double, double>> centre) {
  const double cx = 0.5 * (box.x0 + box.x1) - 0.5, cy = 0.5 * (box.y0 + box.y1) - 0.5;
  StarField in_photo = detect_stars(photo);
  keep_mirror_pairs(in_photo, photo, centre ? centre->first : cx, centre ? centre->second : cy, axis_angle);
  const double scale = double(render.width) / box.width();  // render pixels per input pixel
  StarOptions at_render;
  at_render.fwhm = std::max(1.2, in_photo.fwhm * scale);
  const StarField in_render = detect_stars(render, at_render);
  PointSourceCount n;
  for (const Star& s : in_photo.stars) {
    if (s.x < box.x0 || s.y < box.y0 || s.x >= box.x1 || s.y >= box.y1) continue;
    if (std::hypot(s.x - cx, s.y - cy) <= keep_radius) continue;
    ++n.in_photo;
    n.star_flux += s.flux * scale * scale;
    const double rx = (s.x - box.x0 + 0.5) * scale - 0.5, ry = (s.y - box.y0 + 0.5) * scale - 0.5;
    for (const Star& t : in_render.stars)
      if (std::hypot(rx - t.x, ry - t.y) <= 1.5) {
        ++n.in_render;
        break;
      }
  }
  return n;
}

}  // namespace neb
