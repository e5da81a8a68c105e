// Proves that every image and volume format round-trips with the orientation
// and scale of CONTRACT §2 and §5: PNG/JPEG/TIFF rows top first, FITS rows
// bottom first (checked against the raw FITS pixel (1,1)), integer scaling to
// [0, 1], verbatim FITS values, NRRD/FITS cubes/VTI headers, atomic writes,
// and one-line errors for missing, corrupt and truncated files.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <fitsio.h>
#include <zlib.h>
#include <jpeglib.h>
#include <png.h>
#include <tiffio.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include <fmt/core.h>

#include "nebula3d/core/error.h"
#include "nebula3d/geometry/view.h"
#include "nebula3d/io/exr.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/volume_io.h"
#include "nebula3d/io/vdb.h"
#include "test_dir.h"

namespace neb {
namespace {

std::string test_dir() { return test::test_dir("io_test_files"); }

Image ramp(int w, int h, int ch) {
  Image img(w, h, ch);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      for (int k = 0; k < ch; ++k) img.at(c, r, k) = float((r * w + c) * ch + k) / float(w * h * ch);
  return img;
}

TEST(ImageIO, FitsKeepsValuesAndStoresBottomRowFirst) {
  const std::string dir = test_dir();
  Image img = ramp(5, 4, 1);
  img.at(0, 3) = 1234.5f;  // bottom-left pixel, FITS pixel (1,1)
  img.at(0, 0) = -7.25f;   // top-left, FITS pixel (1, NAXIS2)
  const std::string p = dir + "/a.fits";
  write_fits_image(p, img);
  fitsfile* f = nullptr;
  int status = 0;
  fits_open_file(&f, p.c_str(), READONLY, &status);
  float v = 0;
  long first[2] = {1, 1};
  fits_read_pix(f, TFLOAT, first, 1, nullptr, &v, nullptr, &status);
  EXPECT_EQ(v, 1234.5f);
  long top[2] = {1, 4};
  fits_read_pix(f, TFLOAT, top, 1, nullptr, &v, nullptr, &status);
  EXPECT_EQ(v, -7.25f);
  fits_close_file(f, &status);
  const Image back = read_image(p);
  ASSERT_EQ(back.width, 5);
  ASSERT_EQ(back.height, 4);
  for (std::size_t i = 0; i < img.data.size(); ++i) EXPECT_EQ(back.data[i], img.data[i]);
}

// A cube of three planes without nebula3d's NEBRGB key (as Siril and
// PixInsight write colour) is read as RGB, plane k as channel k; with NEBRGB
// = F, or with another number of planes, as its first plane.
TEST(ImageIO, FitsCubeOfThreePlanesIsColour) {
  const std::string dir = test_dir();
  const auto write_cube = [&](const std::string& p, long planes, int nebrgb) {
    std::filesystem::remove(p);
    fitsfile* f = nullptr;
    int status = 0;
    long naxes[3] = {4, 2, planes};
    fits_create_file(&f, p.c_str(), &status);
    fits_create_img(f, FLOAT_IMG, 3, naxes, &status);
    if (nebrgb >= 0) fits_write_key(f, TLOGICAL, "NEBRGB", &nebrgb, nullptr, &status);
    std::vector<float> v(std::size_t(4 * 2 * planes));
    for (std::size_t i = 0; i < v.size(); ++i) v[i] = float(i);  // plane k, row r (from the bottom), column c
    long first[3] = {1, 1, 1};
    fits_write_pix(f, TFLOAT, first, LONGLONG(v.size()), v.data(), &status);
    fits_close_file(f, &status);
    ASSERT_EQ(status, 0);
  };
  write_cube(dir + "/rgb.fits", 3, -1);
  const Image rgb = read_image(dir + "/rgb.fits");
  ASSERT_EQ(rgb.channels, 3);
  // Top-left pixel: FITS row 2 of each plane, column 1.
  for (int k = 0; k < 3; ++k) EXPECT_EQ(rgb.at(0, 0, k), float(8 * k + 4)) << k;
  EXPECT_EQ(rgb.at(3, 1, 2), float(8 * 2 + 3));
  write_cube(dir + "/planes.fits", 3, 0);
  EXPECT_EQ(read_image(dir + "/planes.fits").channels, 1);
  write_cube(dir + "/four.fits", 4, -1);
  const Image four = read_image(dir + "/four.fits");
  ASSERT_EQ(four.channels, 1);
  EXPECT_EQ(four.at(0, 0), 4.0f);
}

TEST(ImageIO, PngRoundTrip8And16Bit) {
  const std::string dir = test_dir();
  for (int bits : {8, 16})
    for (int ch : {1, 3}) {
      Image img = ramp(7, 3, ch);
      const std::string p = dir + "/r" + std::to_string(bits) + std::to_string(ch) + ".png";
      write_png(p, img, bits);
      const Image back = read_image(p, {.linear = true});
      ASSERT_EQ(back.channels, ch);
      const float q = bits == 8 ? 0.5f / 255 : 0.5f / 65535;
      for (std::size_t i = 0; i < img.data.size(); ++i) EXPECT_NEAR(back.data[i], img.data[i], q + 1e-7f);
      EXPECT_NEAR(back.at(6, 0, 0), img.at(6, 0, 0), q + 1e-7f);  // top row stays on top
    }
}

TEST(ImageIO, TiffAndJpegScaledToUnitRange) {
  const std::string dir = test_dir();
  // 16-bit grey TIFF with a known top-left value.
  const std::string t = dir + "/g16.tif";
  TIFF* tif = TIFFOpen(t.c_str(), "w");
  TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, 4);
  TIFFSetField(tif, TIFFTAG_IMAGELENGTH, 2);
  TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, 16);
  TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, 1);
  TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
  TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  uint16_t rows[2][4] = {{65535, 0, 0, 0}, {0, 0, 0, 32768}};
  for (int r = 0; r < 2; ++r) TIFFWriteScanline(tif, rows[r], r);
  TIFFClose(tif);
  const Image ti = read_image(t, {.linear = true});
  EXPECT_FLOAT_EQ(ti.at(0, 0), 1.0f);
  EXPECT_NEAR(ti.at(3, 1), 32768.0f / 65535.0f, 1e-6);
  EXPECT_EQ(ti.at(3, 0), 0.0f);
  // By default the stored values are sRGB-decoded: 32768/65535 = 0.50001
  // encodes linear ((0.50001 + 0.055)/1.055)^2.4 = 0.21406.
  const Image decoded = read_image(t);
  EXPECT_FLOAT_EQ(decoded.at(0, 0), 1.0f);
  EXPECT_NEAR(decoded.at(3, 1), 0.214055, 1e-5);
  EXPECT_EQ(decoded.at(3, 0), 0.0f);
  // JPEG (lossy: a smooth ramp, top row bright, left column bright).
  {
    const int w = 32, h = 16;
    std::vector<unsigned char> px(w * h * 3);
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c)
        for (int k = 0; k < 3; ++k) px[(r * w + c) * 3 + k] = static_cast<unsigned char>(255 - 4 * r - 3 * c);
    const std::string jp = dir + "/ramp.jpg";
    FILE* f = std::fopen(jp.c_str(), "wb");
    jpeg_compress_struct cinfo;
    jpeg_error_mgr jerr;
    cinfo.err = jpeg_std_error(&jerr);
    jpeg_create_compress(&cinfo);
    jpeg_stdio_dest(&cinfo, f);
    cinfo.image_width = w;
    cinfo.image_height = h;
    cinfo.input_components = 3;
    cinfo.in_color_space = JCS_RGB;
    jpeg_set_defaults(&cinfo);
    jpeg_set_quality(&cinfo, 98, TRUE);
    jpeg_start_compress(&cinfo, TRUE);
    for (int r = 0; r < h; ++r) {
      JSAMPROW row = px.data() + r * w * 3;
      jpeg_write_scanlines(&cinfo, &row, 1);
    }
    jpeg_finish_compress(&cinfo);
    jpeg_destroy_compress(&cinfo);
    std::fclose(f);
    const Image ji = read_image(jp, {.linear = true});
    ASSERT_EQ(ji.width, w);
    ASSERT_EQ(ji.height, h);
    ASSERT_EQ(ji.channels, 3);
    for (int r = 0; r < h; r += 5)
      for (int c = 0; c < w; c += 7) EXPECT_NEAR(ji.at(c, r, 1), (255 - 4 * r - 3 * c) / 255.0f, 0.03f) << c << "," << r;
    // A truncated JPEG is an error, not a padded image.
    std::filesystem::copy_file(jp, dir + "/cut.jpg", std::filesystem::copy_options::overwrite_existing);
    std::filesystem::resize_file(dir + "/cut.jpg", std::filesystem::file_size(jp) / 2);
    EXPECT_THROW(read_image(dir + "/cut.jpg"), InputError);
  }
  // sRGB decoding (the default) maps 0.5 (≈ 128/255) to ≈ 0.2158, and the
  // encoding inverts it.
  Image half(2, 2, 1);
  for (float& v : half.data) v = 128.0f / 255.0f;
  write_png(dir + "/half.png", half);
  EXPECT_NEAR(read_image(dir + "/half.png").at(0, 0), 0.2158f, 1e-3);
  EXPECT_NEAR(read_image(dir + "/half.png", {.linear = true}).at(0, 0), 128.0f / 255.0f, 1e-6);
  for (float v : {0.0f, 0.002f, 0.0031308f, 0.2f, 0.5f, 1.0f}) EXPECT_NEAR(srgb_to_linear(linear_to_srgb(v)), v, 1e-6);
}

