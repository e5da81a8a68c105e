#include <cmath>
#include <filesystem>
#include <cstdio>
#include <memory>
#include <string>

#include "nebula3d/cmd/commands.h"
#include "nebula3d/core/error.h"
#include "nebula3d/core/interrupt.h"
#include "nebula3d/io/atomic_file.h"
#include "nebula3d/io/exr.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/volume_io.h"
#include "nebula3d/render/render.h"

namespace neb::cmd {

void add_render(CLI::App& app) {
  struct Options {
    std::string volume, out, size, backend = "auto";
    RenderOptions render;
    ToneMap tone;
    int bits = 8;
    bool uncertainty = false;
    std::string view;
  };
  auto opt = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand("render", "Render a volume from any vantage point (PNG tone-mapped, FITS/EXR raw floats)");
  sub->add_option("volume", opt->volume, "volume (.nrrd or .fits)")->required();
  sub->add_option("-o,--output", opt->out, "image (.png, .fits or .exr)")->required();
  CLI::Option* az = sub->add_option("--azimuth", opt->render.camera.azimuth, "degrees about +y, toward +x");
  CLI::Option* el = sub->add_option("--elevation", opt->render.camera.elevation, "degrees toward +y (looking down)");
  sub->add_option("--view", opt->view,
                  "earth, side, top, or axis: along the recorded symmetry axis (--axis-angle, --inclination)")
      ->excludes(az)
      ->excludes(el);
  sub->add_option("--roll", opt->render.camera.roll, "degrees about the viewing direction");
  sub->add_option("--size", opt->size, "WxH pixels (default: one pixel per voxel)");
  sub->add_flag_callback("--perspective", [opt] { opt->render.camera.projection = Projection::perspective; },
                         "perspective camera instead of orthographic");
  sub->add_flag_callback("--fisheye,--dome", [opt] { opt->render.camera.projection = Projection::fisheye; },
                         "180° azimuthal-equidistant dome master (use --distance 0 for inside the nebula)");
  sub->add_option("--fov", opt->render.camera.fov_deg, "perspective: vertical field of view, degrees");
  sub->add_option("--distance", opt->render.camera.distance, "perspective/fisheye: eye distance in volume radii");
  sub->add_option("--zoom", opt->render.camera.zoom, "orthographic magnification");
  sub->add_option("--absorption", opt->render.absorption, "emission-absorption: optical depth per unit emission");
  sub->add_option("--exposure", opt->tone.exposure, "stops over the automatic exposure");
  sub->add_option("--percentile", opt->tone.percentile,
                  "automatic exposure: this percentile of each pixel's brightest channel is mapped to white");
  sub->add_option("--gamma", opt->tone.gamma, "display gamma instead of the sRGB curve (e.g. 2.2; 1: linear)");
  sub->add_flag("--log", opt->tone.log, "logarithmic stretch");
  sub->add_option("--bits", opt->bits, "PNG depth: 8 or 16");
  sub->add_flag("--uncertainty", opt->uncertainty,
                "PNG: tint magenta where the ensemble's std (VOLUME_std.EXT, from reconstruct --ensemble) is large");
  add_backend_option(sub, opt->backend);
  sub->callback([opt] {
    install_interrupt_handlers();  // before any work: a signal while reading stops cleanly too
    const std::string ext = lower_extension(opt->out);
    require(ext == ".png" || ext == ".exr" || is_fits_path(opt->out),
            "unknown image extension '" + ext + "' (use .png, .fits or .exr)");
    require(ext != ".exr" || openexr_available(), "cannot write '" + opt->out + "': this build has no OpenEXR");
    require(opt->tone.gamma >= 0 && std::isfinite(opt->tone.gamma), "--gamma must be positive (0: the sRGB curve)");
    const Backend backend = choose_backend(opt->backend);
    check_writable(opt->out);
    if (!opt->size.empty()) parse_image_size(opt->size, opt->render.camera.width, opt->render.camera.height);
    const std::string std_path = ensemble_std_path(opt->volume);
    require(!opt->uncertainty || ext == ".png", "--uncertainty draws a PNG");
    require(!opt->uncertainty || std::filesystem::exists(std_path),
            "--uncertainty needs '" + std_path + "' (reconstruct --ensemble K writes it)");
    const Volume v = read_volume(opt->volume);
    if (!opt->view.empty()) {
      const Camera named = named_view(opt->view, v);
      opt->render.camera.azimuth = named.azimuth;
      opt->render.camera.elevation = named.elevation;
    }
    const Image raw = render(v, opt->render, backend);
    if (opt->uncertainty) {
      RenderOptions plain = opt->render;
      plain.absorption = 0;
      // Both the std and the luminance it is measured against without absorption.
      const Image sd = render(read_volume(std_path), plain, backend);
      const Image emitted = opt->render.absorption == 0 ? raw : render(v, plain, backend);
      stop_if_interrupted("nothing written");
      return write_png(opt->out, uncertainty_tint(tone_map(raw, opt->tone), emitted, sd), opt->bits,
                       opt->tone.gamma == 0 && !opt->tone.log);
    }
    stop_if_interrupted("nothing written");
    if (is_fits_path(opt->out))
      write_fits_image(opt->out, raw);
    else if (ext == ".exr")
      write_exr(opt->out, raw);
    else
      write_png(opt->out, tone_map(raw, opt->tone), opt->bits, opt->tone.gamma == 0 && !opt->tone.log);
  });
}

}  // namespace neb::cmd
