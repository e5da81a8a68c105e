// 2D images: the photographs that go in and the projections and renders that
// come out. Row 0 is the top row in memory, whatever the file stores
// (CONTRACT §2); channels are interleaved.
#pragma once
#include <string>
#include <vector>

namespace neb {

struct Image {
  int width = 0, height = 0, channels = 1;
  std::vector<float> data;  // (row·width + column)·channels + channel

  Image() = default;
  Image(int w, int h, int c = 1) : width(w), height(h), channels(c), data(std::size_t(w) * h * c, 0.0f) {}
  float& at(int col, int row, int ch = 0) { return data[(std::size_t(row) * width + col) * channels + ch]; }
  float at(int col, int row, int ch = 0) const { return data[(std::size_t(row) * width + col) * channels + ch]; }
  Image channel(int ch) const;
};

// Rec. 709 luminance (0.2126 R + 0.7152 G + 0.0722 B) of an RGB image; a
// grey image is returned as it is.
Image luminance(const Image& img);
// The mean of the channels, pixel by pixel.
Image channel_mean(const Image& img);

struct ImageReadOptions {
  bool srgb = false;  // decode 8/16-bit sRGB-encoded values to linear light
};

// PNG, JPEG, TIFF (8/16-bit integer, or 32-bit float TIFF) and FITS (float, or
// the first plane of a cube), chosen by extension. Integer images are scaled
// to [0, 1]; FITS values are used verbatim; alpha is dropped. Throws
// InputError naming the file and the problem.
Image read_image(const std::string& path, const ImageReadOptions& options = {});

// FITS: raw floats, first stored row the bottom one (CONTRACT §2). Colour
// images become a cube with NAXIS3 = channels. `header_cards` are copied
// verbatim (e.g. WCS keywords).
void write_fits_image(const std::string& path, const Image& image, const std::vector<std::string>& header_cards = {});
// PNG of values in [0, 1] (clamped), 8 or 16 bits per channel.
void write_png(const std::string& path, const Image& image, int bits = 8);
// By extension: .fits/.fit/.fts raw, .png tone-mapped elsewhere (values in [0,1]).
bool is_fits_path(const std::string& path);

// FITS header cards of the WCS family (CTYPE*, CRPIX*, CRVAL*, CDELT*, CD*_*,
// PC*_*, CUNIT*, EQUINOX, RADESYS, ...) of a FITS image, for copying to outputs.
std::vector<std::string> read_fits_wcs_cards(const std::string& path);

std::string lower_extension(const std::string& path);

}  // namespace neb