TEST(ImageIO, ExrWritesFloatChannels) {
  const std::string dir = test_dir();
  if (!openexr_available()) GTEST_SKIP() << "built without OpenEXR";
  const Image img = ramp(9, 5, 3);
  write_exr(dir + "/r.exr", img);
  std::ifstream in(dir + "/r.exr", std::ios::binary);
  unsigned char magic[4] = {};
  in.read(reinterpret_cast<char*>(magic), 4);
  EXPECT_EQ(magic[0], 0x76);  // OpenEXR magic number 20000630
  EXPECT_EQ(magic[1], 0x2f);
  EXPECT_EQ(magic[2], 0x31);
  EXPECT_EQ(magic[3], 0x01);
  EXPECT_GT(std::filesystem::file_size(dir + "/r.exr"), 9u * 5u * 3u * 4u);
}

TEST(ImageIO, BadFilesGiveOneLineErrors) {
  const std::string dir = test_dir();
  EXPECT_THROW(read_image(dir + "/missing.png"), InputError);
  EXPECT_THROW(read_image(dir + "/x.bmp"), InputError);
  std::ofstream(dir + "/junk.png") << "not a png";
  EXPECT_THROW(read_image(dir + "/junk.png"), InputError);
  // A truncated PNG.
  write_png(dir + "/full.png", ramp(64, 64, 3));
  std::filesystem::copy_file(dir + "/full.png", dir + "/cut.png", std::filesystem::copy_options::overwrite_existing);
  std::filesystem::resize_file(dir + "/cut.png", 200);
  EXPECT_THROW(read_image(dir + "/cut.png"), InputError);
  try {
    read_image(dir + "/cut.png");
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("cut.png"), std::string::npos);
  }
}

