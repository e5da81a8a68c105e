// Image files: PNG, JPEG, TIFF and FITS in, PNG, TIFF and FITS out (the
// plain Image type is core/image.h).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "nebula3d/core/image.h"

namespace neb {


struct ImageReadOptions {
  // 8/16-bit PNG/JPEG/TIFF values are sRGB-encoded and are decoded to linear
  // light (CONTRACT §7); `linear` takes them as stored. FITS and float TIFF
  // are always linear.
  bool linear = false;
};

// PNG, JPEG, TIFF (8/16-bit integer, or 32-bit float TIFF) and FITS (a 2D
// image; a cube of three planes as RGB unless NEBRGB = F; any other cube's
// first plane), chosen by extension. Integer images are scaled
// to [0, 1] and decoded from sRGB unless `linear`; FITS values are used
// verbatim; alpha is dropped. Throws
// InputError naming the file and the problem.
Image read_image(const std::string& path, const ImageReadOptions& options = {});

// FITS: raw floats, first stored row the bottom one (CONTRACT §2). Colour
// images become a cube with NAXIS3 = channels. `header_cards` are copied
// verbatim (e.g. WCS keywords).
void write_fits_image(const std::string& path, const Image& image, const std::vector<std::string>& header_cards = {});
// PNG of values in [0, 1] (clamped), 8 or 16 bits per channel, stored as
// given. `srgb` marks the file as sRGB-encoded (an sRGB chunk).
void write_png(const std::string& path, const Image& image, int bits = 8, bool srgb = false);
// By extension: .fits/.fit/.fts raw, .png tone-mapped elsewhere (values in [0,1]).
bool is_fits_path(const std::string& path);

// FITS header cards of the WCS family (CTYPE*, CRPIX*, CRVAL*, CDELT*, CD*_*,
// PC*_*, CUNIT*, EQUINOX, RADESYS, ...) of a FITS image, for copying to outputs.
std::vector<std::string> read_fits_wcs_cards(const std::string& path);
// Masks an image's NaN and ±inf pixels as the FITS reader masks a file's
// (image.invalid, the values zeroed): for images given in memory (Python's
// astropy HDUs).
void mask_non_finite(Image& img);

// Whether an 80-column header card is of that family (by its keyword).
bool is_wcs_card(const std::string& card);

// The WCS cards of an image after taking the box [x0, x0 + n·scale) ×
// [y1 − n·scale, y1) (top-left pixel-edge coordinates) and resampling it to
// pixels `scale` input pixels wide: CRPIX shifted and scaled, CDELT and CD
// scaled, the rest kept.
std::vector<std::string> resample_wcs_cards(const std::vector<std::string>& cards, double x0, double y1, double scale,
                                            int image_height);

std::string lower_extension(const std::string& path);

}  // namespace neb
