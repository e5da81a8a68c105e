#include <cstdio>
#include <exception>
#include <new>
#include <string>

#include "nebula3d/cmd/commands.h"
#include "nebula3d/core/error.h"
#include "nebula3d/core/interrupt.h"
#include "nebula3d/distributed/comm.h"

int run_main(int argc, char** argv);

namespace {
// One line on stderr; in an MPI run the failing rank names itself and takes
// every rank down (MPI_Abort), so that none waits forever for it.
int report(const char* what, int code) {
  const neb::Comm& comm = neb::Comm::world();
  if (comm.distributed()) {
    std::fprintf(stderr, "nebula3d (rank %d of %d): %s\n", comm.rank(), comm.size(), what);
    std::fflush(stderr);
    comm.abort(code);
  }
  std::fprintf(stderr, "nebula3d: %s\n", what);
  return code;
}
}  // namespace

int main(int argc, char** argv) {
  try {
    neb::Comm::init(&argc, &argv);
  } catch (const std::exception& e) {
    return report(e.what(), 1);
  }
  const int rc = run_main(argc, argv);
  neb::Comm::finalize();
  return rc;
}

int run_main(int argc, char** argv) {
  CLI::App app;
  neb::cmd::make_app(app);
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
    return report(e.what(), 2);
  } catch (const neb::Interrupted& e) {
    const std::string line = std::string(e.what()) + (e.resumable() ? "; run the same command with --resume to continue" : "");
    return report(line.c_str(), 128 + e.signal());
  } catch (const neb::InputError& e) {
    return report(e.what(), 1);
  } catch (const std::bad_alloc&) {
    return report("not enough memory", 1);
  } catch (const std::exception& e) {
    return report((std::string("error: ") + e.what()).c_str(), 1);
  }
  return 0;
}
