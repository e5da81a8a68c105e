#include <cstdio>
#include <memory>
#include <string>

#include "nebula3d/cmd/commands.h"
#include "nebula3d/core/error.h"
#include "nebula3d/io/atomic_file.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/volume_io.h"
#include "nebula3d/pipeline/prepare.h"
#include "nebula3d/render/render.h"

namespace neb::cmd {

void add_compare(CLI::App& app) {
  struct Options {
    std::string image, volume, out;
    bool no_background = false, srgb = false;
  };
  auto opt = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand(
      "compare", "Sheet of the input, the Earth-view render and novel views; prints PSNR and SSIM of the Earth view");
  sub->add_option("image", opt->image, "the input photograph")->required();
  sub->add_option("volume", opt->volume, "its reconstruction")->required();
  sub->add_option("-o,--output", opt->out, "sheet (.png)")->required();
  sub->add_flag("--no-background", opt->no_background, "the reconstruction kept the sky background");
  sub->add_flag("--srgb", opt->srgb, "the reconstruction decoded sRGB");
  sub->callback([opt] {
    require(lower_extension(opt->out) == ".png", "compare writes a .png sheet");
    check_writable(opt->out);
    const Volume v = read_volume(opt->volume);
    // The input as the reconstruction saw it: sky removed, square, N × N.
    Image input = read_image(opt->image, {opt->srgb});
    if (!opt->no_background) subtract_background(input, estimate_background(input));
    input = square_and_resample(input, v.geometry.size.x);
    require(v.geometry.size.x == v.geometry.size.y, "compare needs a volume with Nx = Ny");
    if (input.channels != v.channels) input = channel_mean(input);
    RenderOptions ro;
    const Renderer renderer(v);
    const Image earth = renderer.render(ro);
    ro.camera.azimuth = 60;
    const Image side = renderer.render(ro);
    ro.camera.azimuth = 30;
    ro.camera.elevation = 45;
    const Image top = renderer.render(ro);
    const double p = psnr(input, earth), s = ssim(input, earth);
    std::printf("Earth view against the input: PSNR = %.2f dB, SSIM = %.4f\n", p, s);
    ToneMap same;
    same.white = auto_white(input, same.percentile);  // input and Earth view on one scale
    write_png(opt->out, side_by_side({tone_map(input, same), tone_map(earth, same), tone_map(side, {}), tone_map(top, {})}));
  });
}

}  // namespace neb::cmd
