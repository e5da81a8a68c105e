#include "nebula3d/io/volume_io.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <fitsio.h>
#include <zlib.h>

#include "nebula3d/core/error.h"
#include "nebula3d/core/memory.h"
#include "nebula3d/io/atomic_file.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/rawvolume.h"
#include "nebula3d/io/vdb.h"

namespace neb {

namespace {

std::string fmt_double(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

}  // namespace

std::string nrrd_header(const Volume& v, bool gzip) {
  const VolumeGeometry& g = v.geometry;
  const Vec3 origin = g.voxel_position(0, 0, 0);
  const std::string h = fmt_double(g.voxel_size);
  std::ostringstream hdr;
  hdr << "NRRD0004\n# written by nebula3d\ntype: float\n";
  if (v.channels == 1) {
    hdr << "dimension: 3\nsizes: " << g.size.x << " " << g.size.y << " " << g.size.z << "\n";
    hdr << "space dimension: 3\nspace directions: (" << h << ",0,0) (0," << h << ",0) (0,0," << h << ")\n";
    hdr << "kinds: domain domain domain\n";
  } else {
    hdr << "dimension: 4\nsizes: " << v.channels << " " << g.size.x << " " << g.size.y << " " << g.size.z << "\n";
    hdr << "space dimension: 3\nspace directions: none (" << h << ",0,0) (0," << h << ",0) (0,0," << h << ")\n";
    hdr << "kinds: " << (v.channels == 3 ? "RGB-color" : "vector") << " domain domain domain\n";
  }
  hdr << "space origin: (" << fmt_double(origin.x) << "," << fmt_double(origin.y) << "," << fmt_double(origin.z)
      << ")\nendian: little\nencoding: " << (gzip ? "gzip" : "raw") << "\n";
  for (const auto& [k, value] : v.keys) hdr << k << ":=" << value << "\n";
  hdr << "\n";
  return hdr.str();
}

namespace {

// The floats as one gzip stream (zlib level 1: a framed nebula is mostly
// zeros, which the fastest level already packs tightly).
void write_gzip(std::ofstream& out, const float* data, std::size_t count, const std::string& path) {
  z_stream z{};
  require(deflateInit2(&z, 1, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) == Z_OK, "cannot start gzip for '" + path + "'");
  std::vector<unsigned char> buf(std::size_t(1) << 20);
  const auto* in = reinterpret_cast<const unsigned char*>(data);
  std::size_t left = count * sizeof(float);
  int rc = Z_OK;
  do {
    const std::size_t take = std::min<std::size_t>(left, std::size_t(1) << 30);
    z.next_in = const_cast<unsigned char*>(in);
    z.avail_in = unsigned(take);
    in += take;
    left -= take;
    const int flush = left == 0 ? Z_FINISH : Z_NO_FLUSH;
    do {
      z.next_out = buf.data();
      z.avail_out = unsigned(buf.size());
      rc = deflate(&z, flush);
      out.write(reinterpret_cast<const char*>(buf.data()), std::streamsize(buf.size() - z.avail_out));
    } while (z.avail_out == 0);
  } while (left > 0);
  deflateEnd(&z);
  require(rc == Z_STREAM_END, "gzip failed for '" + path + "'");
}

void write_nrrd(const std::string& path, const Volume& v, bool gzip) {
  const std::string head = nrrd_header(v, gzip);
  write_atomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    require(bool(out), "cannot write '" + path + "'");
    out.write(head.data(), std::streamsize(head.size()));
    static_assert(std::endian::native == std::endian::little, "big-endian hosts need byte swapping here");
    if (gzip)
      write_gzip(out, v.data.data(), v.data.size(), path);
    else
      out.write(reinterpret_cast<const char*>(v.data.data()), std::streamsize(v.data.size() * sizeof(float)));
    out.close();
    require(bool(out), "cannot write '" + path + "' (disk full?)");
  });
}

// A volume's side from a header: a whole number in [1, 2^16] (so that sides
// multiply without overflow), else a one-line refusal.
int checked_side(double value, const std::string& path) {
  require(std::isfinite(value) && value >= 1 && value <= 65536 && value == std::floor(value),
          "'" + path + "': volume sizes must be whole numbers from 1 to 65536");
  return int(value);
}

// The voxel edge from a header: finite and positive.
double checked_spacing(double value, const std::string& path) {
  require(std::isfinite(value) && value > 0, "'" + path + "': the voxel spacing must be a positive number");
  return value;
}

std::vector<double> parse_vector(const std::string& s) {
  std::vector<double> out;
  std::string t = s;
  for (char& c : t)
    if (c == '(' || c == ')' || c == ',') c = ' ';
  std::istringstream in(t);
  double x;
  while (in >> x) out.push_back(x);
  return out;
}

Volume read_nrrd(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  require(bool(in), "cannot open volume '" + path + "'");
  std::string line;
  std::getline(in, line);
  require(line.rfind("NRRD", 0) == 0, "'" + path + "' is not a NRRD file");
  std::string type = "float", encoding = "raw", endian = "little", dirs;
  int dimension = 0;
  std::vector<int> sizes;
  std::vector<double> origin;
  std::vector<std::pair<std::string, std::string>> keys;
  while (std::getline(in, line) && !line.empty() && line != "\r") {
    if (line[0] == '#') continue;
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::string key = line.substr(0, colon), value = line.substr(colon + 1);
    const bool key_value = !value.empty() && value[0] == '=';  // key:=value
    if (key_value) value.erase(0, 1);
    while (!value.empty() && (value[0] == ' ')) value.erase(0, 1);
    while (!value.empty() && (value.back() == '\r' || value.back() == ' ')) value.pop_back();
    if (key_value) {
      keys.emplace_back(key, value);
      continue;
    }
    if (key == "type") type = value;
    else if (key == "dimension") dimension = std::atoi(value.c_str());
    else if (key == "sizes") for (double d : parse_vector(value)) sizes.push_back(checked_side(d, path));
    else if (key == "encoding") encoding = value;
    else if (key == "endian") endian = value;
    else if (key == "space directions") dirs = value;
    else if (key == "space origin") origin = parse_vector(value);
    else if (key == "data file" || key == "datafile") fail("'" + path + "': detached NRRD data files are not supported");
  }
  require(bool(in), "'" + path + "': the NRRD header does not end (no blank line before the data)");
  require(dimension == 3 || dimension == 4, "'" + path + "': NRRD dimension must be 3 or 4");
  require(int(sizes.size()) == dimension, "'" + path + "': 'sizes' does not match 'dimension'");
  Volume v;
  v.keys = keys;
  v.channels = dimension == 4 ? sizes[0] : 1;
  const int off = dimension == 4 ? 1 : 0;
  v.geometry.size = {sizes[off], sizes[off + 1], sizes[off + 2]};
  v.geometry.voxel_size = 1.0;
  if (!dirs.empty()) {
    std::string d = dirs;
    if (auto p = d.find("none"); p != std::string::npos) d.erase(p, 4);
    auto nums = parse_vector(d);
    if (nums.size() >= 1) v.geometry.voxel_size = checked_spacing(std::abs(nums[0]), path);
  }
  std::size_t elem = 0;
  if (type == "float") elem = 4;
  else if (type == "double") elem = 8;
  else if (type == "uchar" || type == "unsigned char" || type == "uint8" || type == "uint8_t") elem = 1;
  else if (type == "ushort" || type == "unsigned short" || type == "uint16" || type == "uint16_t") elem = 2;
  else if (type == "short" || type == "int16" || type == "int16_t") elem = 2;
  else fail("'" + path + "': unsupported NRRD type '" + type + "'");
  require(double(v.geometry.voxel_count()) * v.channels * elem < 0x1p62, "'" + path + "': the volume is impossibly large");
  const std::size_t count = std::size_t(v.geometry.voxel_count()) * v.channels;
  // The data's size is bounded by what the file holds before it is allocated:
  // raw bytes one to one, gzip by deflate's largest ratio (1032:1).
  const auto here = in.tellg();
  in.seekg(0, std::ios::end);
  const std::uint64_t stored = std::uint64_t(in.tellg() - here);
  in.seekg(here);
  const bool packed = encoding == "gzip" || encoding == "gz";
  require(std::uint64_t(count) * elem <= (packed ? 1032 * stored + 64 : stored), "'" + path + "' is truncated");
  std::vector<unsigned char> raw(checked_bytes(count, elem, "reading '" + path + "'"));
  if (encoding == "raw") {
    in.read(reinterpret_cast<char*>(raw.data()), std::streamsize(raw.size()));
    require(std::size_t(in.gcount()) == raw.size(), "'" + path + "' is truncated");
  } else if (packed) {
    std::vector<char> rest((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    z_stream z{};
    inflateInit2(&z, 15 + 32);
    z.next_in = reinterpret_cast<Bytef*>(rest.data());
    z.avail_in = uInt(rest.size());
    z.next_out = raw.data();
    z.avail_out = uInt(raw.size());
    const int rc = inflate(&z, Z_FINISH);
    inflateEnd(&z);
    require((rc == Z_STREAM_END || rc == Z_OK) && z.avail_out == 0, "'" + path + "' has corrupt or truncated gzip data");
  } else {
    fail("'" + path + "': unsupported NRRD encoding '" + encoding + "'");
  }
  const bool swap = elem > 1 && endian == "big";
  if (swap)
    for (std::size_t i = 0; i < count; ++i) std::reverse(raw.begin() + i * elem, raw.begin() + (i + 1) * elem);
  v.data.resize(count);
  for (std::size_t i = 0; i < count; ++i) {
    const unsigned char* p = raw.data() + i * elem;
    float x = 0;
    if (type == "float") std::memcpy(&x, p, 4);
    else if (type == "double") { double d; std::memcpy(&d, p, 8); x = float(d); }
    else if (elem == 1) x = float(p[0]);
    else if (type.find('u') == 0) { uint16_t q; std::memcpy(&q, p, 2); x = q; }
    else { int16_t q; std::memcpy(&q, p, 2); x = q; }
    v.data[i] = x;
  }
  return v;
}

// ---- FITS cube (NAXIS1 = x, NAXIS2 = y, NAXIS3 = z, NAXIS4 = channel) ----
void write_fits_cube(const std::string& path, const Volume& v, const VolumeWriteOptions& options) {
  write_atomically(path, [&](const std::string& tmp) {
    fitsfile* f = nullptr;
    int status = 0;
    const std::string name = "!" + tmp;
    fits_create_file(&f, name.c_str(), &status);
    const auto& s = v.geometry.size;
    long naxes[4] = {s.x, s.y, s.z, v.channels};
    fits_create_img(f, FLOAT_IMG, v.channels > 1 ? 4 : 3, naxes, &status);
    for (const std::string& card : options.fits_cards) fits_write_record(f, card.c_str(), &status);
    double h = v.geometry.voxel_size;
    fits_write_key(f, TDOUBLE, "VOXSIZE", &h, "voxel edge in world units", &status);
    for (const auto& [k, value] : v.keys) {
      std::string name = k;
      for (char& c : name) c = char(std::toupper(static_cast<unsigned char>(c)));
      fits_write_key_longstr(f, name.c_str(), value.c_str(), nullptr, &status);
    }
    for (int a = 0; a < 3; ++a) {
      // Linear world coordinate of the z axis (x and y keep the input's WCS).
      if (a < 2 && !options.fits_cards.empty()) continue;
      const std::string n = std::to_string(a + 1);
      double crpix = (s[a] + 1) * 0.5, crval = 0.0;
      fits_write_key(f, TDOUBLE, ("CRPIX" + n).c_str(), &crpix, "centre of the volume", &status);
      fits_write_key(f, TDOUBLE, ("CRVAL" + n).c_str(), &crval, nullptr, &status);
      fits_write_key(f, TDOUBLE, ("CDELT" + n).c_str(), &h, nullptr, &status);
    }
    std::vector<float> planes(v.data.size());
    const std::size_t n = std::size_t(v.geometry.voxel_count());
    for (int c = 0; c < v.channels; ++c)
      for (std::size_t i = 0; i < n; ++i) planes[c * n + i] = v.data[i * v.channels + c];
    long first[4] = {1, 1, 1, 1};
    fits_write_pix(f, TFLOAT, first, LONGLONG(planes.size()), planes.data(), &status);
    fits_close_file(f, &status);
    require(status == 0, "cannot write FITS cube '" + path + "'");
  });
}

Volume read_fits_cube(const std::string& path) {
  fitsfile* f = nullptr;
  int status = 0;
  fits_open_image(&f, path.c_str(), READONLY, &status);
  require(status == 0, "'" + path + "' is not a readable FITS file");
  int naxis = 0;
  long naxes[4] = {1, 1, 1, 1};
  fits_get_img_dim(f, &naxis, &status);
  fits_get_img_size(f, 4, naxes, &status);
  Volume v;
  if (status || naxis < 3) {
    fits_close_file(f, &status);
    fail("'" + path + "' holds no 3D cube");
  }
  double h = 1.0;
  int ks = 0;
  fits_read_key(f, TDOUBLE, "VOXSIZE", &h, nullptr, &ks);
  std::vector<float> planes;
  try {
    v.geometry.size = {checked_side(naxes[0], path), checked_side(naxes[1], path), checked_side(naxes[2], path)};
    v.channels = naxis >= 4 ? checked_side(naxes[3], path) : 1;
    v.geometry.voxel_size = ks ? 1.0 : checked_spacing(h, path);
    require(double(v.geometry.voxel_count()) * v.channels < 0x1p60, "'" + path + "': the cube is impossibly large");
    planes.resize(checked_bytes(std::uint64_t(v.geometry.voxel_count()) * v.channels, 2 * sizeof(float),
                                "reading '" + path + "'") / (2 * sizeof(float)));
  } catch (const InputError&) {
    status = 0;
    fits_close_file(f, &status);
    throw;
  }
  const std::size_t n = std::size_t(v.geometry.voxel_count());
  long first[4] = {1, 1, 1, 1};
  float nullval = 0;
  int anynull = 0;
  fits_read_pix(f, TFLOAT, first, LONGLONG(planes.size()), &nullval, planes.data(), &anynull, &status);
  const int rs = status;
  status = 0;
  fits_close_file(f, &status);
  require(rs == 0, "'" + path + "' is a corrupt or truncated FITS file");
  v.data.resize(planes.size());
  for (int c = 0; c < v.channels; ++c)
    for (std::size_t i = 0; i < n; ++i) v.data[i * v.channels + c] = planes[c * n + i];
  return v;
}

// ---- VTK XML image data, raw appended binary (ParaView) ----
void write_vti(const std::string& path, const Volume& v) {
  const auto& s = v.geometry.size;
  const Vec3 o = v.geometry.voxel_position(0, 0, 0);
  const std::string h = fmt_double(v.geometry.voxel_size);
  std::ostringstream x;
  x << "<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" "
       "header_type=\"UInt64\">\n";
  x << "  <ImageData WholeExtent=\"0 " << s.x - 1 << " 0 " << s.y - 1 << " 0 " << s.z - 1 << "\" Origin=\""
    << fmt_double(o.x) << " " << fmt_double(o.y) << " " << fmt_double(o.z) << "\" Spacing=\"" << h << " " << h << " "
    << h << "\">\n";
  x << "    <Piece Extent=\"0 " << s.x - 1 << " 0 " << s.y - 1 << " 0 " << s.z - 1 << "\">\n";
  x << "      <PointData Scalars=\"" << (v.channels == 1 ? "density" : "color") << "\">\n";
  x << "        <DataArray type=\"Float32\" Name=\"" << (v.channels == 1 ? "density" : "color")
    << "\" NumberOfComponents=\"" << v.channels << "\" format=\"appended\" offset=\"0\"/>\n";
  x << "      </PointData>\n    </Piece>\n  </ImageData>\n  <AppendedData encoding=\"raw\">\n   _";
  const std::string head = x.str();
  const std::string tail = "\n  </AppendedData>\n</VTKFile>\n";
  write_atomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    require(bool(out), "cannot write '" + path + "'");
    out.write(head.data(), std::streamsize(head.size()));
    const std::uint64_t bytes = v.data.size() * sizeof(float);
    out.write(reinterpret_cast<const char*>(&bytes), sizeof bytes);
    out.write(reinterpret_cast<const char*>(v.data.data()), std::streamsize(bytes));
    out.write(tail.data(), std::streamsize(tail.size()));
    out.close();
    require(bool(out), "cannot write '" + path + "' (disk full?)");
  });
}

// The ImageData files write_vti writes, and others like them: one Float32
// point-data array, raw appended (UInt32 or UInt64 block header), origin at
// the CONTRACT's voxel (0,0,0). Anything else gets a one-line refusal.
Volume read_vti(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  require(bool(in), "cannot read '" + path + "'");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::size_t mark = text.find("<AppendedData");
  require(mark != std::string::npos && text.find("encoding=\"raw\"", mark) != std::string::npos,
          "'" + path + "': only VTK ImageData with raw appended data is read (save it so from ParaView, or use NRRD)");
  auto attribute = [&](const std::string& name) {
    const std::size_t at = text.rfind(" " + name + "=\"", mark);
    require(at != std::string::npos, "'" + path + "' has no " + name);
    const std::size_t b = at + name.size() + 3;
    return text.substr(b, text.find('"', b) - b);
  };
  require(text.find("compressor=") == std::string::npos || text.find("compressor=") > mark,
          "'" + path + "': compressed VTK data is not read (save it uncompressed, or use NRRD)");
  require(attribute("type") == "Float32", "'" + path + "': the data array must be Float32");
  std::istringstream ext(attribute("WholeExtent")), sp(attribute("Spacing"));
  int e[6];
  double h[3];
  for (int& x : e) require(bool(ext >> x), "'" + path + "': malformed WholeExtent");
  for (double& x : h) require(bool(sp >> x), "'" + path + "': malformed Spacing");
  require(e[0] == 0 && e[2] == 0 && e[4] == 0, "'" + path + "': WholeExtent must start at 0");
  require(h[0] == h[1] && h[1] == h[2], "'" + path + "': nebula3d reads cubic voxels only");
  Volume v;
  v.geometry = {{checked_side(e[1] + 1.0, path), checked_side(e[3] + 1.0, path), checked_side(e[5] + 1.0, path)},
                checked_spacing(h[0], path)};
  v.channels = std::atoi(attribute("NumberOfComponents").c_str());
  require(v.channels == 1 || v.channels == 3, "'" + path + "': 1 or 3 components are read");
  const bool wide = text.find("header_type=\"UInt64\"") != std::string::npos;
  const std::size_t underscore = text.find('_', mark);
  require(underscore != std::string::npos, "'" + path + "' has no appended data");
  const std::size_t start = underscore + 1 + (wide ? 8 : 4);
  const std::size_t bytes = std::size_t(v.geometry.voxel_count()) * v.channels * sizeof(float);
  require(start <= text.size() && bytes <= text.size() - start, "'" + path + "' is truncated");
  v.data.resize(bytes / sizeof(float));
  std::memcpy(v.data.data(), text.data() + start, bytes);
  return v;
}

}  // namespace

