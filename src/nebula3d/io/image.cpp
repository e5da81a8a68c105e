#include "nebula3d/io/image.h"

#include <algorithm>
#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>

#include <fitsio.h>
#include <jpeglib.h>
#include <png.h>
#include <tiffio.h>

#include "nebula3d/core/error.h"
#include "nebula3d/core/memory.h"
#include "nebula3d/io/atomic_file.h"

namespace neb {

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".gz") {
    std::string stem = std::filesystem::path(path).stem().string();
    return lower_extension(stem) + ".gz";
  }
  return ext;
}

bool is_fits_path(const std::string& path) {
  const std::string e = lower_extension(path);
  return e == ".fits" || e == ".fit" || e == ".fts" || e == ".fits.gz";
}

namespace {

// Keeps at most 3 colour channels: grey (1), grey+alpha (2→1), RGB (3), RGBA (4→3).
int kept_channels(int channels) { return channels >= 3 ? 3 : 1; }

struct FileCloser {
  void operator()(FILE* f) const {
    if (f) std::fclose(f);
  }
};
using FilePtr = std::unique_ptr<FILE, FileCloser>;

FilePtr open_for_reading(const std::string& path) {
  std::error_code ec;
  require(std::filesystem::exists(path, ec), "input file '" + path + "' does not exist");
  require(!std::filesystem::is_directory(path, ec), "input '" + path + "' is a folder, not an image");
  FilePtr f(std::fopen(path.c_str(), "rb"));
  require(bool(f), "cannot open '" + path + "'");
  return f;
}

// Bounds the sizes of a file's header before anything is allocated for them
// (issue #25): sides up to 2^20 and the pixels' floats (with the decoder's
// copy) within available memory.
void check_image_size(const std::string& path, long long w, long long h, long long channels) {
  require(w > 0 && h > 0 && channels > 0, "'" + path + "' has no image data");
  require(w <= (1 << 20) && h <= (1 << 20) && channels <= 4096,
          "'" + path + "': image size " + std::to_string(w) + "x" + std::to_string(h) + " is beyond nebula3d's limit (2^20 per side)");
  checked_bytes(std::uint64_t(w) * std::uint64_t(h) * std::uint64_t(channels), 2 * sizeof(float),
                "reading '" + path + "'");
}

// ---- PNG (libpng, classic API so that 16-bit values stay as stored) ----
Image read_png(const std::string& path) {
  FilePtr f = open_for_reading(path);
  unsigned char sig[8] = {};
  require(std::fread(sig, 1, 8, f.get()) == 8 && png_sig_cmp(sig, 0, 8) == 0, "'" + path + "' is not a PNG file");
  // Silent handlers: the error reaches the user as one line, from us.
  png_structp png = png_create_read_struct(
      PNG_LIBPNG_VER_STRING, nullptr, [](png_structp p, png_const_charp) { png_longjmp(p, 1); },
      [](png_structp, png_const_charp) {});
  png_infop info = png_create_info_struct(png);
  std::vector<unsigned char> pixels;
  std::vector<png_bytep> rows;
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    fail("'" + path + "' is a corrupt or truncated PNG file");
  }
  png_init_io(png, f.get());
  png_set_sig_bytes(png, 8);
  png_read_info(png, info);
  png_set_expand(png);  // palette → RGB, grey < 8 bit → 8 bit, tRNS → alpha
  png_read_update_info(png, info);
  const int w = int(png_get_image_width(png, info)), h = int(png_get_image_height(png, info));
  const int ch = png_get_channels(png, info), depth = png_get_bit_depth(png, info);
  const std::size_t rowbytes = png_get_rowbytes(png, info);
  try {
    check_image_size(path, w, h, ch);
  } catch (const InputError&) {
    png_destroy_read_struct(&png, &info, nullptr);
    throw;
  }
  pixels.resize(rowbytes * h);
  rows.resize(h);
  for (int r = 0; r < h; ++r) rows[r] = pixels.data() + rowbytes * r;
  png_read_image(png, rows.data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  const int keep = kept_channels(ch);
  Image img(w, h, keep);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      for (int k = 0; k < keep; ++k) {
        const std::size_t s = std::size_t(c) * ch + k;
        img.at(c, r, k) = depth == 16 ? float((rows[r][2 * s] << 8) | rows[r][2 * s + 1]) / 65535.0f
                                      : float(rows[r][s]) / 255.0f;
      }
  return img;
}

// ---- JPEG (libjpeg-turbo) ----
struct JpegError {
  jpeg_error_mgr mgr;
  std::jmp_buf jump;
};
void jpeg_error_exit(j_common_ptr cinfo) { std::longjmp(reinterpret_cast<JpegError*>(cinfo->err)->jump, 1); }

Image read_jpeg(const std::string& path) {
  FilePtr f = open_for_reading(path);
  jpeg_decompress_struct cinfo;
  JpegError err;
  cinfo.err = jpeg_std_error(&err.mgr);
  err.mgr.error_exit = jpeg_error_exit;
  err.mgr.output_message = [](j_common_ptr) {};
  std::vector<unsigned char> pixels;
  if (setjmp(err.jump)) {
    jpeg_destroy_decompress(&cinfo);
    fail("'" + path + "' is a corrupt or truncated JPEG file");
  }
  jpeg_create_decompress(&cinfo);
  jpeg_stdio_src(&cinfo, f.get());
  jpeg_read_header(&cinfo, TRUE);
  try {
    check_image_size(path, cinfo.image_width, cinfo.image_height, cinfo.num_components);
  } catch (const InputError&) {
    jpeg_destroy_decompress(&cinfo);
    throw;
  }
  jpeg_start_decompress(&cinfo);
  const int w = int(cinfo.output_width), h = int(cinfo.output_height), ch = cinfo.output_components;
  pixels.resize(std::size_t(w) * h * ch);
  while (cinfo.output_scanline < cinfo.output_height) {
    JSAMPROW row = pixels.data() + std::size_t(cinfo.output_scanline) * w * ch;
    jpeg_read_scanlines(&cinfo, &row, 1);
  }
  // libjpeg reports a truncated file as a warning and pads; treat it as an error.
  const bool truncated = err.mgr.num_warnings > 0;
  jpeg_finish_decompress(&cinfo);
  jpeg_destroy_decompress(&cinfo);
  require(!truncated, "'" + path + "' is a corrupt or truncated JPEG file");
  const int keep = kept_channels(ch);
  Image img(w, h, keep);
  for (std::size_t i = 0; i < std::size_t(w) * h; ++i)
    for (int k = 0; k < keep; ++k) img.data[i * keep + k] = pixels[i * ch + k] / 255.0f;
  return img;
}

// ---- TIFF (libtiff) ----
Image read_tiff(const std::string& path, bool& is_float) {
  open_for_reading(path);
  TIFFSetErrorHandler(nullptr);
  TIFFSetWarningHandler(nullptr);
  std::unique_ptr<TIFF, void (*)(TIFF*)> tif(TIFFOpen(path.c_str(), "r"), TIFFClose);
  require(bool(tif), "'" + path + "' is not a readable TIFF file");
  uint32_t w = 0, h = 0;
  uint16_t bits = 8, spp = 1, planar = PLANARCONFIG_CONTIG, format = SAMPLEFORMAT_UINT;
  TIFFGetField(tif.get(), TIFFTAG_IMAGEWIDTH, &w);
  TIFFGetField(tif.get(), TIFFTAG_IMAGELENGTH, &h);
  TIFFGetFieldDefaulted(tif.get(), TIFFTAG_BITSPERSAMPLE, &bits);
  TIFFGetFieldDefaulted(tif.get(), TIFFTAG_SAMPLESPERPIXEL, &spp);
  TIFFGetFieldDefaulted(tif.get(), TIFFTAG_PLANARCONFIG, &planar);
  TIFFGetFieldDefaulted(tif.get(), TIFFTAG_SAMPLEFORMAT, &format);
  require(w > 0 && h > 0, "'" + path + "' has no image data");
  require(planar == PLANARCONFIG_CONTIG, "'" + path + "': planar TIFF layouts are not supported");
  const bool ok_format = (format == SAMPLEFORMAT_UINT && (bits == 8 || bits == 16)) ||
                         (format == SAMPLEFORMAT_IEEEFP && bits == 32);
  require(ok_format, "'" + path + "': only 8/16-bit integer and 32-bit float TIFF images are supported");
  is_float = format == SAMPLEFORMAT_IEEEFP;
  require(spp >= 1, "'" + path + "' has no samples per pixel");
  check_image_size(path, w, h, spp);
  const int keep = kept_channels(spp);
  Image img(int(w), int(h), keep);
  std::vector<unsigned char> line(std::size_t(std::max<tmsize_t>(0, TIFFScanlineSize(tif.get()))));
  require(line.size() >= std::size_t(w) * spp * (bits / 8), "'" + path + "' is a corrupt TIFF file (short scanlines)");
  for (uint32_t r = 0; r < h; ++r) {
    require(TIFFReadScanline(tif.get(), line.data(), r) >= 0, "'" + path + "' is a corrupt or truncated TIFF file");
    for (uint32_t c = 0; c < w; ++c)
      for (int k = 0; k < keep; ++k) {
        const std::size_t s = std::size_t(c) * spp + k;
        float v;
        if (bits == 8) {
          v = line[s] / 255.0f;
        } else if (bits == 16) {
          uint16_t q;
          std::memcpy(&q, line.data() + 2 * s, 2);
          v = q / 65535.0f;
        } else {
          std::memcpy(&v, line.data() + 4 * s, 4);
        }
        img.at(int(c), int(r), k) = v;
      }
  }
  return img;
}

// ---- FITS (CFITSIO) ----
std::string fits_message(int status) {
  char text[FLEN_STATUS] = {};
  fits_get_errstatus(status, text);
  return text;
}

Image read_fits(const std::string& path) {
  open_for_reading(path);
  fitsfile* f = nullptr;
  int status = 0;
  fits_open_image(&f, path.c_str(), READONLY, &status);
  require(status == 0, "'" + path + "' is not a readable FITS image: " + fits_message(status));
  int naxis = 0;
  long naxes[3] = {1, 1, 1};
  fits_get_img_dim(f, &naxis, &status);
  fits_get_img_size(f, 3, naxes, &status);
  if (status || naxis < 2) {
    fits_close_file(f, &status);
    fail("'" + path + "' holds no 2D image");
  }
  const long w = naxes[0], h = naxes[1];
  try {
    check_image_size(path, w, h, 1);
  } catch (const InputError&) {
    fits_close_file(f, &status);
    throw;
  }
  // A cube of three planes is R, G and B, as Siril, PixInsight and
  // nebula3d itself (NEBRGB = T) write colour, and as a narrowband set is
  // mapped to colour; NEBRGB = F says otherwise. Other cubes are read as
  // their first plane.
  int rgb = 1, ks = 0;
  fits_read_key(f, TLOGICAL, "NEBRGB", &rgb, nullptr, &ks);
  if (ks != 0) rgb = 1;  // no NEBRGB: the three planes are colour
  const int channels = (rgb && naxis == 3 && naxes[2] == 3) ? 3 : 1;
  std::vector<float> plane(std::size_t(w) * h * channels);
  // Undefined pixels (BLANK of an integer image, NaN of a float one) come
  // back flagged, as do ±inf: all are masked, not read as data.
  std::vector<char> undefined(plane.size(), 0);
  long first[3] = {1, 1, 1};
  int anynull = 0;
  fits_read_pixnull(f, TFLOAT, first, LONGLONG(plane.size()), plane.data(), undefined.data(), &anynull, &status);
  const int read_status = status;
  status = 0;
  fits_close_file(f, &status);
  require(read_status == 0, "'" + path + "' is a corrupt or truncated FITS file: " + fits_message(read_status));
  Image img(int(w), int(h), channels);
  std::vector<std::uint8_t> invalid(std::size_t(w) * h, 0);
  bool any = false;
  for (int ch = 0; ch < channels; ++ch)
    for (long r = 0; r < h; ++r)  // FITS stores the bottom row first
      for (long c = 0; c < w; ++c) {
        const std::size_t q = (std::size_t(ch) * h + (h - 1 - r)) * w + c;
        const float v = plane[q];
        const bool bad = undefined[q] || !std::isfinite(v);
        img.at(int(c), int(r), ch) = bad ? 0.0f : v;
        if (bad) invalid[std::size_t(r) * w + c] = 1, any = true;
      }
  if (any) img.invalid = std::move(invalid);
  return img;
}

}  // namespace

