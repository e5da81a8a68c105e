#include "nebula3d/geometry/view.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <tuple>

#include <nlohmann/json.hpp>

#include "nebula3d/core/error.h"
#include "nebula3d/io/atomic_file.h"

namespace neb {

View earth_view(int width, int height, double pixel_size) {
  View v;
  v.width = width;
  v.height = height;
  v.pixel_size = pixel_size;
  return v;
}

void validate_view(View& v, const std::string& where) {
  auto finite = [](Vec3 a) { return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z); };
  require(finite(v.direction) && norm(v.direction) > 1e-12, where + ": direction is zero or not finite");
  require(finite(v.up) && norm(v.up) > 1e-12, where + ": up is zero or not finite");
  v.direction = normalized(v.direction);
  Vec3 up = normalized(v.up);
  require(std::abs(dot(up, v.direction)) < 1.0 - 1e-9, where + ": up is parallel to direction");
  // Keep the in-plane part of up so that w ⟂ d holds exactly.
  v.up = normalized(up - dot(up, v.direction) * v.direction);
  require(v.width > 0 && v.height > 0, where + ": image size must be positive");
  require(std::isfinite(v.pixel_size) && v.pixel_size > 0, where + ": pixel_size must be positive");
  require(finite(v.offset), where + ": offset is not finite");
}

namespace {

using nlohmann::json;

Vec3 read_vec3(const json& j, const char* key, const std::string& where) {
  require(j.contains(key), where + ": missing field '" + key + "'");
  const json& a = j.at(key);
  require(a.is_array() && a.size() == 3 && a[0].is_number() && a[1].is_number() && a[2].is_number(),
          where + ": field '" + key + "' must be an array of 3 numbers");
  return {a[0].get<double>(), a[1].get<double>(), a[2].get<double>()};
}

json vec3_json(Vec3 v) { return json::array({v.x, v.y, v.z}); }

}  // namespace

namespace {
// A whole number field in [1, limit] (JSON numbers may be fractional or
// beyond int; nlohmann's get<int>() of those is undefined or wraps).
int whole_field(const json& j, const char* key, int fallback, int limit, const std::string& where) {
  if (!j.contains(key)) return fallback;
  const json& v = j[key];
  require(v.is_number_integer() && v.get<std::int64_t>() >= 1 && v.get<std::int64_t>() <= limit,
          where + ": '" + key + "' must be a whole number from 1 to " + std::to_string(limit));
  return int(v.get<std::int64_t>());
}
}  // namespace

