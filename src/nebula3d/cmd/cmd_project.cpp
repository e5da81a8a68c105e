#include <cmath>
#include <filesystem>
#include <memory>
#include <string>

#include <fmt/core.h>

#include "nebula3d/cmd/commands.h"
#include "nebula3d/core/error.h"
#include "nebula3d/distributed/backend.h"
#include "nebula3d/geometry/view.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/volume_io.h"
#include "nebula3d/projectors/projector.h"

namespace neb::cmd {

void add_project(CLI::App& app) {
  struct Options {
    std::string volume, views_file, out_dir, backend = "auto";
  };
  auto opt = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand("project", "Project a volume into the views of a views file (FITS images)");
  sub->add_option("volume", opt->volume, "input volume (.nrrd or .fits)")->required();
  sub->add_option("--views-file", opt->views_file, "views file (JSON, CONTRACT §4)")->required();
  sub->add_option("--out-dir", opt->out_dir, "folder for the FITS images named by each view's 'image'")->required();
  add_backend_option(sub, opt->backend);
  sub->callback([opt] {
    const Backend backend = choose_backend(opt->backend);
    const ViewSet set = read_views_file(opt->views_file);
    const Volume vol = read_volume(opt->volume);
    require(vol.geometry.size == set.volume.size,
            "volume '" + opt->volume + "' does not have the size given in the views file");
    // The views' pixels are in world units: a volume of another voxel size
    // would be projected as a different object than the views file's
    // reconstruction solves for (a round trip that silently scales).
    require(std::abs(vol.geometry.voxel_size - set.volume.voxel_size) <= 1e-6 * set.volume.voxel_size,
            fmt::format("volume '{}' has voxel size {:g}, the views file {:g}", opt->volume, vol.geometry.voxel_size,
                        set.volume.voxel_size));
    std::error_code ec;
    std::filesystem::create_directories(opt->out_dir, ec);
    require(std::filesystem::is_directory(opt->out_dir), "cannot create output folder '" + opt->out_dir + "'");
    const std::vector<Image> images = project_volume(vol, set.views, backend);
    for (int c = 0; c < vol.channels; ++c)
      for (std::size_t k = 0; k < set.views.size(); ++k) {
        std::string name = set.views[k].image;
        if (vol.channels > 1) name = std::filesystem::path(name).stem().string() + "_c" + std::to_string(c) +
                                     std::filesystem::path(name).extension().string();
        write_fits_image((std::filesystem::path(opt->out_dir) / name).string(), images[k].channel(c));
      }
  });
}

}  // namespace neb::cmd