void require_volume_extension(const std::string& path) {
  const std::string ext = lower_extension(path);
  require(ext == ".nrrd" || ext == ".vti" || ext == ".vdb" || ext == ".rawvolume" || is_fits_path(path),
          "unknown volume extension '" + ext + "' of '" + path + "' (use .nrrd, .fits, .vti, .vdb or .rawvolume)");
  require(ext != ".vdb" || openvdb_available(), "cannot write '" + path + "': this build has no OpenVDB");
}

void write_volume(const std::string& path, const Volume& v, const VolumeWriteOptions& options) {
  require(v.data.size() == std::size_t(v.geometry.voxel_count()) * v.channels, "volume data has the wrong size");
  const std::string ext = lower_extension(path);
  // The writers' working copies: FITS planes (the whole volume), OpenVDB's
  // density and sparse trees (up to twice the volume where it is dense),
  // .rawvolume's luminance; NRRD and VTK stream from the volume.
  const double copies = is_fits_path(path) ? 1.0 : ext == ".vdb" ? 2.0 : ext == ".rawvolume" ? 1.0 / v.channels : 0.0;
  require_memory(std::uint64_t(copies * double(v.data.size()) * sizeof(float)), "writing '" + path + "'");
  if (ext == ".nrrd") return write_nrrd(path, v, options.compress);
  if (is_fits_path(path)) return write_fits_cube(path, v, options);
  if (ext == ".vti") return write_vti(path, v);
  if (ext == ".vdb") return write_vdb(path, v, options.compress);
  if (ext == ".rawvolume") return write_rawvolume(path, v);
  fail("unknown volume extension '" + ext + "' of '" + path + "' (use .nrrd, .fits, .vti, .vdb or .rawvolume)");
}

Volume read_volume(const std::string& path) {
  std::error_code ec;
  require(std::filesystem::exists(path, ec), "volume file '" + path + "' does not exist");
  const std::string ext = lower_extension(path);
  if (ext == ".nrrd") return read_nrrd(path);
  if (is_fits_path(path)) return read_fits_cube(path);
  if (ext == ".vti") return read_vti(path);
  if (ext == ".vdb") return read_vdb(path);
  if (ext == ".rawvolume") return read_rawvolume(path);
  fail("cannot read volume '" + path + "': unknown extension '" + ext + "' (use .nrrd, .fits, .vti, .vdb or .rawvolume)");
}

std::string ensemble_std_path(const std::string& out) {
  const std::filesystem::path p(out);
  return (p.parent_path() / (p.stem().string() + "_std" + p.extension().string())).string();
}

}  // namespace neb
