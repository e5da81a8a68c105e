#include "nebula3d/photo/compare.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <utility>

#include "nebula3d/core/error.h"
#include "nebula3d/core/statistics.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/volume_io.h"
#include "nebula3d/photo/recipe.h"
#include "nebula3d/photo/photo_metrics.h"
#include "nebula3d/photo/stars.h"
#include "nebula3d/render/render.h"

namespace neb {

namespace {

// 1 for each pixel of the box resampled to n × n that a masked pixel of the
// photograph (image.invalid) falls in; empty when none is masked.
std::vector<std::uint8_t> masked_in_box(const Image& photo, const CropBox& box, int n) {
  if (std::find(photo.invalid.begin(), photo.invalid.end(), std::uint8_t(1)) == photo.invalid.end()) return {};
  Image m(photo.width, photo.height, 1);
  for (std::size_t i = 0; i < photo.invalid.size(); ++i) m.data[i] = photo.invalid[i];
  const Image r = resample_box(m, box, n);
  std::vector<std::uint8_t> out(r.data.size());
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = r.data[i] > 0 ? 1 : 0;
  return out;
}

// 1 for a display-referred photograph (8/16-bit files, values in [0, 1]);
// 1/white for a FITS one or any with values above 1, white taken as the
// renders' automatic exposure takes it (its brightest channel's 99.99th
// percentile) on the photograph's box.
double photo_display_scale(const std::string& path, const Image& box_image) {
  const bool above_one = std::any_of(box_image.data.begin(), box_image.data.end(), [](float x) { return x > 1.0f; });
  if (!is_fits_path(path) && !above_one) return 1.0;
  const double white = auto_white(box_image, ToneMap{}.percentile);
  return white > 0 ? 1.0 / white : 1.0;
}

constexpr int kJudgedSize = 256;

}  // namespace

nlohmann::json Comparison::to_json() const {
  nlohmann::json novel = nlohmann::json::array();
  for (const NovelViewScore& s : novel_views)
    novel.push_back({{"azimuth", s.azimuth},
                     {"elevation", s.elevation},
                     {"clutter", s.clutter},
                     {"clutter_excess", s.clutter_excess},
                     {"outside_peak", s.outside_peak},
                     {"streak_ratio", s.streak_ratio},
                     {"lines", s.lines}});
  nlohmann::json j = {{"earth_displayed_error", earth_displayed_error},
          {"detail", detail},
          {"earth_displayed_error_sky_subtracted", earth_displayed_error_sky_subtracted},
          {"earth_displayed_error_input_as_reconstructed", earth_displayed_error_input_as_reconstructed},
          {"point_sources_photo", point_sources_photo},
          {"point_sources_render", point_sources_render},
          {"nebula_flux_kept", nebula_flux_kept},
          {"nebula_radius", nebula_radius},
          {"novel_views", novel},
          {"worst_clutter", worst_clutter},
          {"earth_outside", earth_outside},
          {"worst_clutter_excess", worst_clutter_excess},
          {"worst_streak_ratio", worst_streak_ratio},
          {"worst_lines", worst_lines},
          {"input_box", input_box.as_array()}};
  if (ensemble > 0) {
    j["ensemble"] = ensemble;
    j["ensemble_relative_std_mean"] = ensemble_relative_std_mean;
    j["ensemble_relative_std_p90"] = ensemble_relative_std_p90;
  }
  return j;
}

void add_ensemble_figures(Comparison& c, const Volume& mean, const std::string& volume_path) {
  const std::string k = mean.key("nebula3d_ensemble");
  const std::string std_path = ensemble_std_path(volume_path);
  if (k.empty() || !std::filesystem::exists(std_path)) return;
  const Volume sd = read_volume(std_path);
  require(sd.geometry == mean.geometry && sd.channels == 1,
          "'" + std_path + "' is not the std of '" + volume_path + "' (another grid or more than one channel)");
  const std::size_t n = sd.data.size();
  std::vector<float> lum(n);
  for (std::size_t q = 0; q < n; ++q) lum[q] = luminance_of(mean.data.data() + q * std::size_t(mean.channels), mean.channels);
  const float peak = n ? *std::max_element(lum.begin(), lum.end()) : 0.0f;
  std::vector<float> relative;
  for (std::size_t q = 0; q < n; ++q)
    if (peak > 0 && lum[q] > 0.05f * peak) relative.push_back(sd.data[q] / lum[q]);
  if (relative.empty()) return;
  c.ensemble = std::atoi(k.c_str());
  double sum = 0;
  for (float r : relative) sum += r;
  c.ensemble_relative_std_mean = sum / double(relative.size());
  c.ensemble_relative_std_p90 = percentile_of(relative, 90);
}

Comparison compare_with_photograph(const std::string& image_path, const Volume& v, const std::string& volume_name,
                                   const CompareOptions& o) {
  require(o.tile >= 0 && o.tile <= 4096, "--tile must be between 1 and 4096");
  require(v.geometry.size.x == v.geometry.size.y, "compare needs a volume with Nx = Ny");
  const int n = v.geometry.size.x;
  // The recipe that made the volume (schedule/jobs.h), replayed on the
  // photograph: the same box, centre, axis, sky and stars. Volumes without
  // one are scored with the options given here over their box.
  Image photo = read_image(image_path, {o.linear});
  Replay replay = replay_preparation(v, volume_name, photo.width, photo.height);
  if (replay.recorded && replay.linear != o.linear) photo = read_image(image_path, {replay.linear});
  if (!replay.recorded) replay.prepare.background = !o.no_background;
  // Masked pixels (the file's, those at or above a recorded --saturation,
  // and those of a recorded --mask) are filled from their surroundings
  // before the replay, as `reconstruct` fills them before its preparation
  // (schedule/jobs.cpp).
  if (replay.saturation > 0 || !replay.mask.empty())
    photo.invalid = masked_pixels(photo, replay.saturation, replay.mask);
  if (std::find(photo.invalid.begin(), photo.invalid.end(), std::uint8_t(1)) != photo.invalid.end())
    inpaint(photo, photo.invalid);
  Comparison c;
  const CropBox box = c.input_box = replay.prepare.box;
  Image sky = photo;
  if (replay.prepare.background) subtract_background(sky, sky_level(photo));
  Image as_is = resample_box(photo, box, n), input = resample_box(sky, box, n);
  if (input.channels != v.channels) {
    as_is = channel_mean(as_is);
    input = channel_mean(input);
  }
  const Renderer renderer(v, o.backend);
  RenderOptions ro;
  const Image earth = renderer.render(ro);
  // And the input exactly as the reconstruction saw it.
  Image seen = prepare_photograph(photo, replay.prepare).image;
  if (replay.luma) seen = luminance(seen);
  if (seen.channels != v.channels) seen = channel_mean(seen);
  // A FITS photograph (or a float one above 1) is in its own units, often
  // counts in the thousands, which the sRGB curve would clip to white: it is
  // displayed as DS9 displays it, stretched linearly to its white (the
  // renders' automatic exposure, render.h auto_white), and the displayed
  // errors are taken on that display. 8/16-bit photographs are displayed as
  // stored ([0, 1]). The flux, star and detail figures are ratios and keep
  // the photograph's units.
  const float display = float(photo_display_scale(image_path, as_is));
  const auto displayed = [display](Image img) {
    for (float& x : img.data) x *= display;
    return img;
  };
  // The photograph's masked pixels hold no value (they read as 0): the
  // figures leave out every pixel that one of them falls in.
  const std::vector<std::uint8_t> masked = masked_in_box(photo, box, n);
  c.earth_displayed_error = displayed_error(earth, displayed(as_is), true, masked);
  c.earth_displayed_error_sky_subtracted = displayed_error(earth, displayed(input), true, masked);
  // The input as reconstructed is a float image, and the render is compared
  // with it as computed, not rounded to 8 bits: that rounding was most of
  // this figure (0.0008–0.0124 over the gallery's 13, against 0.0000–0.0028
  // unrounded; Cassiopeia A, a dark photograph, 0.056 against 0.0001) and
  // hid the reconstruction's own departures. The figures against the
  // photograph keep the PNG's rounding (docs/validation.md).
  c.earth_displayed_error_input_as_reconstructed = displayed_error(earth, displayed(seen), false, masked);
  const PointSourceCount stars = point_sources_left(
      sky, box, earth, 4.0, replay.prepare.axial ? std::optional<double>(replay.prepare.axis_angle) : std::nullopt,
      replay.prepare.centre);
  c.point_sources_photo = stars.in_photo;
  c.point_sources_render = stars.in_render;
  // Fine detail at the photograph's own resolution (the box's pixels).
  const int w = c.detail_width = box.width();
  const Image native = resample_box(sky, box, w);
  const Image earth_native = renderer.render(earth_view(w, w, n * v.geometry.voxel_size / w), ro);
  std::vector<std::uint8_t> exclude = point_source_mask(native);
  const std::vector<std::uint8_t> masked_native = masked_in_box(photo, box, w);
  if (!masked_native.empty()) exclude.resize(masked_native.size(), 0);
  for (std::size_t i = 0; i < masked_native.size(); ++i) exclude[i] |= masked_native[i];
  c.detail = detail_ratio(earth_native, native, exclude);
  // The nebula's flux: the photograph's within the box less its stars'
  // (luminance, in the render's units).
  double flux_render = 0, flux_input = 0;
  for (float x : luminance(earth).data) flux_render += x;
  for (float x : luminance(input).data) flux_input += x;
  const double nebula_flux = flux_input - stars.star_flux;
  c.nebula_flux_kept = nebula_flux > 0 ? flux_render / nebula_flux : 0.0;
  const std::string r = v.key("nebula3d_nebula_radius");
  c.nebula_radius = (r.empty() ? 0.5 * n : std::stod(r)) + 1.5;
  // The sheet: the photograph as displayed and the default renders, at the
  // tile size (the figures are at the volume's own resolution).
  const int t = o.tile > 0 ? o.tile : n;
  Image shown = displayed(resample_box(photo, box, t));
  if (shown.channels != v.channels) shown = channel_mean(shown);
  for (float& x : shown.data) x = linear_to_srgb(x);
  // A view at the sheet's tile size and at the size lines are judged at,
  // from its render at N (ro's camera): each size is rendered once.
  const auto resized = [&](const Image& native) {
    const auto sized = [&](int size) {
      if (size == n) return native;
      RenderOptions at = ro;
      at.camera.width = at.camera.height = size;
      return renderer.render(at);
    };
    Image tile = sized(t);
    Image judged = kJudgedSize == t ? tile : sized(kJudgedSize);
    return std::pair{std::move(tile), std::move(judged)};
  };
  const auto [earth_tile, earth_judged] = resized(earth);
  std::vector<Image> tiles = {shown, tone_map(earth_tile, {})};
  const double earth_fine = angular_fine_structure(earth, c.nebula_radius);
  // Lines are scored as a person sees them, at 256² whatever N (issue #23
  // item 6), along segments of 0.7 of the nebula's radius (the length that
  // ranked the gallery's pictures best, docs/gallery.md "Lines").
  const double judged_radius = c.nebula_radius * kJudgedSize / n;
  const double line_length = 0.7 * judged_radius;
  const LineEnergy earth_lines = line_energy(earth_judged, judged_radius, line_length);
  c.earth_outside = outside_flux_fraction(earth, c.nebula_radius);
  for (const auto& nv : kCompareNovelViews) {
    ro.camera.azimuth = nv[0];
    ro.camera.elevation = nv[1];
    const Image view = renderer.render(ro);
    const auto [tile, judged] = resized(view);
    NovelViewScore s{nv[0], nv[1], outside_flux_fraction(view, c.nebula_radius), outside_peak(view, c.nebula_radius),
                     angular_fine_structure(view, c.nebula_radius) / std::max(1e-12, earth_fine)};
    s.clutter_excess = std::max(0.0, s.clutter - c.earth_outside);
    s.lines = line_artefacts(line_energy(judged, judged_radius, line_length), earth_lines);
    c.worst_lines = std::max(c.worst_lines, s.lines);
    c.worst_clutter = std::max(c.worst_clutter, s.clutter);
    c.worst_clutter_excess = std::max(c.worst_clutter_excess, s.clutter_excess);
    c.worst_streak_ratio = std::max(c.worst_streak_ratio, s.streak_ratio);
    c.novel_views.push_back(s);
    tiles.push_back(tone_map(tile, {}));
  }
  c.sheet = side_by_side(tiles);
  add_ensemble_figures(c, v, volume_name);
  return c;
}

}  // namespace neb
