#include "nebula3d/pipeline/photo_metrics.h"

#include <algorithm>
#include <cmath>

#include "nebula3d/core/error.h"
#include "nebula3d/pipeline/stars.h"
#include "nebula3d/render/render.h"

namespace neb {

double displayed_error(const Image& render, const Image& photo, bool quantise) {
  require(render.width == photo.width && render.height == photo.height && render.channels == photo.channels,
          "displayed_error: the render and the photograph differ in size or channels");
  Image r = render;
  if (quantise) {
    r = tone_map(render, {});
    for (float& v : r.data) v = srgb_to_linear(std::round(v * 255.0f) / 255.0f);
  }
  double rp = 0, rr = 0;
  for (std::size_t i = 0; i < r.data.size(); ++i) {
    rp += double(r.data[i]) * photo.data[i];
    rr += double(r.data[i]) * r.data[i];
  }
  const double s = rr > 0 ? rp / rr : 0;
  double num = 0, den = 0;
  for (std::size_t i = 0; i < r.data.size(); ++i) {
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
  return peak / auto_white(view, 99.5);
}

PointSourceCount point_sources_left(const Image& photo, const Image& render, double tolerance, double keep_radius) {
  const StarField in_photo = detect_stars(photo);
  // The render's own noise is far below the photograph's: detect at the
  // photograph's noise and PSF so that the same stars pass the same test.
  StarOptions same;
  same.fwhm = in_photo.fwhm;
  same.noise = in_photo.noise;
  const StarField in_render = detect_stars(render, same);
  const double cx = 0.5 * (photo.width - 1), cy = 0.5 * (photo.height - 1);
  PointSourceCount n;
  for (const Star& s : in_photo.stars) {
    if (std::hypot(s.x - cx, s.y - cy) <= keep_radius) continue;
    ++n.in_photo;
    n.star_flux += s.flux;
    for (const Star& t : in_render.stars)
      if (std::hypot(s.x - t.x, s.y - t.y) <= tolerance) {
        ++n.in_render;
        break;
      }
  }
  return n;
}

}  // namespace neb