ViewSet read_views_file(const std::string& path) {
  std::ifstream in(path);
  require(bool(in), "cannot open views file '" + path + "'");
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::exception& e) {
    fail("views file '" + path + "' is not valid JSON: " + std::string(e.what()));
  }
  ViewSet set;
  try {
    require(doc.is_object() && doc.contains("volume"), path + ": missing field 'volume'");
    if (doc.contains("start")) {
      require(doc["start"].is_string(), path + ": 'start' must be the path of a volume");
      set.start = doc["start"].get<std::string>();
    }
    if (doc.contains("support_radius")) {
      require(doc["support_radius"].is_number() && doc["support_radius"].get<double>() >= 0,
              path + ": 'support_radius' must be a non-negative number");
      set.support_radius = doc["support_radius"].get<double>();
    }
    for (const auto& [key, field] : {std::pair{"axis_angle_deg", &set.axis_angle_deg},
                                     std::pair{"inclination_deg", &set.inclination_deg}})
      if (doc.contains(key)) {
        require(doc[key].is_number() && std::isfinite(doc[key].get<double>()),
                path + ": '" + key + "' must be a number of degrees");
        *field = doc[key].get<double>();
      }
    if (doc.contains("earth_columns")) {
      require(doc["earth_columns"].is_boolean(), path + ": 'earth_columns' must be true or false");
      set.earth_columns = doc["earth_columns"].get<bool>();
    }
    set.constraint_power = whole_field(doc, "constraint_power", 1, 2, path);
    if (doc.contains("constraint_fine_sigma")) {
      const json& v = doc["constraint_fine_sigma"];
      require(v.is_number() && std::isfinite(v.get<double>()) && v.get<double>() >= 0 && v.get<double>() <= 64,
              path + ": 'constraint_fine_sigma' must be a number from 0 to 64");
      set.constraint_fine_sigma = v.get<double>();
    }
    if (doc.contains("support_outline")) {
      const json& jo = doc["support_outline"];
      const std::string bad =
          path + ": the support outline ('support_outline') must be {axis, step, radius: non-negative numbers}";
      require(jo.is_object() && jo.contains("step") && jo.contains("radius") && jo["step"].is_number() &&
                  jo["step"].get<double>() > 0 && std::isfinite(jo["step"].get<double>()) && jo["radius"].is_array() &&
                  !jo["radius"].empty(),
              bad);
      const Vec3 a = read_vec3(jo, "axis", path + ": support outline");
      require(norm(a) > 0, path + ": the support outline's 'axis' must not be zero");
      set.support_outline.axis = (1.0 / norm(a)) * a;
      set.support_outline.step = jo["step"].get<double>();
      for (const json& v : jo["radius"]) {
        require(v.is_number() && std::isfinite(v.get<double>()) && v.get<double>() >= 0, bad);
        set.support_outline.radius.push_back(v.get<double>());
      }
    }
    if (doc.contains("point_sources")) {
      const std::string what = path + ": 'point_sources' must be a list of point sources {centre, spacing, profile}";
      require(doc["point_sources"].is_array(), what);
      // A list of non-negative finite numbers (`bad`: the message if not).
      const auto values = [](const json& list, const std::string& bad) {
        std::vector<float> out;
        for (const json& v : list) {
          require(v.is_number() && std::isfinite(v.get<double>()) && v.get<double>() >= 0, bad);
          out.push_back(v.get<float>());
        }
        return out;
      };
      for (const json& js : doc["point_sources"]) {
        require(js.is_object() && js.contains("spacing") && js.contains("profile"), what);
        PointSource ps;
        ps.centre = read_vec3(js, "centre", path + ": point source");
        require(js["spacing"].is_number() && js["spacing"].get<double>() > 0 &&
                    std::isfinite(js["spacing"].get<double>()),
                path + ": a point source's 'spacing' must be a positive number");
        ps.spacing = js["spacing"].get<double>();
        require(js["profile"].is_array() && !js["profile"].empty(), what);
        for (const json& channel : js["profile"]) {
          require(channel.is_array() && !channel.empty(), what);
          ps.profile.push_back(values(channel, path + ": a point source's profile must hold non-negative numbers"));
        }
        if (js.contains("columns")) {
          const json& jc = js["columns"];
          const std::string bad = path + ": a point source's 'columns' must be {x0, y0, size, sums}";
          require(jc.is_object() && jc.contains("x0") && jc.contains("y0") && jc.contains("sums") &&
                      jc["x0"].is_number_integer() && jc["y0"].is_number_integer() && jc["sums"].is_array(),
                  bad);
          ps.x0 = int(std::clamp<std::int64_t>(jc["x0"].get<std::int64_t>(), -(1 << 30), 1 << 30));
          ps.y0 = int(std::clamp<std::int64_t>(jc["y0"].get<std::int64_t>(), -(1 << 30), 1 << 30));
          ps.size = whole_field(jc, "size", 0, 1 << 14, path + ": a point source's columns");
          require(jc["sums"].size() == ps.profile.size(), bad);
          for (const json& channel : jc["sums"]) {
            require(channel.is_array() && channel.size() == std::size_t(ps.size) * std::size_t(ps.size), bad);
            ps.columns.push_back(values(channel, bad));
          }
        }
        set.point_sources.push_back(std::move(ps));
      }
    }
    if (doc.contains("schedule")) {
      const json& js = doc["schedule"];
      const std::string where = path + ": schedule";
      require(js.is_object(), where + " must be an object");
      ViewSet::Schedule& sc = set.schedule;
      sc.present = true;
      sc.levels = whole_field(js, "levels", 1, 6, where);
      // 0 is allowed here (the preview, FISTA at N, no final steps): whole_field starts at 1.
      for (const auto& [key, field, limit] : {std::tuple{"iterations", &sc.iterations, 1 << 20},
                                              std::tuple{"coarse_iterations", &sc.coarse_iterations, 1 << 20},
                                              std::tuple{"solve_size", &sc.solve_size, 65536},
                                              std::tuple{"final_inner", &sc.final_inner, 1 << 20}}) {
        if (!js.contains(key)) continue;
        require(js[key].is_number_integer() && js[key].get<std::int64_t>() >= 0 && js[key].get<std::int64_t>() <= limit,
                where + ": '" + key + "' must be a whole number from 0 to " + std::to_string(limit));
        *field = int(js[key].get<std::int64_t>());
      }
      if (js.contains("probe_power")) {
        require(js["probe_power"].is_boolean(), where + ": 'probe_power' must be true or false");
        sc.probe_power = js["probe_power"].get<bool>();
      }
      if (js.contains("depth_tilt")) {
        require(js["depth_tilt"].is_number() && std::isfinite(js["depth_tilt"].get<double>()),
                where + ": 'depth_tilt' must be a number");
        sc.depth_tilt = js["depth_tilt"].get<double>();
      }
      for (const auto& [key, field] : {std::pair{"streak_guard", &sc.streak_guard}, std::pair{"guard_radius", &sc.guard_radius}})
        if (js.contains(key)) {
          require(js[key].is_number() && std::isfinite(js[key].get<double>()) && js[key].get<double>() >= 0,
                  where + ": '" + key + "' must be a non-negative number");
          *field = js[key].get<double>();
        }
      if (js.contains("tau")) {
        const json& jt = js["tau"];
        const std::string bad = where + ": 'tau' must be {kind: constant, radial or axial, value ≥ 0, centre, axis}";
        require(jt.is_object() && jt.contains("kind") && jt["kind"].is_string() && jt.contains("value") &&
                    jt["value"].is_number() && std::isfinite(jt["value"].get<double>()) && jt["value"].get<double>() >= 0,
                bad);
        sc.tau_kind = jt["kind"].get<std::string>();
        require(sc.tau_kind == "constant" || sc.tau_kind == "radial" || sc.tau_kind == "axial", bad);
        sc.tau_value = jt["value"].get<double>();
        if (jt.contains("centre")) sc.tau_centre = read_vec3(jt, "centre", where + " tau");
        if (jt.contains("axis")) sc.tau_axis = read_vec3(jt, "axis", where + " tau");
        require(sc.tau_kind != "axial" || norm(sc.tau_axis) > 0, where + ": the tau's 'axis' must not be zero");
      }
    }
    for (const auto& [key, field] : {std::pair{"solve_start", &set.solve_start},
                                     std::pair{"pixel_weights", &set.pixel_weights}})
      if (doc.contains(key)) {
        require(doc[key].is_string(), path + ": '" + key + "' must be the path of a file");
        *field = doc[key].get<std::string>();
      }
    if (doc.contains("emission_radius")) {
      require(doc["emission_radius"].is_number() && doc["emission_radius"].get<double>() >= 0,
              path + ": 'emission_radius' must be a non-negative number");
      set.emission_radius = doc["emission_radius"].get<double>();
    }
    const json& vol = doc.at("volume");
    require(vol.contains("size") && vol["size"].is_array() && vol["size"].size() == 3,
            path + ": volume.size must be an array of 3 integers");
    for (int a = 0; a < 3; ++a) {
      const json& e = vol["size"][a];
      require(e.is_number_integer() && e.get<std::int64_t>() >= 1 && e.get<std::int64_t>() <= 65536,
              path + ": volume.size must be whole numbers from 1 to 65536");
      set.volume.size[a] = int(e.get<std::int64_t>());
    }
    set.volume.voxel_size = vol.value("voxel_size", 1.0);
    require(set.volume.voxel_size > 0, path + ": volume.voxel_size must be positive");
    require(doc.contains("views") && doc["views"].is_array(), path + ": missing array 'views'");
    require(!doc["views"].empty(), path + ": 'views' is empty (at least 1 view is needed)");
    int n = 0;
    for (const json& jv : doc["views"]) {
      const std::string where = path + ": view " + std::to_string(n++);
      View v;
      require(jv.contains("image") && jv["image"].is_string(), where + ": missing field 'image'");
      v.image = jv["image"].get<std::string>();
      v.direction = read_vec3(jv, "direction", where);
      v.up = read_vec3(jv, "up", where);
      v.pixel_size = jv.value("pixel_size", set.volume.voxel_size);
      if (jv.contains("offset")) v.offset = read_vec3(jv, "offset", where);
      v.constraint = jv.value("constraint", false);
      // Image size comes from the image; views files may carry it for `project`.
      v.width = whole_field(jv, "width", set.volume.size.x, 1 << 20, where);
      v.height = whole_field(jv, "height", set.volume.size.y, 1 << 20, where);
      validate_view(v, where);
      set.views.push_back(v);
    }
  } catch (const json::exception& e) {
    fail(path + ": bad field type: " + std::string(e.what()));
  }
  return set;
}

