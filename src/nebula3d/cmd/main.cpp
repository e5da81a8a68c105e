#include <cstdio>
#include <exception>
#include <new>

#include "nebula3d/cmd/commands.h"
#include "nebula3d/core/error.h"

int main(int argc, char** argv) {
  CLI::App app{"nebula3d: 3D emission volumes of nebulae from a single image (compressed sensing tomography)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "nebula3d 0.1.0");
  neb::cmd::add_phantom(app);
  neb::cmd::add_project(app);
  neb::cmd::add_reconstruct(app);
  neb::cmd::add_render(app);
  try {
    std::vector<std::string> args = neb::cmd::expand_config(argc, argv);
    std::vector<std::string> rev(args.rbegin(), args.rend() - 1);  // CLI11 takes them reversed, without argv[0]
    app.parse(rev);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "nebula3d: %s\n", e.what());
    return 2;
  } catch (const neb::InputError& e) {
    std::fprintf(stderr, "nebula3d: %s\n", e.what());
    return 1;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "nebula3d: not enough memory\n");
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "nebula3d: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
