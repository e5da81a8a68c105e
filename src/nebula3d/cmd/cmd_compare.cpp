#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "nebula3d/cmd/commands.h"
#include "nebula3d/core/error.h"
#include "nebula3d/io/atomic_file.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/volume_io.h"
#include "nebula3d/pipeline/jobs.h"
#include "nebula3d/pipeline/photo_metrics.h"
#include "nebula3d/pipeline/prepare.h"
#include "nebula3d/render/render.h"

namespace neb::cmd {

namespace {

// The novel views that `compare` scores and shows (azimuth, elevation).
constexpr double kNovelViews[3][2] = {{90, 0}, {45, 30}, {0, 90}};

}  // namespace

void add_compare(CLI::App& app) {
  struct Options {
    std::string image, volume, out, json, backend = "auto";
    int tile = 0;
    bool no_background = false, linear = false;
  };
  auto opt = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand(
      "compare", "Sheet of the photograph, the Earth-view render and three novel views, with their figures");
  sub->add_option("image", opt->image, "the input photograph")->required();
  sub->add_option("volume", opt->volume, "its reconstruction")->required();
  sub->add_option("-o,--output", opt->out, "sheet (.png)")->required();
  sub->add_option("--json", opt->json, "also write the figures as JSON");
  sub->add_option("--tile", opt->tile, "sheet tiles of N x N pixels (default: the volume's size)");
  sub->add_flag("--no-background", opt->no_background,
                "the reconstruction kept the sky background (volumes that record their preparation say so themselves)");
  sub->add_flag("--linear", opt->linear,
                "the reconstruction took 8/16-bit values as linear (volumes that record their preparation say so themselves)");
  add_backend_option(sub, opt->backend, "renders");
  sub->callback([opt] {
    require(lower_extension(opt->out) == ".png", "compare writes a .png sheet");
    check_writable(opt->out);
    if (!opt->json.empty()) check_writable(opt->json);
    require(opt->tile >= 0 && opt->tile <= 4096, "--tile must be between 1 and 4096");
    const Volume v = read_volume(opt->volume);
    require(v.geometry.size.x == v.geometry.size.y, "compare needs a volume with Nx = Ny");
    const int n = v.geometry.size.x;
    // The recipe that made the volume (pipeline/jobs.h), replayed on the
    // photograph: the same box, centre, axis, sky and stars. Volumes without
    // one are scored with the flags given here over their box.
    Image photo = read_image(opt->image, {opt->linear});
    Replay replay = replay_preparation(v, opt->volume, photo.width, photo.height);
    if (replay.recorded && replay.linear != opt->linear) photo = read_image(opt->image, {replay.linear});
    if (!replay.recorded) replay.prepare.background = !opt->no_background;
    const CropBox box = replay.prepare.box;
    Image sky = photo;
    if (replay.prepare.background) subtract_background(sky, estimate_background(photo));
    Image as_is = resample_box(photo, box, n), input = resample_box(sky, box, n);
    if (input.channels != v.channels) {
      as_is = channel_mean(as_is);
      input = channel_mean(input);
    }
    const Renderer renderer(v, choose_backend(opt->backend));
    RenderOptions ro;
    const Image earth = renderer.render(ro);
    // And the input exactly as the reconstruction saw it.
    Image seen = prepare_photograph(photo, replay.prepare).image;
    if (replay.luma) seen = luminance(seen);
    if (seen.channels != v.channels) seen = channel_mean(seen);
    const double err_photo = displayed_error(earth, as_is), err_sky = displayed_error(earth, input),
                 err_seen = displayed_error(earth, seen);
    const PointSourceCount stars = point_sources_left(sky, box, earth, 4.0);
    // Fine detail at the photograph's own resolution (the box's pixels).
    const int w = box.width();
    const Image native = resample_box(sky, box, w);
    const Image earth_native = renderer.render(earth_view(w, w, n * v.geometry.voxel_size / w), ro);
    const double detail = detail_ratio(earth_native, native, point_source_mask(native));
    // The nebula's flux: the photograph's within the box less its stars'
    // (luminance, in the render's units).
    double flux_render = 0, flux_input = 0;
    for (float x : luminance(earth).data) flux_render += x;
    for (float x : luminance(input).data) flux_input += x;
    const double nebula_flux = flux_input - stars.star_flux;
    const std::string r = v.key("nebula3d_nebula_radius");
    const double radius = (r.empty() ? 0.5 * n : std::stod(r)) + 1.5;
    std::printf("Earth view, displayed, exposure fitted: relative error %.4f against the photograph, %.4f against it "
                "with the sky subtracted, %.4f against the input as reconstructed (stars removed)\n",
                err_photo, err_sky, err_seen);
    std::printf("detail (band-pass energy, σ 0.7–2 px, at the photograph's %d px, stars left out): %.3f of the "
                "photograph's\n", w, detail);
    std::printf("point sources: %d in the photograph's box, %d left in the Earth view (%.1f %% gone); nebula flux "
                "(the box's less its stars') kept %.1f %%\n",
                stars.in_photo, stars.in_render,
                stars.in_photo ? 100.0 * (stars.in_photo - stars.in_render) / stars.in_photo : 100.0,
                nebula_flux > 0 ? 100.0 * flux_render / nebula_flux : 0.0);
    // The sheet: the photograph as displayed and the default renders, at the
    // tile size (the figures above are at the volume's own resolution).
    const int t = opt->tile > 0 ? opt->tile : n;
    Image shown = resample_box(photo, box, t);
    if (shown.channels != v.channels) shown = channel_mean(shown);
    for (float& x : shown.data) x = linear_to_srgb(x);
    RenderOptions tile_camera;
    tile_camera.camera.width = tile_camera.camera.height = t;
    std::vector<Image> tiles = {shown, tone_map(t == n ? earth : renderer.render(tile_camera), {})};
    nlohmann::json novel = nlohmann::json::array();
    double worst_clutter = 0, worst_streaks = 0;
    const double earth_fine = angular_fine_structure(earth, radius);
    for (const auto& nv : kNovelViews) {
      ro.camera.azimuth = nv[0];
      ro.camera.elevation = nv[1];
      const Image view = renderer.render(ro);
      const double clutter = outside_flux_fraction(view, radius), peak = outside_peak(view, radius);
      const double streaks = angular_fine_structure(view, radius) / std::max(1e-12, earth_fine);
      worst_clutter = std::max(worst_clutter, clutter);
      worst_streaks = std::max(worst_streaks, streaks);
      std::printf("novel view azimuth %g, elevation %g: %.2f %% of the flux outside the nebula's disc (r = %.1f), "
                  "brightest pixel there %.1f %% of white; streaks (angular fine structure) %.2f× the Earth view's\n",
                  nv[0], nv[1], 100 * clutter, radius, 100 * peak, streaks);
      novel.push_back({{"azimuth", nv[0]},
                       {"elevation", nv[1]},
                       {"clutter", clutter},
                       {"outside_peak", peak},
                       {"streak_ratio", streaks}});
      tile_camera.camera.azimuth = nv[0];
      tile_camera.camera.elevation = nv[1];
      tiles.push_back(t == n ? tone_map(view, {}) : tone_map(renderer.render(tile_camera), {}));
    }
    write_png(opt->out, side_by_side(tiles), 8, true);
    if (!opt->json.empty()) {
      const nlohmann::json doc = {{"earth_displayed_error", err_photo},
                                  {"detail", detail},
                                  {"earth_displayed_error_sky_subtracted", err_sky},
                                  {"earth_displayed_error_input_as_reconstructed", err_seen},
                                  {"point_sources_photo", stars.in_photo},
                                  {"point_sources_render", stars.in_render},
                                  {"nebula_flux_kept", nebula_flux > 0 ? flux_render / nebula_flux : 0.0},
                                  {"nebula_radius", radius},
                                  {"novel_views", novel},
                                  {"worst_clutter", worst_clutter},
                                  {"worst_streak_ratio", worst_streaks},
                                  {"input_box", box.as_array()}};
      const std::string text = doc.dump(1) + "\n";
      write_file_atomically(opt->json, text.data(), text.size());
    }
  });
}

}  // namespace neb::cmd