Image read_image(const std::string& path, const ImageReadOptions& options) {
  const std::string ext = lower_extension(path);
  Image img;
  bool img_is_float = false;
  if (ext == ".png") {
    img = read_png(path);
  } else if (ext == ".jpg" || ext == ".jpeg") {
    img = read_jpeg(path);
  } else if (ext == ".tif" || ext == ".tiff") {
    img = read_tiff(path, img_is_float);
  } else if (is_fits_path(path)) {
    return read_fits(path);  // FITS values are verbatim (CONTRACT §2)
  } else {
    fail("unknown image extension '" + ext + "' of '" + path + "' (use .png, .jpg, .tif or .fits)");
  }
  if (!options.linear && !img_is_float)
    for (float& v : img.data) v = srgb_to_linear(v);
  return img;
}

void mask_non_finite(Image& img) {
  const std::size_t pixels = std::size_t(img.width) * img.height;
  for (std::size_t i = 0; i < pixels; ++i)
    for (int c = 0; c < img.channels; ++c) {
      float& v = img.data[i * img.channels + c];
      if (std::isfinite(v)) continue;
      v = 0.0f;
      img.invalid.resize(pixels, 0);
      img.invalid[i] = 1;
    }
}

bool is_wcs_card(const std::string& card) {
  static const char* prefixes[] = {"CTYPE", "CRPIX", "CRVAL", "CDELT", "CUNIT", "CROTA", "CD1_", "CD2_",
                                   "PC1_",  "PC2_",  "EQUINOX", "RADESYS", "EPOCH", "LONPOLE", "LATPOLE", "WCSAXES"};
  for (const char* p : prefixes)
    if (card.compare(0, std::strlen(p), p) == 0) return true;
  return false;
}

