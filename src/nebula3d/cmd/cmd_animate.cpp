#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include <fmt/core.h>

#include "nebula3d/cmd/commands.h"
#include "nebula3d/core/error.h"
#include "nebula3d/core/interrupt.h"
#include "nebula3d/core/progress.h"
#include "nebula3d/io/atomic_file.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/volume_io.h"
#include "nebula3d/render/render.h"

namespace neb::cmd {

namespace {

bool have_ffmpeg() { return std::system("command -v ffmpeg >/dev/null 2>&1") == 0; }

}  // namespace

void add_animate(CLI::App& app) {
  struct Options {
    std::string volume, out, size, path = "turntable", axis = "0,1,0", backend = "auto";
    RenderOptions render;
    ToneMap tone;
    int frames = 72, fps = 24;
    bool quiet = false;
  };
  auto opt = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand("animate", "Render a turntable or fly-by animation (MP4/GIF with ffmpeg, else PNG frames)");
  sub->add_option("volume", opt->volume, "volume (.nrrd or .fits)")->required();
  sub->add_option("-o,--output", opt->out, "out.mp4, out.gif, or a folder for PNG frames")->required();
  sub->add_option("--path", opt->path, "turntable or flyby")->capture_default_str();
  sub->add_option("--axis", opt->axis, "turntable axis X,Y,Z (world)")->capture_default_str();
  sub->add_option("--frames", opt->frames, "number of frames")->capture_default_str();
  sub->add_option("--fps", opt->fps, "frames per second")->capture_default_str();
  sub->add_option("--azimuth", opt->render.camera.azimuth, "start camera azimuth, degrees");
  sub->add_option("--elevation", opt->render.camera.elevation, "start camera elevation, degrees");
  sub->add_option("--size", opt->size, "WxH pixels");
  sub->add_flag_callback("--perspective", [opt] { opt->render.camera.projection = Projection::perspective; },
                         "perspective camera (fly-bys always are)");
  sub->add_option("--fov", opt->render.camera.fov_deg, "perspective: vertical field of view, degrees");
  sub->add_option("--distance", opt->render.camera.distance, "perspective/fly-by: eye distance in volume radii");
  sub->add_option("--absorption", opt->render.absorption, "emission-absorption factor");
  sub->add_option("--exposure", opt->tone.exposure, "stops over the automatic exposure");
  sub->add_option("--gamma", opt->tone.gamma, "display gamma instead of the sRGB curve (e.g. 2.2; 1: linear)");
  sub->add_flag("-q,--quiet", opt->quiet, "no progress output");
  add_backend_option(sub, opt->backend);
  sub->callback([opt] {
    install_interrupt_handlers();  // before any work: a signal while reading stops cleanly too
    require(opt->tone.gamma >= 0 && std::isfinite(opt->tone.gamma), "--gamma must be positive (0: the sRGB curve)");
    const std::string ext = lower_extension(opt->out);
    const bool video = ext == ".mp4" || ext == ".gif";
    require(video || ext.empty(), "animate writes .mp4, .gif or a folder of frames, not '" + ext + "'");
    require(opt->path == "turntable" || opt->path == "flyby", "--path must be turntable or flyby");
    require(opt->fps > 0, "--fps must be positive");
    Vec3 axis;
    require(std::sscanf(opt->axis.c_str(), "%lf,%lf,%lf", &axis.x, &axis.y, &axis.z) == 3, "--axis must be X,Y,Z");
    if (!opt->size.empty()) parse_image_size(opt->size, opt->render.camera.width, opt->render.camera.height);
    const Volume v = read_volume(opt->volume);
    const Path path = opt->path == "flyby" ? Path::flyby : Path::turntable;
    if (path == Path::flyby) opt->render.camera.projection = Projection::perspective;
    std::vector<double> distances;
    const auto views = animation_views(v.geometry, opt->render.camera, path, axis, opt->frames, &distances);
    // Frames go to the folder (a video is assembled from a temporary one).
    std::string dir = opt->out;
    if (video) {
      check_writable(opt->out);
      dir = opt->out + ".frames-" + std::to_string(getpid());
      if (!have_ffmpeg()) {
        dir = std::filesystem::path(opt->out).replace_extension("").string() + "_frames";
        std::fprintf(stderr, "nebula3d: ffmpeg is not installed (apt-get install ffmpeg): writing PNG frames to %s\n",
                     dir.c_str());
      }
    }
    std::filesystem::create_directories(dir);
    require(std::filesystem::is_directory(dir), "cannot create folder '" + dir + "'");
    // One exposure for the whole animation: that of the first frame.
    Progress progress("animate", opt->frames, opt->quiet);
    double white = 0;
    const Renderer renderer(v, choose_backend(opt->backend));
    for (int i = 0; i < opt->frames; ++i) {
      RenderOptions ro = opt->render;
      ro.camera.distance = distances[i];
      const Image raw = renderer.render(views[i], ro);
      if (i == 0) white = auto_white(raw, opt->tone.percentile);
      ToneMap t = opt->tone;
      t.white = white;
      if (pending_interrupt()) {
        // A video's frames are scratch; a folder keeps the whole frames written so far.
        std::error_code ec;
        if (video && have_ffmpeg()) std::filesystem::remove_all(dir, ec);
        stop_if_interrupted(video && have_ffmpeg() ? "nothing written"
                                                   : fmt::format("{} whole frames are in '{}'", i, dir));
      }
      write_png(fmt::format("{}/frame_{:05d}.png", dir, i), tone_map(raw, t), 8, t.gamma == 0 && !t.log);
      progress.update(i + 1, "");
    }
    progress.finish();
    if (video && have_ffmpeg()) {
      const std::string filter = ext == ".gif" ? " -vf \"split[a][b];[a]palettegen[p];[b][p]paletteuse\"" : " -pix_fmt yuv420p -vf \"pad=ceil(iw/2)*2:ceil(ih/2)*2\"";
      write_atomically(opt->out, [&](const std::string& tmp) {
        const std::string tmp_ext = tmp + ext;  // ffmpeg picks the format by extension
        const std::string cmd = fmt::format("ffmpeg -y -loglevel error -framerate {} -i '{}/frame_%05d.png'{} '{}'",
                                            opt->fps, dir, filter, tmp_ext);
        const int rc = std::system(cmd.c_str());
        std::error_code ec;
        if (rc != 0 && pending_interrupt()) {
          std::filesystem::remove(tmp_ext, ec);
          std::filesystem::remove_all(dir, ec);
          stop_if_interrupted("nothing written");
        }
        if (rc == 0) std::filesystem::rename(tmp_ext, tmp, ec);
        std::filesystem::remove(tmp_ext, ec);
        require(rc == 0 && !ec, "ffmpeg could not write '" + opt->out + "'");
      });
      std::filesystem::remove_all(dir);
    }
  });
}

}  // namespace neb::cmd