// The message of the InputError that `f` throws ("" when it throws none).
template <class F>
std::string refusal(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// Headers that ask for more than they hold or than memory has are refused
// before anything is allocated (issue #25): a one-line InputError naming
// the file, whatever the header claims.
TEST(ImageIO, HeaderSizesAreBoundedBeforeAllocation) {
  const std::string dir = test_dir();
  // PNG: IHDR of 1,000,000² RGB (libpng's own limit), then an empty IDAT.
  {
    auto be32 = [](std::string& s, std::uint32_t v) {
      for (int k = 3; k >= 0; --k) s += char((v >> (8 * k)) & 255);
    };
    auto chunk = [&](std::string& out, const std::string& type, const std::string& body) {
      be32(out, std::uint32_t(body.size()));
      const std::string tb = type + body;
      out += tb;
      be32(out, std::uint32_t(crc32(0, reinterpret_cast<const Bytef*>(tb.data()), uInt(tb.size()))));
    };
    std::string ihdr, png = "\x89PNG\r\n\x1a\n";
    be32(ihdr, 1000000);
    be32(ihdr, 1000000);
    ihdr += std::string("\x08\x02\x00\x00\x00", 5);
    chunk(png, "IHDR", ihdr);
    chunk(png, "IDAT", "");
    std::ofstream(dir + "/huge.png", std::ios::binary) << png;
  }
  // FITS: a header of 100000² floats and no data.
  {
    std::string h;
    for (const char* card : {"SIMPLE  =                    T", "BITPIX  =                  -32", "NAXIS   =                    2",
                             "NAXIS1  =               100000", "NAXIS2  =               100000", "END"})
      h += fmt::format("{:<80}", card);
    h.resize(2880, ' ');
    std::ofstream(dir + "/huge.fits", std::ios::binary) << h;
  }
  for (const char* name : {"huge.png", "huge.fits"}) {
    const std::string m = refusal([&] { read_image(dir + "/" + name); });
    EXPECT_NE(m.find(name), std::string::npos) << m;
    EXPECT_NE(m.find("not enough memory"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  }
  // NRRD: sizes far beyond the file, out of range, or a gzip stream that
  // could not hold them (deflate packs at most 1032:1).
  const std::pair<const char*, const char*> nrrds[] = {
      {"sizes: 60000 60000 60000\nencoding: raw", "truncated"},
      {"sizes: 1e300 2 2\nencoding: raw", "1 to 65536"},
      {"sizes: 4 -1 4\nencoding: raw", "1 to 65536"},
      {"sizes: 600 600 600\nencoding: gzip", "truncated"},
  };
  for (const auto& [sizes, expect] : nrrds) {
    std::ofstream(dir + "/bad.nrrd", std::ios::binary) << "NRRD0004\ntype: float\ndimension: 3\n" << sizes << "\n\nabcdefgh";
    const std::string m = refusal([&] { read_volume(dir + "/bad.nrrd"); });
    EXPECT_NE(m.find(expect), std::string::npos) << sizes << ": " << m;
  }
  std::ofstream(dir + "/bad.vti") << "<VTKFile><ImageData WholeExtent=\"0 60000 0 60000 0 60000\" Spacing=\"1 1 1\">"
                                     "<DataArray type=\"Float32\" NumberOfComponents=\"1\"/><AppendedData encoding=\"raw\">_abcd";
  EXPECT_NE(refusal([&] { read_volume(dir + "/bad.vti"); }).find("truncated"), std::string::npos);
}

Volume small_volume(int channels) {
  Volume v;
  v.geometry = {{3, 4, 5}, 0.5};
  v.channels = channels;
  v.data.resize(std::size_t(60) * channels);
  for (std::size_t i = 0; i < v.data.size(); ++i) v.data[i] = float(i) * 0.25f;
  return v;
}

TEST(VolumeIO, NrrdAndFitsRoundTrip) {
  const std::string dir = test_dir();
  for (int ch : {1, 3})
    for (const char* ext : {".nrrd", ".fits"}) {
      const Volume v = small_volume(ch);
      const std::string p = dir + "/v" + std::to_string(ch) + ext;
      write_volume(p, v);
      const Volume back = read_volume(p);
      EXPECT_EQ(back.geometry.size, v.geometry.size);
      EXPECT_EQ(back.channels, ch);
      EXPECT_DOUBLE_EQ(back.geometry.voxel_size, 0.5);
      EXPECT_EQ(back.data, v.data);
    }
  // The NRRD header carries the contract's orientation: origin −(N−1)/2·h.
  std::ifstream in(dir + "/v1.nrrd");
  std::string text((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(text.find("space origin: (-0.5,-0.75,-1)"), std::string::npos);
  EXPECT_NE(text.find("sizes: 3 4 5"), std::string::npos);
  EXPECT_NE(text.find("space directions: (0.5,0,0) (0,0.5,0) (0,0,0.5)"), std::string::npos);
}

TEST(VolumeIO, EveryFormatRoundTrips) {
  // `convert` is read_volume then write_volume: each format must give the
  // samples back exactly (.rawvolume is scalar: one channel).
  const std::string dir = test_dir();
  std::vector<std::string> exts = {".nrrd", ".fits", ".vti", ".rawvolume"};
  if (openvdb_available()) exts.push_back(".vdb");
  for (int ch : {1, 3})
    for (const std::string& ext : exts) {
      if (ext == ".rawvolume" && ch == 3) continue;
      Volume v = small_volume(ch);
      for (float& x : v.data) x = std::abs(x) + 0.25f;  // a sparse VDB keeps non-zero voxels only
      const std::string p = dir + "/rt" + std::to_string(ch) + ext;
      write_volume(p, v);
      const Volume back = read_volume(p);
      EXPECT_EQ(back.geometry.size, v.geometry.size) << ext;
      EXPECT_EQ(back.channels, ch) << ext;
      EXPECT_NEAR(back.geometry.voxel_size, 0.5, 1e-12) << ext;
      EXPECT_EQ(back.data, v.data) << ext;
    }
}

TEST(VolumeIO, CompressedOutputsReadBackAndAreSmaller) {
  // --compress: NRRD as gzip is lossless and, on a mostly empty cube, far
  // smaller; OpenVDB with half floats reads back within half precision.
  const std::string dir = test_dir();
  Volume v;
  v.geometry = {{40, 40, 40}, 1.0};
  v.channels = 3;
  v.data.assign(std::size_t(40 * 40 * 40 * 3), 0.0f);
  for (int k = 15; k < 25; ++k)
    for (int j = 12; j < 28; ++j)
      for (int i = 10; i < 30; ++i)
        for (int c = 0; c < 3; ++c) v.data[((std::size_t(k) * 40 + j) * 40 + i) * 3 + c] = 0.1f * c + 0.01f * float(i + j + k);
  VolumeWriteOptions gz;
  gz.compress = true;
  write_volume(dir + "/raw.nrrd", v);
  write_volume(dir + "/gz.nrrd", v, gz);
  EXPECT_EQ(read_volume(dir + "/gz.nrrd").data, v.data);
  EXPECT_LT(std::filesystem::file_size(dir + "/gz.nrrd"), std::filesystem::file_size(dir + "/raw.nrrd") / 5);
  if (openvdb_available()) {
    write_volume(dir + "/full.vdb", v);
    write_volume(dir + "/half.vdb", v, gz);
    const Volume back = read_volume(dir + "/half.vdb");
    ASSERT_EQ(back.data.size(), v.data.size());
    for (std::size_t i = 0; i < v.data.size(); ++i) EXPECT_NEAR(back.data[i], v.data[i], 1e-3 * (1 + v.data[i]));
    EXPECT_LT(std::filesystem::file_size(dir + "/half.vdb"), std::filesystem::file_size(dir + "/full.vdb"));
  }
}

TEST(VolumeIO, RawvolumeIsOpenSpacesFormat) {
  // Raw little-endian float32, x fastest, and the Lua table OpenSpace's
  // RawVolumeMetadata reads: Dimensions, the domain of the cells (±N·h/2),
  // the value range, a time and the grid type.
  const std::string dir = test_dir();
  const Volume v = small_volume(1);
  write_volume(dir + "/os.rawvolume", v);
  std::ifstream raw(dir + "/os.rawvolume", std::ios::binary);
  std::vector<float> bytes(v.data.size());
  raw.read(reinterpret_cast<char*>(bytes.data()), std::streamsize(bytes.size() * 4));
  EXPECT_EQ(bytes, v.data);
  EXPECT_EQ(std::filesystem::file_size(dir + "/os.rawvolume"), v.data.size() * 4);
  std::ifstream d(dir + "/os.dictionary");
  std::string text((std::istreambuf_iterator<char>(d)), {});
  EXPECT_EQ(text.rfind("return {"), text.find("return {"));
  EXPECT_NE(text.find("Dimensions = { 3, 4, 5 }"), std::string::npos) << text;
  EXPECT_NE(text.find("LowerDomainBound = { -0.75, -1, -1.25 }"), std::string::npos) << text;
  EXPECT_NE(text.find("UpperDomainBound = { 0.75, 1, 1.25 }"), std::string::npos) << text;
  EXPECT_NE(text.find("GridType = \"Cartesian\""), std::string::npos);
  EXPECT_NE(text.find("Time = \"2000-01-01T12:00:00.000\""), std::string::npos);
  const auto [lo, hi] = std::minmax_element(v.data.begin(), v.data.end());
  EXPECT_NE(text.find(fmt::format("MinValue = {:.9g},", *lo)), std::string::npos) << text;
  EXPECT_NE(text.find(fmt::format("MaxValue = {:.9g},", *hi)), std::string::npos) << text;
  std::filesystem::remove(dir + "/os.dictionary");
  EXPECT_THROW(read_volume(dir + "/os.rawvolume"), InputError);
}

TEST(FitsWcs, CropAndResamplingMoveTheReferencePixel) {
  // Box [20, 20 + 2·80) × [180 − 2·80, 180) of a 200-row image, resampled by
  // 2: new pixel i's centre is old FITS X = 20.5 + (i − 0.5)·2, so CRPIX1 100
  // becomes (100 − 20.5)/2 + 0.5 = 40.25; rows count from the box's bottom
  // edge, old Y = 200 − 180 + 0.5 = 20.5, so CRPIX2 50 becomes 15.25. Pixel
  // steps double; other cards are kept.
  const std::vector<std::string> cards = {"CRPIX1  =                100.0 / ref", "CRPIX2  =                 50.0",
                                          "CDELT1  =               -0.001", "CD1_2   =               0.0002",
                                          "CTYPE1  = 'RA---TAN'"};
  const auto out = resample_wcs_cards(cards, 20, 180, 2.0, 200);
  ASSERT_EQ(out.size(), cards.size());
  auto value = [](const std::string& c) { return std::stod(c.substr(c.find('=') + 1)); };
  EXPECT_DOUBLE_EQ(value(out[0]), 40.25);
  EXPECT_DOUBLE_EQ(value(out[1]), 15.25);
  EXPECT_DOUBLE_EQ(value(out[2]), -0.002);
  EXPECT_DOUBLE_EQ(value(out[3]), 0.0004);
  EXPECT_EQ(out[4], cards[4]);
  EXPECT_EQ(out[0].substr(0, 10), "CRPIX1  = ");
}

TEST(VolumeIO, NrrdKeysRoundTrip) {
  const std::string dir = test_dir();
  Volume v;
  v.geometry = {{3, 2, 2}, 1.0};
  v.data.assign(12, 1.5f);
  v.keys = {{"nebula3d_input_box", "-4 7 120 131"}, {"nebula3d_axis_angle", "30.000"}};
  write_volume(dir + "/k.nrrd", v);
  const Volume back = read_volume(dir + "/k.nrrd");
  EXPECT_EQ(back.key("nebula3d_input_box"), "-4 7 120 131");
  EXPECT_EQ(back.key("nebula3d_axis_angle"), "30.000");
  EXPECT_EQ(back.key("absent"), "");
  EXPECT_EQ(back.data, v.data);
}

TEST(VolumeIO, VtiHeaderAndAtomicWrites) {
  const std::string dir = test_dir();
  const Volume v = small_volume(1);
  write_volume(dir + "/v.vti", v);
  std::ifstream in(dir + "/v.vti");
  std::string text((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(text.find("WholeExtent=\"0 2 0 3 0 4\""), std::string::npos);
  EXPECT_NE(text.find("Origin=\"-0.5 -0.75 -1\""), std::string::npos);
  // A failing write keeps the old file and leaves no temporary.
  const std::string p = dir + "/keep.nrrd";
  write_volume(p, v);
  const auto size_before = std::filesystem::file_size(p);
  Volume bad = v;
  bad.data.resize(3);
  EXPECT_THROW(write_volume(p, bad), InputError);
  EXPECT_EQ(std::filesystem::file_size(p), size_before);
  EXPECT_THROW(write_volume(dir + "/nodir/x.nrrd", v), InputError);
  EXPECT_THROW(write_volume(dir + "/x.obj", v), InputError);
  for (const auto& e : std::filesystem::directory_iterator(dir))
    EXPECT_EQ(e.path().string().find(".tmp-"), std::string::npos) << e.path();
  if (openvdb_available()) {
    write_volume(dir + "/v.vdb", small_volume(3));
    EXPECT_GT(std::filesystem::file_size(dir + "/v.vdb"), 100u);
  }
}

// A .vdb whose root tile sits at INT_MAX (fuzzing, 2026-12-20): OpenVDB's
// bounding box would overflow an int; the origin check refuses it first.
TEST(VolumeIO, VdbWithATileAtIntMaxIsOneLine) {
  if (!openvdb_available()) GTEST_SKIP() << "built without OpenVDB";
  const std::string dir = test_dir();
  std::filesystem::copy_file(std::string(NEB_SOURCE_DIR) + "/tests/fuzz/regressions/vdb/vdb-overflow-377caae7f83c",
                             dir + "/far.vdb", std::filesystem::copy_options::overwrite_existing);
  try {
    read_volume(dir + "/far.vdb");
    ADD_FAILURE() << "a grid reaching INT_MAX was read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("beyond ±2^30"), std::string::npos) << e.what();
  }
}

// A .vdb that makes OpenVDB 10 overflow a heap buffer (an upstream fault,
// tests/fuzz/upstream/README.md) is read in a child process (vdb.h): this
// process gets one InputError line and goes on (in one process the heap is
// corrupt and the Release build aborts, exit 134). The file the child
// streams back equals the one read here.
TEST(VolumeIO, VdbThatCrashesOpenVdbIsOneLine) {
  if (!openvdb_available()) GTEST_SKIP() << "built without OpenVDB";
  const std::string bad = std::string(NEB_SOURCE_DIR) + "/tests/fuzz/upstream/vdb/vdb-crash-d1e8a9f726ea844a4d6bb1626b70c5f5aca19133";
  const std::string dir = test_dir();
  // (Under ASan the child's report ends it with exit 1, not a signal: "OpenVDB's
  // reader stopped without an answer".) A truncated file that once kept OpenVDB
  // looping over tile counts read past its end for a minute now stops at the
  // first read past the end (vdb.cpp: open_vdb), well inside the wait.
  const std::string hang = std::string(NEB_SOURCE_DIR) + "/tests/fuzz/upstream/vdb/vdb-hang-e406b8c3fc7d";
  for (const auto& [file, says] : {std::pair{bad, "OpenVDB's reader"}, std::pair{hang, "ends early"}}) {
    std::filesystem::copy_file(file, dir + "/bad.vdb", std::filesystem::copy_options::overwrite_existing);
    try {
      read_volume(dir + "/bad.vdb");
      ADD_FAILURE() << "a corrupt file was read: " << file;
    } catch (const InputError& e) {
      const std::string line = e.what();
      EXPECT_NE(line.find("OpenVDB"), std::string::npos) << line;
      EXPECT_NE(line.find(says), std::string::npos) << line;
      EXPECT_EQ(line.find('\n'), std::string::npos) << line;
    }
  }
  // A reader that never answers (here a FIFO that nobody writes, so that the
  // child blocks in open) is given up after the wait (30 s; here 1 s).
  const std::string fifo = dir + "/silent.vdb";
  std::filesystem::remove(fifo);
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  setenv("NEB_TEST_VDB_SECONDS", "1", 1);
  try {
    read_volume(fifo);
    ADD_FAILURE() << "a FIFO nobody writes was read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("did not finish in 1 s"), std::string::npos) << e.what();
  }
  std::filesystem::remove(fifo);
  unsetenv("NEB_TEST_VDB_SECONDS");
  for (int ch : {1, 3}) {
    Volume v = small_volume(ch);
    for (float& x : v.data) x = std::abs(x) + 0.25f;
    v.keys.emplace_back("nebula3d_note", std::string(5000, 'k'));
    write_volume(dir + "/child.vdb", v);
    const Volume child = read_volume(dir + "/child.vdb"), here = read_vdb_in_process(dir + "/child.vdb");
    EXPECT_EQ(child.data, here.data);
    EXPECT_EQ(child.data.size(), v.data.size());
    EXPECT_EQ(child.keys, here.keys);
    EXPECT_EQ(child.geometry.size, v.geometry.size);
    EXPECT_EQ(child.geometry.voxel_size, here.geometry.voxel_size);
  }
  EXPECT_THROW(read_volume(dir + "/none.vdb"), InputError);
}

TEST(ViewsFile, RoundTripAndRejectsBadViews) {
  const std::string dir = test_dir();
  ViewSet s;
  s.volume = {{8, 6, 4}, 1.5};
  View v = earth_view(8, 6, 1.5);
  v.image = "p0.fits";
  v.constraint = true;
  s.views.push_back(v);
  View w = v;
  w.direction = normalized({1, 0, -1});
  w.up = {0, 1, 0};
  w.offset = {0.5, 0, 0.5};
  w.constraint = false;
  s.views.push_back(w);
  s.support_radius = 3.25;
  s.emission_radius = 2.5;
  s.constraint_power = 2;
  s.constraint_fine_sigma = 1.5;
  PointSource ps;
  ps.centre = {0.5, -1.25, 0};
  ps.spacing = 0.5;
  ps.profile = {{3, 2, 1, 0}, {1.5, 1, 0.5, 0}};
  ps.x0 = 2;
  ps.y0 = 1;
  ps.size = 2;
  ps.columns = {{1, 2, 3, 4}, {0.5, 1, 1.5, 2}};
  s.point_sources = {ps};
  s.support_outline = {{0.6, 0.8, 0}, 0.5, {1, 2.5, 3}};
  s.schedule = {true, 6, 2, 3, 64, 0, true, 0.25, 4.0, 37.5, "axial", 0.125, {1, 2, 3}, {0, 0, 1}};
  s.solve_start = "start64.nrrd";
  s.pixel_weights = "weights.fits";
  write_views_file(dir + "/views.json", s);
  const ViewSet back = read_views_file(dir + "/views.json");
  ASSERT_EQ(back.views.size(), 2u);
  EXPECT_EQ(back.constraint_power, 2);
  EXPECT_EQ(back.constraint_fine_sigma, 1.5);
  ASSERT_EQ(back.point_sources.size(), 1u);
  EXPECT_EQ(back.point_sources[0].centre.y, -1.25);
  EXPECT_EQ(back.point_sources[0].spacing, 0.5);
  EXPECT_EQ(back.point_sources[0].profile, ps.profile);
  EXPECT_EQ(back.point_sources[0].x0, 2);
  EXPECT_EQ(back.point_sources[0].size, 2);
  EXPECT_EQ(back.point_sources[0].columns, ps.columns);
  EXPECT_EQ(back.support_radius, 3.25);
  EXPECT_NEAR(back.support_outline.axis.y, 0.8, 1e-12);
  EXPECT_EQ(back.support_outline.step, 0.5);
  EXPECT_EQ(back.support_outline.radius, s.support_outline.radius);
  EXPECT_EQ(back.emission_radius, 2.5);
  EXPECT_TRUE(back.schedule.present);
  EXPECT_EQ(back.schedule.iterations, 6);
  EXPECT_EQ(back.schedule.levels, 2);
  EXPECT_EQ(back.schedule.coarse_iterations, 3);
  EXPECT_EQ(back.schedule.solve_size, 64);
  EXPECT_EQ(back.schedule.final_inner, 0);
  EXPECT_TRUE(back.schedule.probe_power);
  EXPECT_EQ(back.schedule.depth_tilt, 0.25);
  EXPECT_EQ(back.schedule.streak_guard, 4.0);
  EXPECT_EQ(back.schedule.guard_radius, 37.5);
  EXPECT_EQ(back.schedule.tau_kind, "axial");
  EXPECT_EQ(back.schedule.tau_value, 0.125);
  EXPECT_EQ(back.schedule.tau_centre.z, 3);
  EXPECT_EQ(back.schedule.tau_axis.z, 1);
  EXPECT_EQ(back.solve_start, "start64.nrrd");
  EXPECT_EQ(back.pixel_weights, "weights.fits");
  ViewSet plain;
  plain.volume = s.volume;
  plain.views = s.views;
  write_views_file(dir + "/plain.json", plain);
  EXPECT_FALSE(read_views_file(dir + "/plain.json").schedule.present);
  EXPECT_EQ(back.volume.size, s.volume.size);
  EXPECT_TRUE(back.views[0].constraint);
  EXPECT_NEAR(back.views[1].direction.x, w.direction.x, 1e-12);
  EXPECT_NEAR(back.views[1].offset.z, 0.5, 1e-12);
  auto bad = [&](const std::string& json) {
    std::ofstream(dir + "/bad.json") << json;
    try {
      read_views_file(dir + "/bad.json");
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  const std::string vol = R"("volume": {"size": [4,4,4]})";
  EXPECT_NE(bad("{" + vol + R"(, "views": [{"image": "a.fits", "up": [0,1,0]}]})").find("direction"), std::string::npos);
  EXPECT_NE(bad("{" + vol + R"(, "views": [{"image": "a.fits", "direction": [0,0,0], "up": [0,1,0]}]})").find("zero"),
            std::string::npos);
  EXPECT_NE(bad("{" + vol + R"(, "views": [{"image": "a.fits", "direction": [0,1,0], "up": [0,2,0]}]})").find("parallel"),
            std::string::npos);
  // Sizes that are no int (found by fuzzing: nlohmann's get<int>() of 8.9e38 is undefined).
  const std::string view = R"("image": "a.fits", "direction": [0,0,-1], "up": [0,1,0])";
  EXPECT_NE(bad("{" + vol + R"(, "views": [{)" + view + R"(, "height": 888888888888888888888888888888888888816}]})")
                .find("'height' must be a whole number"),
            std::string::npos);
  EXPECT_NE(bad("{" + vol + R"(, "views": [{)" + view + R"(, "width": 2.5}]})").find("'width' must be a whole number"),
            std::string::npos);
  EXPECT_NE(bad(R"({"volume": {"size": [4, 1e12, 4]}, "views": [{)" + view + "}]}").find("whole numbers"),
            std::string::npos);
  for (const char* power : {"3", "0", "1.5", "4294967298"})
    EXPECT_NE(bad("{" + vol + R"(, "constraint_power": )" + power + ", \"views\": [{" + view + "}]}")
                  .find("'constraint_power' must be a whole number from 1 to 2"),
              std::string::npos)
        << power;
  for (const char* sigma : {"-1", "65", "\"wide\"", "true"})
    EXPECT_NE(bad("{" + vol + R"(, "constraint_fine_sigma": )" + sigma + ", \"views\": [{" + view + "}]}")
                  .find("'constraint_fine_sigma' must be a number from 0 to 64"),
              std::string::npos)
        << sigma;
  const std::string source = R"("centre": [0,0,0], "spacing": 0.5, "profile": [[1, 0]])";
  for (const std::string& points :
       std::vector<std::string>{std::string("{}"), R"([{"centre": [0,0,0], "spacing": -1, "profile": [[1, 0]]}])", R"([{"centre": [0,0,0], "spacing": 1, "profile": [[-1]]}])",
        "[{" + source + R"(, "columns": {"x0": 0, "y0": 0, "size": 2, "sums": [[1, 2, 3]]}}])"})
    EXPECT_NE(bad("{" + vol + R"(, "point_sources": )" + points + ", \"views\": [{" + view + "}]}").find("point source"),
              std::string::npos)
        << points;
  for (const char* outline : {R"({"axis": [0,0,0], "step": 1, "radius": [1]})", R"({"axis": [1,0,0], "step": 0, "radius": [1]})",
                              R"({"axis": [1,0,0], "step": 1, "radius": [-1]})", R"({"axis": [1,0,0], "step": 1})"})
    EXPECT_NE(bad("{" + vol + R"(, "support_outline": )" + outline + ", \"views\": [{" + view + "}]}").find("support outline"),
              std::string::npos)
        << outline;
  for (const char* schedule : {R"([6])", R"({"iterations": -1})", R"({"solve_size": 2.5})", R"({"levels": 0})",
                               R"({"probe_power": 1})", R"({"tau": {"kind": "cubic", "value": 1}})",
                               R"({"tau": {"kind": "axial", "value": 1, "axis": [0,0,0]}})",
                               R"({"tau": {"kind": "radial", "value": -1}})"})
    EXPECT_NE(bad("{" + vol + R"(, "schedule": )" + schedule + ", \"views\": [{" + view + "}]}").find("schedule"),
              std::string::npos)
        << schedule;
  EXPECT_NE(bad("{" + vol + R"(, "solve_start": 3, "views": [{)" + view + "}]}").find("solve_start"), std::string::npos);
  EXPECT_NE(bad(R"({"views": []})").find("volume"), std::string::npos);
  EXPECT_NE(bad("{" + vol + R"(, "views": []})").find("empty"), std::string::npos);
  EXPECT_NE(bad("{ not json").find("JSON"), std::string::npos);
  EXPECT_NE(bad("{" + vol + R"(, "emission_radius": -1, "views": [{"image": "a.fits", "direction": [0,0,1], "up": [0,1,0]}]})")
                .find("emission_radius"),
            std::string::npos);
  EXPECT_NE(bad("{" + vol + R"(, "views": [{"direction": [0,0,1], "up": [0,1,0]}]})").find("image"), std::string::npos);
}

}  // namespace
}  // namespace neb
