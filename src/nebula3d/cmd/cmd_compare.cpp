#include <cstdio>
#include <memory>
#include <string>

#include "nebula3d/cmd/commands.h"
#include "nebula3d/core/error.h"
#include "nebula3d/io/atomic_file.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/volume_io.h"
#include "nebula3d/photo/compare.h"

namespace neb::cmd {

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
    const Volume v = read_volume(opt->volume);
    const Comparison c = compare_with_photograph(
        opt->image, v, opt->volume, {opt->no_background, opt->linear, choose_backend(opt->backend), opt->tile});
    std::printf("Earth view, displayed, exposure fitted: relative error %.4f against the photograph, %.4f against it "
                "with the sky subtracted, %.4f against the input as reconstructed (stars removed)\n",
                c.earth_displayed_error, c.earth_displayed_error_sky_subtracted,
                c.earth_displayed_error_input_as_reconstructed);
    std::printf("detail (band-pass energy, σ 0.7–2 px, at the photograph's %d px, stars left out): %.3f of the "
                "photograph's\n", c.detail_width, c.detail);
    const int in = c.point_sources_photo, left = c.point_sources_render;
    std::printf("point sources: %d in the photograph's box, %d left in the Earth view (%.1f %% gone); nebula flux "
                "(the box's less its stars') kept %.1f %%\n",
                in, left, in ? 100.0 * (in - left) / in : 100.0, 100.0 * c.nebula_flux_kept);
    if (c.ensemble > 0)
      std::printf("ensemble of %d: the std is %.1f %% of the luminance on average over the nebula, %.1f %% at the "
                  "90th percentile\n",
                  c.ensemble, 100.0 * c.ensemble_relative_std_mean, 100.0 * c.ensemble_relative_std_p90);
    std::printf("Earth view: %.2f %% of its flux outside the nebula's disc (r = %.1f): the photograph's own outskirts\n",
                100 * c.earth_outside, c.nebula_radius);
    for (const NovelViewScore& s : c.novel_views)
      std::printf("novel view azimuth %g, elevation %g: %.2f %% of the flux outside the disc (%.2f %% beyond the Earth "
                  "view's), brightest pixel there %.1f %% of white; streaks (angular fine structure) %.2f× the Earth "
                  "view's; lines (bands, stripes, hair beyond the Earth view's) %.3f\n",
                  s.azimuth, s.elevation, 100 * s.clutter, 100 * s.clutter_excess, 100 * s.outside_peak, s.streak_ratio,
                  s.lines);
    write_png(opt->out, c.sheet, 8, true);
    if (!opt->json.empty()) {
      const std::string text = c.to_json().dump(1) + "\n";
      write_file_atomically(opt->json, text.data(), text.size());
    }
  });
}

}  // namespace neb::cmd