std::vector<std::string> read_fits_wcs_cards(const std::string& path) {
  std::vector<std::string> cards;
  fitsfile* f = nullptr;
  int status = 0;
  if (fits_open_image(&f, path.c_str(), READONLY, &status)) return cards;
  int nkeys = 0;
  fits_get_hdrspace(f, &nkeys, nullptr, &status);
  for (int i = 1; i <= nkeys && !status; ++i) {
    char card[FLEN_CARD] = {};
    fits_read_record(f, i, card, &status);
    if (is_wcs_card(card)) cards.emplace_back(card);
  }
  status = 0;
  fits_close_file(f, &status);
  return cards;
}

std::vector<std::string> resample_wcs_cards(const std::vector<std::string>& cards, double x0, double y1,
                                            double scale, int image_height) {
  // Old FITS pixel X (1-based, centres at integers) of new pixel i is
  // (x0 + 0.5) + (i − 0.5)·scale, so i = (X − x0 − 0.5)/scale + 0.5; rows
  // likewise from the box's bottom edge, FITS H − y1 + 0.5.
  const double ox = x0 + 0.5, oy = image_height - y1 + 0.5;
  std::vector<std::string> out;
  for (const std::string& card : cards) {
    std::string key = card.substr(0, std::min<std::size_t>(8, card.size()));
    while (!key.empty() && key.back() == ' ') key.pop_back();
    const bool pixel = key == "CRPIX1" || key == "CRPIX2";
    const bool step = key == "CDELT1" || key == "CDELT2" || key.rfind("CD1_", 0) == 0 || key.rfind("CD2_", 0) == 0;
    const auto eq = card.find('=');
    if ((!pixel && !step) || eq == std::string::npos) {
      out.push_back(card);
      continue;
    }
    double value = std::strtod(card.c_str() + eq + 1, nullptr);
    if (key == "CRPIX1") value = (value - ox) / scale + 0.5;
    else if (key == "CRPIX2") value = (value - oy) / scale + 0.5;
    else value *= scale;
    char buf[81];
    std::snprintf(buf, sizeof buf, "%-8s= %20.12G", key.c_str(), value);
    out.emplace_back(buf);
  }
  return out;
}

