#include "nebula3d/core/image.h"

#include <algorithm>
#include <cmath>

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

std::vector<std::uint8_t> masked_pixels(const Image& img, double saturation) {
  std::vector<std::uint8_t> m = img.invalid;
  m.resize(std::size_t(img.width) * img.height, 0);
  if (saturation > 0)
    for (std::size_t i = 0; i < m.size(); ++i)
      for (int c = 0; c < img.channels; ++c) m[i] |= img.data[i * img.channels + c] >= saturation;
  return m;
}

}  // namespace neb
