#include "nebula3d/io/rawvolume.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include <fmt/core.h>

#include "nebula3d/core/error.h"
#include "nebula3d/io/atomic_file.h"
#include "nebula3d/io/volume_io.h"

namespace neb {

static_assert(std::endian::native == std::endian::little, "the .rawvolume writer assumes a little-endian host");

std::string rawvolume_dictionary_path(const std::string& path) {
  return std::filesystem::path(path).replace_extension(".dictionary").string();
}

void write_rawvolume(const std::string& path, const Volume& v, const std::string& time) {
  const std::size_t n = std::size_t(v.geometry.voxel_count());
  std::vector<float> values(n);
  for (std::size_t i = 0; i < n; ++i)
    values[i] = v.channels == 1 ? v.data[i]
                                : 0.2126f * v.data[3 * i] + 0.7152f * v.data[3 * i + 1] + 0.0722f * v.data[3 * i + 2];
  float lo = 0, hi = 0;
  if (n) {
    const auto [a, b] = std::minmax_element(values.begin(), values.end());
    lo = *a;
    hi = *b;
  }
  if (hi <= lo) hi = lo + 1;  // OpenSpace divides by MaxValue − MinValue
  const auto& s = v.geometry.size;
  const double h = v.geometry.voxel_size;
  const std::string dict = fmt::format(
      "-- OpenSpace RenderableTimeVaryingVolume timestep, written by nebula3d{}\n"
      "return {{\n"
      "  Dimensions = {{ {}, {}, {} }},\n"
      "  LowerDomainBound = {{ {:.17g}, {:.17g}, {:.17g} }},\n"
      "  UpperDomainBound = {{ {:.17g}, {:.17g}, {:.17g} }},\n"
      "  MinValue = {:.9g},\n"
      "  MaxValue = {:.9g},\n"
      "  Time = \"{}\",\n"
      "  GridType = \"Cartesian\"\n"
      "}}\n",
      v.channels == 1 ? "" : " (the luminance of a colour volume)", s.x, s.y, s.z, -0.5 * s.x * h, -0.5 * s.y * h,
      -0.5 * s.z * h, 0.5 * s.x * h, 0.5 * s.y * h, 0.5 * s.z * h, lo, hi, time);
  write_file_atomically(path, values.data(), values.size() * sizeof(float));
  write_file_atomically(rawvolume_dictionary_path(path), dict.data(), dict.size());
}

namespace {
// The pattern of `Key = { a, b, c }` or `Key = a` (compiled once per key:
// std::regex construction dominates a small dictionary's reading).
std::regex lua_pattern(const std::string& key) { return std::regex(key + R"(\s*=\s*(\{[^}]*\}|[-+0-9.eE]+))"); }

// The numbers of `key`'s value in the dictionary's text.
std::vector<double> lua_numbers(const std::string& text, const std::regex& re, const std::string& key,
                                std::size_t count, const std::string& file) {
  std::smatch m;
  require(std::regex_search(text, m, re), "'" + file + "' has no " + key);
  std::string body = m[1].str();
  std::replace_if(body.begin(), body.end(), [](char c) { return c == '{' || c == '}' || c == ','; }, ' ');
  std::istringstream in(body);
  std::vector<double> out;
  for (double x; in >> x;) out.push_back(x);
  require(out.size() == count, "'" + file + "': " + key + " must have " + std::to_string(count) + " numbers");
  return out;
}
}  // namespace

Volume read_rawvolume(const std::string& path) {
  const std::string dict_path = rawvolume_dictionary_path(path);
  std::ifstream d(dict_path);
  require(bool(d), "cannot read '" + path + "': its dictionary '" + dict_path + "' is missing");
  std::stringstream text;
  text << d.rdbuf();
  const std::string t = text.str();
  static const std::regex dims_re = lua_pattern("Dimensions"), lo_re = lua_pattern("LowerDomainBound"),
                          hi_re = lua_pattern("UpperDomainBound");
  const auto dims = lua_numbers(t, dims_re, "Dimensions", 3, dict_path);
  const auto lo = lua_numbers(t, lo_re, "LowerDomainBound", 3, dict_path);
  const auto hi = lua_numbers(t, hi_re, "UpperDomainBound", 3, dict_path);
  Volume v;
  for (int a = 0; a < 3; ++a)
    require(dims[a] >= 1 && dims[a] <= 65536 && dims[a] == std::floor(dims[a]),
            "'" + dict_path + "': Dimensions must be positive integers");
  v.geometry.size = {int(dims[0]), int(dims[1]), int(dims[2])};
  v.geometry.voxel_size = (hi[0] - lo[0]) / dims[0];
  for (int a = 0; a < 3; ++a)
    require(std::abs((hi[a] - lo[a]) / dims[a] - v.geometry.voxel_size) <= 1e-6 * v.geometry.voxel_size &&
                v.geometry.voxel_size > 0,
            "'" + dict_path + "': nebula3d reads cubic voxels only (equal (Upper − Lower) / Dimensions on each axis)");
  const std::size_t n = std::size_t(v.geometry.voxel_count());
  std::error_code ec;
  require(std::filesystem::file_size(path, ec) == n * sizeof(float),
          "'" + path + "' does not hold " + std::to_string(n) + " float32 samples (the size its dictionary gives)");
  v.data.resize(n);
  std::ifstream in(path, std::ios::binary);
  in.read(reinterpret_cast<char*>(v.data.data()), std::streamsize(n * sizeof(float)));
  require(bool(in), "cannot read '" + path + "'");
  return v;
}

}  // namespace neb