void write_fits_image(const std::string& path, const Image& image, const std::vector<std::string>& header_cards) {
  write_atomically(path, [&](const std::string& tmp) {
    fitsfile* f = nullptr;
    int status = 0;
    const std::string name = "!" + tmp;
    fits_create_file(&f, name.c_str(), &status);
    require(status == 0, "cannot create '" + path + "': " + fits_message(status));
    long naxes[3] = {image.width, image.height, image.channels};
    fits_create_img(f, FLOAT_IMG, image.channels > 1 ? 3 : 2, naxes, &status);
    for (const std::string& card : header_cards) fits_write_record(f, card.c_str(), &status);
    if (image.channels == 3) {
      int yes = 1;
      fits_write_key(f, TLOGICAL, "NEBRGB", &yes, "planes are R, G, B (nebula3d)", &status);
    }
    // Planes of channels, bottom row first.
    std::vector<float> plane(std::size_t(image.width) * image.height * image.channels);
    for (int ch = 0; ch < image.channels; ++ch)
      for (int r = 0; r < image.height; ++r)
        for (int c = 0; c < image.width; ++c)
          plane[(std::size_t(ch) * image.height + (image.height - 1 - r)) * image.width + c] = image.at(c, r, ch);
    long first[3] = {1, 1, 1};
    fits_write_pix(f, TFLOAT, first, LONGLONG(plane.size()), plane.data(), &status);
    fits_close_file(f, &status);
    require(status == 0, "cannot write '" + path + "': " + fits_message(status));
  });
}

