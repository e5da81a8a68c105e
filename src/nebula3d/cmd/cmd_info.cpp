#include <cstdio>
#include <string>

#include "nebula3d/cmd/commands.h"
#include "nebula3d/distributed/backend.h"
#include "nebula3d/io/exr.h"
#include "nebula3d/io/vdb.h"
#include "nebula3d/viewer/viewer.h"

namespace neb::cmd {

// `nebula3d info`: what this build can do on this machine, for bug reports
// and for scripts that pick a backend.
void add_info(CLI::App& app) {
  CLI::App* sub = app.add_subcommand("info", "Print the version, the build options, the backends and the devices");
  sub->callback([] {
    auto yes = [](bool b) { return b ? "yes" : "no"; };
    std::printf("nebula3d %s (%s build)\n", NEB_VERSION, NEB_BUILD_TYPE);
    std::printf("build options:\n");
    std::printf("  native CPU code (NEB_NATIVE): %s\n", NEB_NATIVE_BUILD);
#ifdef NEB_HAVE_CUDA
    std::printf("  CUDA (NEB_CUDA): yes, architectures %s\n", NEB_CUDA_ARCHS);
#else
    std::printf("  CUDA (NEB_CUDA): no\n");
#endif
#ifdef NEB_HAVE_MPI
    std::printf("  MPI (NEB_MPI): yes\n");
#else
    std::printf("  MPI (NEB_MPI): no\n");
#endif
    std::printf("  OpenVDB (.vdb volumes): %s\n", yes(openvdb_available()));
    std::printf("  OpenEXR (.exr renders): %s\n", yes(openexr_available()));
    std::printf("  cpp-httplib (nebula3d view): %s\n", yes(viewer_server_available()));
    std::printf("backends:\n");
    for (const std::string& line : backend_report()) std::printf("  %s\n", line.c_str());
    std::printf("  auto: %s\n", backend_name(resolve_backend(Backend::automatic)));
  });
}

}  // namespace neb::cmd