void write_views_file(const std::string& path, const ViewSet& set) {
  json doc;
  doc["volume"] = {{"size", {set.volume.size.x, set.volume.size.y, set.volume.size.z}},
                   {"voxel_size", set.volume.voxel_size}};
  json views = json::array();
  for (const View& v : set.views) {
    json jv = {{"image", v.image},         {"direction", vec3_json(v.direction)},
               {"up", vec3_json(v.up)},    {"pixel_size", v.pixel_size},
               {"offset", vec3_json(v.offset)}, {"constraint", v.constraint},
               {"width", v.width},         {"height", v.height}};
    views.push_back(jv);
  }
  doc["views"] = views;
  if (!set.start.empty()) doc["start"] = set.start;
  if (set.support_radius > 0) doc["support_radius"] = set.support_radius;
  if (set.emission_radius > 0) doc["emission_radius"] = set.emission_radius;
  if (set.earth_columns) doc["earth_columns"] = true;
  if (set.constraint_power != 1) doc["constraint_power"] = set.constraint_power;
  if (set.constraint_fine_sigma > 0) doc["constraint_fine_sigma"] = set.constraint_fine_sigma;
  if (std::isfinite(set.axis_angle_deg)) doc["axis_angle_deg"] = set.axis_angle_deg;
  if (std::isfinite(set.inclination_deg)) doc["inclination_deg"] = set.inclination_deg;
  if (!set.support_outline.empty())
    doc["support_outline"] = {{"axis", vec3_json(set.support_outline.axis)},
                              {"step", set.support_outline.step},
                              {"radius", set.support_outline.radius}};
  if (set.schedule.present) {
    const ViewSet::Schedule& sc = set.schedule;
    json js = {{"iterations", sc.iterations},   {"levels", sc.levels},
               {"coarse_iterations", sc.coarse_iterations}, {"solve_size", sc.solve_size},
               {"final_inner", sc.final_inner}, {"probe_power", sc.probe_power}};
    if (sc.depth_tilt != 0) js["depth_tilt"] = sc.depth_tilt;
    if (sc.streak_guard > 0) {
      js["streak_guard"] = sc.streak_guard;
      js["guard_radius"] = sc.guard_radius;
    }
    if (!sc.tau_kind.empty())
      js["tau"] = {{"kind", sc.tau_kind},
                   {"value", sc.tau_value},
                   {"centre", vec3_json(sc.tau_centre)},
                   {"axis", vec3_json(sc.tau_axis)}};
    doc["schedule"] = js;
  }
  if (!set.solve_start.empty()) doc["solve_start"] = set.solve_start;
  if (!set.pixel_weights.empty()) doc["pixel_weights"] = set.pixel_weights;
  if (!set.point_sources.empty()) {
    json sources = json::array();
    for (const PointSource& ps : set.point_sources) {
      json js = {{"centre", vec3_json(ps.centre)}, {"spacing", ps.spacing}, {"profile", ps.profile}};
      if (ps.size > 0) js["columns"] = {{"x0", ps.x0}, {"y0", ps.y0}, {"size", ps.size}, {"sums", ps.columns}};
      sources.push_back(js);
    }
    doc["point_sources"] = sources;
  }
  const std::string text = doc.dump(1) + "\n";
  write_file_atomically(path, text.data(), text.size());
}

std::string resolve_image_path(const std::string& views_file, const std::string& image) {
  std::filesystem::path p(image);
  if (p.is_absolute()) return image;
  return (std::filesystem::path(views_file).parent_path() / p).string();
}

}  // namespace neb