void write_png(const std::string& path, const Image& image, int bits, bool srgb) {
  require(bits == 8 || bits == 16, "PNG depth must be 8 or 16 bits");
  require(image.channels == 1 || image.channels == 3, "PNG output needs 1 or 3 channels");
  write_atomically(path, [&](const std::string& tmp) {
    FilePtr f(std::fopen(tmp.c_str(), "wb"));
    require(bool(f), "cannot write '" + path + "'");
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png_create_info_struct(png);
    const int bpp = bits / 8 * image.channels;
    std::vector<unsigned char> row(std::size_t(image.width) * bpp);
    if (setjmp(png_jmpbuf(png))) {
      png_destroy_write_struct(&png, &info);
      fail("cannot write '" + path + "'");
    }
    png_init_io(png, f.get());
    png_set_IHDR(png, info, image.width, image.height, bits, image.channels == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_GRAY,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    if (srgb) png_set_sRGB_gAMA_and_cHRM(png, info, PNG_sRGB_INTENT_PERCEPTUAL);
    png_write_info(png, info);
    for (int r = 0; r < image.height; ++r) {
      for (int c = 0; c < image.width; ++c)
        for (int k = 0; k < image.channels; ++k) {
          const float v = std::clamp(image.at(c, r, k), 0.0f, 1.0f);
          const std::size_t s = std::size_t(c) * image.channels + k;
          if (bits == 8) {
            row[s] = static_cast<unsigned char>(std::lround(v * 255.0f));
          } else {
            const unsigned q = unsigned(std::lround(v * 65535.0f));
            row[2 * s] = static_cast<unsigned char>(q >> 8);
            row[2 * s + 1] = static_cast<unsigned char>(q & 255);
          }
        }
      png_write_row(png, row.data());
    }
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    require(std::fflush(f.get()) == 0, "cannot write '" + path + "' (disk full?)");
  });
}

}  // namespace neb
