#include "nebula3d/cmd/commands.h"

namespace neb::cmd {

void make_app(CLI::App& app) {
  app.description("nebula3d: 3D emission volumes of nebulae from a single image (compressed sensing tomography)");
  app.name("nebula3d");
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("nebula3d ") + NEB_VERSION);
  add_phantom(app);
  add_project(app);
  add_reconstruct(app);
  add_render(app);
  add_animate(app);
  add_compare(app);
  add_view(app);
  add_export_html(app);
  add_convert(app);
  add_info(app);
}

void run_command(const std::vector<std::string>& args) {
  CLI::App app;
  make_app(app);
  std::vector<std::string> rev(args.rbegin(), args.rend());  // CLI11 takes them reversed
  app.parse(rev);
}

}  // namespace neb::cmd
