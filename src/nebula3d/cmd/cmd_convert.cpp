#include <memory>
#include <string>

#include "nebula3d/cmd/commands.h"
#include "nebula3d/core/error.h"
#include "nebula3d/io/atomic_file.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/volume_io.h"

namespace neb::cmd {

void add_convert(CLI::App& app) {
  struct Options {
    std::string in, out;
    bool compress = false;
  };
  auto opt = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand("convert", "Convert a volume between formats (.nrrd .fits .vti .vdb .rawvolume)");
  sub->add_option("volume", opt->in, "input volume")->required();
  sub->add_option("-o,--output", opt->out, "output volume; the format follows the extension")->required();
  sub->add_flag("--compress", opt->compress, "smaller files: NRRD as gzip, OpenVDB with half floats");
  sub->callback([opt] {
    require_volume_extension(opt->out);
    check_writable(opt->out);
    VolumeWriteOptions wo;
    wo.compress = opt->compress;
    write_volume(opt->out, read_volume(opt->in), wo);
  });
}

}  // namespace neb::cmd
