#include "nebula3d/photo/recipe.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include <fmt/core.h>

#include "nebula3d/core/error.h"

namespace neb {

namespace {
const char* flag(bool b) { return b ? "1" : "0"; }
}  // namespace

std::vector<std::pair<std::string, std::string>> preparation_keys(const PhotoRecipe& s, const PreparedImage& p) {
  const CropBox& b = p.input_box;
  std::vector<std::pair<std::string, std::string>> keys = {{"nebula3d_input_box", fmt::format("{} {} {} {}", b.x0, b.y0, b.x1, b.y1)},
          {"nebula3d_symmetry", s.axial ? "axial" : "spherical"},
          {"nebula3d_axis_angle", fmt::format("{:.3f}", p.axis_angle)},
          // Exact (the shortest text that reads back the same double): a
          // replayed box is recentred on it, and a centre rounded to 0.01 px
          // across a half pixel moved NGC 6781's box by a pixel, so that
          // compare scored its Earth view against a shifted input (0.062
          // instead of 0.016; Jobs.ReplayedBoxIsTheRecordedOne).
          {"nebula3d_centre", fmt::format("{} {}", p.centre_x, p.centre_y)},
          {"nebula3d_nebula_radius", fmt::format("{:.2f}", p.nebula_radius)},
          {"nebula3d_background", flag(s.background)},
          {"nebula3d_keep_stars", flag(s.keep_stars)},
          {"nebula3d_linear", flag(s.linear)},
          {"nebula3d_channels", s.luma ? "luma" : "rgb"},
          {"nebula3d_source", s.source}};
  if (s.inclination_deg != 0) keys.emplace_back("nebula3d_inclination_deg", fmt::format("{:.3f}", s.inclination_deg));
  // Exact, so that compare masks the very pixels the reconstruction did.
  if (s.saturation > 0) keys.emplace_back("nebula3d_saturation", fmt::format("{}", s.saturation));
  if (!s.mask.empty()) keys.emplace_back("nebula3d_mask", mask_discs_text(s.mask));
  return keys;
}

Replay replay_preparation(const Volume& v, const std::string& name, int photo_width, int photo_height) {
  Replay r;
  r.prepare.size = v.geometry.size.x;
  r.prepare.crop = CropMode::box;
  if (const std::string b = v.key("nebula3d_input_box"); !b.empty()) {
    std::istringstream in(b);
    CropBox& box = r.prepare.box;
    require(bool(in >> box.x0 >> box.y0 >> box.x1 >> box.y1) && box.width() == box.height() && box.width() > 0,
            "'" + name + "': malformed nebula3d_input_box '" + b + "'");
  } else {
    r.prepare.box = square_box(0.5 * photo_width - 0.5, 0.5 * photo_height - 0.5,
                               0.5 * std::max(photo_width, photo_height));
  }
  const std::string centre = v.key("nebula3d_centre"), background = v.key("nebula3d_background");
  r.recorded = !background.empty();
  if (!r.recorded) return r;
  double cx = 0, cy = 0;
  std::istringstream c(centre);
  require(bool(c >> cx >> cy), "'" + name + "': malformed nebula3d_centre '" + centre + "'");
  r.prepare.centre = std::make_pair(cx, cy);
  r.prepare.axial = v.key("nebula3d_symmetry") != "spherical";
  r.prepare.axis_angle = std::atof(v.key("nebula3d_axis_angle").c_str());
  r.prepare.background = background == "1";
  r.prepare.keep_stars = v.key("nebula3d_keep_stars") == "1";
  r.linear = v.key("nebula3d_linear") == "1";
  r.luma = v.key("nebula3d_channels") == "luma";
  if (const std::string sat = v.key("nebula3d_saturation"); !sat.empty()) {
    char* end = nullptr;
    r.saturation = std::strtod(sat.c_str(), &end);
    require(end != sat.c_str() && *end == '\0' && std::isfinite(r.saturation) && r.saturation > 0,
            "'" + name + "': malformed nebula3d_saturation '" + sat + "'");
  }
  r.mask = parse_mask_discs(v.key("nebula3d_mask"), "'" + name + "': nebula3d_mask");
  return r;
}

}  // namespace neb
