// 2D images: the photographs that go in and the projections and renders that
// come out. Row 0 is the top row in memory, whatever the file stores
// (CONTRACT §2); channels are interleaved. A plain type below every folder
// (io/ reads and writes it).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace neb {

struct Image {
  int width = 0, height = 0, channels = 1;
  std::vector<float> data;  // (row·width + column)·channels + channel
  // Per pixel, 1 where the file holds no value (FITS NaN, ±inf or BLANK in
  // any channel; the value reads as 0); empty when every pixel has one.
  std::vector<std::uint8_t> invalid;

  Image() = default;
  Image(int w, int h, int c = 1) : width(w), height(h), channels(c), data(std::size_t(w) * h * c, 0.0f) {}
  float& at(int col, int row, int ch = 0) { return data[(std::size_t(row) * width + col) * channels + ch]; }
  float at(int col, int row, int ch = 0) const { return data[(std::size_t(row) * width + col) * channels + ch]; }
  Image channel(int ch) const;
};

// Rec. 709 luminance (0.2126 R + 0.7152 G + 0.0722 B) of an RGB image; a
// grey image is returned as it is.
Image luminance(const Image& img);
// The same of one pixel or voxel of `channels` (1 or 3) interleaved values.
inline float luminance_of(const float* v, int channels) {
  return channels == 3 ? 0.2126f * v[0] + 0.7152f * v[1] + 0.0722f * v[2] : v[0];
}
// The mean of the channels, pixel by pixel.
Image channel_mean(const Image& img);

// A disc of pixels to mask (`reconstruct --mask`): centre (column, row from
// the top) and radius, in the image's pixels; a pixel is in it when its
// centre is within the radius.
struct MaskDisc {
  double x = 0, y = 0, radius = 0;
};

// Per pixel, 1 where `img` holds no value (Image::invalid), where, with a
// saturation level above 0, any channel is at or above it, or where it lies
// in one of `discs`: the pixels that `reconstruct` gives no weight
// (--saturation, --mask) and `compare` leaves out.
std::vector<std::uint8_t> masked_pixels(const Image& img, double saturation, const std::vector<MaskDisc>& discs = {});
// "X,Y,R" or several joined by ';' (spaces allowed); "" is none. Throws
// InputError naming `what` on anything else or a radius that is not positive.
std::vector<MaskDisc> parse_mask_discs(const std::string& text, const std::string& what);
// The same list as text that parses back to it exactly.
std::string mask_discs_text(const std::vector<MaskDisc>& discs);
// Whether the disc holds a pixel of a width × height image (a disc off the
// image, as from swapped coordinates, masks nothing).
bool disc_holds_a_pixel(const MaskDisc& disc, int width, int height);

// The sRGB transfer curve (IEC 61966-2-1), on values in [0, 1].
float srgb_to_linear(float v);
float linear_to_srgb(float v);

}  // namespace neb
