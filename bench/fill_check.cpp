// How visible the fills of removed stars are (issue #23 item 3): for each
// photograph, the stars are detected and filled as `reconstruct` does
// (photo/stars.h, after the background), and each fill is compared, in the
// displayed luminance (sRGB-encoded, as the eye sees it), with the ring of
// untouched pixels about its footprint:
//   level   = |mean(fill) − mean(ring)| / σ(ring)   (a patch lighter or darker)
//   step    = |mean(fill's edge) − mean(rim)| / σ(ring) (an edge at the rim)
//   texture = σ_hp(fill) / σ_hp(ring)               (a patch smoother: < 1)
// The ring lies 2 to 2 + max(3, r) px beyond the footprint's radius r; the
// fill's edge is its outermost 2 px, the rim the 2 px just beyond it.
// σ is the ring's pixel spread, σ_hp that of the image less its 1.5 px
// Gaussian blur (the fine texture). A fill that cannot be told from its
// surroundings has level ≲ 1 and texture ≈ 1.
// Usage: fill_check PHOTO...   (prints one line per photograph and the totals;
// FILL_OUT=DIR also writes each photograph's filled copy there, as a PNG;
// FILL_HARMONIC=1 fills as before 2026-12-22, without holding the fill
// under the photograph; FILL_SMOOTH=1 as before 2026-12-24, without the
// surroundings' texture)
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "nebula3d/io/image.h"
#include "nebula3d/photo/prepare.h"
#include "nebula3d/photo/stars.h"

namespace {

using neb::Image;

// Displayed luminance: Rec. 709 of the linear values, sRGB-encoded.
cv::Mat displayed(const Image& img) {
  const Image lum = neb::luminance(img);
  cv::Mat m(lum.height, lum.width, CV_32F);
  for (int r = 0; r < lum.height; ++r)
    for (int c = 0; c < lum.width; ++c) m.at<float>(r, c) = neb::linear_to_srgb(std::clamp(lum.at(c, r), 0.0f, 1.0f));
  return m;
}

struct Moments {
  double n = 0, s = 0, ss = 0;
  void add(double v) { n += 1, s += v, ss += v * v; }
  double mean() const { return n > 0 ? s / n : 0; }
  double sd() const { return n > 1 ? std::sqrt(std::max(0.0, ss / n - mean() * mean())) : 0; }
};

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<double> all_level, all_texture, all_step;
  int visible = 0;
  for (int a = 1; a < argc; ++a) {
    Image img = neb::read_image(argv[a]);
    neb::subtract_background(img, neb::estimate_background(img));
    const neb::StarField stars = neb::detect_stars(img);
    if (std::getenv("FILL_LIST"))  // each detection: position, peak, footprint radius
      for (const neb::Star& s : stars.stars) std::printf("  star %.1f %.1f peak %.3f radius %.1f\n", s.x, s.y, s.peak, s.radius);
    Image filled = img;
    neb::inpaint(filled, stars.mask(), !std::getenv("FILL_HARMONIC"));
    if (!std::getenv("FILL_HARMONIC") && !std::getenv("FILL_SMOOTH")) neb::match_texture(filled, img, stars.mask());
    if (const char* dir = std::getenv("FILL_OUT")) {
      for (const auto& [im, tag] : {std::pair{&img, "_sky_subtracted.png"}, std::pair{&filled, "_filled.png"}}) {
        Image shown = *im;
        for (float& v : shown.data) v = neb::linear_to_srgb(std::clamp(v, 0.0f, 1.0f));
        neb::write_png(std::string(dir) + "/" + std::filesystem::path(argv[a]).stem().string() + tag, shown);
      }
    }
    const cv::Mat before = displayed(img), after = displayed(filled);
    cv::Mat blur_before, blur_after;
    cv::GaussianBlur(before, blur_before, cv::Size(0, 0), 1.5);
    cv::GaussianBlur(after, blur_after, cv::Size(0, 0), 1.5);
    const cv::Mat hp_before = before - blur_before, hp_after = after - blur_after;
    std::vector<double> level, texture, step;
    int shown = 0;
    for (std::size_t k = 0; k < stars.stars.size(); ++k) {
      const neb::Star& s = stars.stars[k];
      const double r0 = s.radius + 2, r1 = r0 + std::max(3.0, s.radius);
      Moments fill, ring, fill_hp, ring_hp, edge, rim;
      for (int y = std::max(0, int(s.y - r1)); y <= std::min(img.height - 1, int(s.y + r1)); ++y)
        for (int x = std::max(0, int(s.x - r1)); x <= std::min(img.width - 1, int(s.x + r1)); ++x) {
          const int owner = stars.owner[std::size_t(y) * img.width + x];
          const double d = std::hypot(x - s.x, y - s.y);
          if (owner == int(k) + 1) {
            fill.add(after.at<float>(y, x));
            fill_hp.add(hp_after.at<float>(y, x));
            if (d > s.radius - 2) edge.add(after.at<float>(y, x));
          } else if (owner == 0 && d >= r0 && d <= r1) {
            ring.add(before.at<float>(y, x));
            ring_hp.add(hp_before.at<float>(y, x));
          }
          if (owner == 0 && d > s.radius && d <= s.radius + 2) rim.add(after.at<float>(y, x));
        }
      if (fill.n < 4 || ring.n < 8) continue;
      // The ring's spread, with a floor of 1/255 (one display level) on
      // empty sky, where it is quantisation alone.
      const double l = std::abs(fill.mean() - ring.mean()) / std::max(ring.sd(), 1.0 / 255);
      const double t = ring_hp.sd() > 0 ? fill_hp.sd() / ring_hp.sd() : 1.0;
      if (edge.n > 0 && rim.n > 0) step.push_back(std::abs(edge.mean() - rim.mean()) / std::max(ring.sd(), 1.0 / 255));
      level.push_back(l);
      texture.push_back(t);
      if (l > 1) ++shown;
    }
    std::printf("%-28s stars %4zu  level median %.2f  > 1σ: %3d  step median %.2f  texture median %.2f\n",
                std::filesystem::path(argv[a]).stem().string().c_str(), level.size(), median(level), shown, median(step),
                median(texture));
    all_level.insert(all_level.end(), level.begin(), level.end());
    all_texture.insert(all_texture.end(), texture.begin(), texture.end());
    all_step.insert(all_step.end(), step.begin(), step.end());
    visible += shown;
  }
  std::printf("all: %zu stars, level median %.2f, %d (%.1f %%) more than 1σ off their ring, step median %.2f, "
              "texture median %.2f\n",
              all_level.size(), median(all_level), visible,
              all_level.empty() ? 0.0 : 100.0 * visible / double(all_level.size()), median(all_step), median(all_texture));
  return 0;
}
