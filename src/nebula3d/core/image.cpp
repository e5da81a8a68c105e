#include "nebula3d/core/image.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <fmt/core.h>

#include "nebula3d/core/error.h"

namespace neb {

Image luminance(const Image& img) {
  if (img.channels == 1) return img;
  Image out(img.width, img.height, 1);
  for (std::size_t i = 0; i < out.data.size(); ++i)
    out.data[i] = luminance_of(img.data.data() + 3 * i, 3);
  return out;
}

Image channel_mean(const Image& img) {
  Image out(img.width, img.height, 1);
  for (std::size_t i = 0; i < out.data.size(); ++i) {
    float s = 0;
    for (int c = 0; c < img.channels; ++c) s += img.data[i * img.channels + c];
    out.data[i] = s / img.channels;
  }
  return out;
}

Image Image::channel(int ch) const {
  Image out(width, height, 1);
  for (std::size_t i = 0; i < out.data.size(); ++i) out.data[i] = data[i * channels + ch];
  return out;
}

float srgb_to_linear(float v) { return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f); }
float linear_to_srgb(float v) {
  v = std::clamp(v, 0.0f, 1.0f);
  return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
}

std::vector<MaskDisc> parse_mask_discs(const std::string& text, const std::string& what) {
  std::vector<MaskDisc> discs;
  std::size_t at = 0;
  while (at < text.size()) {
    const std::size_t end = std::min(text.find(';', at), text.size());
    const std::string one = text.substr(at, end - at);
    at = end + 1;
    if (one.find_first_not_of(' ') == std::string::npos) continue;
    MaskDisc d;
    char c1 = 0, c2 = 0;
    std::istringstream in(one);
    require(bool(in >> d.x >> c1 >> d.y >> c2 >> d.radius) && c1 == ',' && c2 == ',' && (in >> std::ws).eof() &&
                std::isfinite(d.x) && std::isfinite(d.y) && std::isfinite(d.radius) && d.radius > 0,
            what + " must be X,Y,R (pixels, R > 0), several joined by ';', not '" + one + "'");
    discs.push_back(d);
  }
  return discs;
}

std::string mask_discs_text(const std::vector<MaskDisc>& discs) {
  std::string s;
  for (const MaskDisc& d : discs) {
    if (!s.empty()) s.push_back(';');
    s.append(fmt::format("{},{},{}", d.x, d.y, d.radius));
  }
  return s;
}

namespace {
// Calls f(column, row) for each pixel of the image inside the disc.
template <class F>
void for_disc_pixels(const MaskDisc& d, int width, int height, F&& f) {
  const double r0 = std::max(0.0, std::floor(d.y - d.radius)), r1 = std::min(height - 1.0, std::ceil(d.y + d.radius));
  const double c0 = std::max(0.0, std::floor(d.x - d.radius)), c1 = std::min(width - 1.0, std::ceil(d.x + d.radius));
  for (double r = r0; r <= r1; ++r)
    for (double c = c0; c <= c1; ++c)
      if ((c - d.x) * (c - d.x) + (r - d.y) * (r - d.y) <= d.radius * d.radius) f(int(c), int(r));
}
}  // namespace

std::vector<std::uint8_t> masked_pixels(const Image& img, double saturation, const std::vector<MaskDisc>& discs) {
  std::vector<std::uint8_t> m = img.invalid;
  m.resize(std::size_t(img.width) * img.height, 0);
  if (saturation > 0)
    for (std::size_t i = 0; i < m.size(); ++i)
      for (int c = 0; c < img.channels; ++c) m[i] |= img.data[i * img.channels + c] >= saturation;
  for (const MaskDisc& d : discs)
    for_disc_pixels(d, img.width, img.height, [&](int c, int r) { m[std::size_t(r) * img.width + c] = 1; });
  return m;
}

bool disc_holds_a_pixel(const MaskDisc& disc, int width, int height) {
  bool any = false;
  for_disc_pixels(disc, width, height, [&](int, int) { any = true; });
  return any;
}

}  // namespace neb
