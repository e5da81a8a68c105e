#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <type_traits>
#include <variant>

#include "nebula3d/cmd/commands.h"
#include "nebula3d/core/error.h"
#include "nebula3d/core/interrupt.h"
#include "nebula3d/distributed/comm.h"
#include "nebula3d/io/atomic_file.h"
#include "nebula3d/io/volume_io.h"
#include "nebula3d/schedule/ensemble.h"
#include "nebula3d/schedule/jobs.h"
#include "nebula3d/schedule/reconstruction.h"

namespace neb::cmd {

namespace {

// The options' checks that concern the output file; the rest is the
// library's (schedule/reconstruction.h).
void run(const ReconstructionOptions& o) {
  const Comm& comm = Comm::world();
  install_interrupt_handlers();
  if (const char* f = std::getenv("NEB_TEST_FAIL_RANK"); f && std::atoi(f) == comm.rank() && comm.distributed())
    fail("failure injected for a test (NEB_TEST_FAIL_RANK)");
  require(!o.out.empty(), "-o OUT is required");
  check_writable(o.out);
  if (o.ensemble > 0) check_writable(ensemble_std_path(o.out));
  require_volume_extension(o.out);
  require(!comm.distributed() || lower_extension(o.out) == ".nrrd", "an MPI run writes NRRD volumes: use -o OUT.nrrd");
  ReconstructionOutput r;
  EnsembleOutput e;
  if (o.ensemble > 0) {
    e = reconstruct_ensemble(o, comm);
    r = std::move(e.mean);
  } else {
    r = reconstruct(o, comm);
  }
  VolumeWriteOptions wo;
  wo.fits_cards = std::move(r.fits_cards);
  wo.compress = o.compress;
  if (o.ensemble > 0) {
    // The std beside OUT, written first, so that OUT appears only when both are.
    write_bricks(ensemble_std_path(o.out), std::move(e.std), comm, wo);
  }
  const auto t_write = std::chrono::steady_clock::now();
  const int channels = r.part.channels;
  const double solver_seconds = r.part.solver_seconds;
  write_bricks(o.out, std::move(r.part), comm, wo);
  const double write_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_write).count();
  // The result is safe on disk: the checkpoints are spent.
  remove_checkpoints(checkpoint_base(o), channels, comm);
  if (!o.quiet && comm.rank() == 0)
    std::fprintf(stderr, "wrote %s (prepare %.2f s, solve %.2f s, write %.2f s)\n", o.out.c_str(), r.prepare_seconds,
                 solver_seconds, write_seconds);
}

// The flags of `reconstruct`, bound to *opt: the library's table
// (schedule/options.h), in its order.
void add_reconstruct_options(CLI::App* sub, const std::shared_ptr<ReconstructionOptions>& opt) {
  sub->option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  for (const OptionSpec& spec : reconstruction_option_specs()) {
    std::visit(
        [&](auto member) {
          auto& field = (*opt).*member;
          if constexpr (std::is_same_v<std::remove_reference_t<decltype(field)>, bool>) {
            sub->add_flag(spec.flags, field, spec.help);
          } else {
            CLI::Option* o = sub->add_option(spec.flags, field, spec.help);
            if (spec.show_default) o->capture_default_str();
          }
        },
        spec.field);
  }
}

}  // namespace

void add_reconstruct(CLI::App& app) {
  auto opt = std::make_shared<ReconstructionOptions>();
  CLI::App* sub = app.add_subcommand("reconstruct", "Reconstruct a 3D emission volume from one image (or a views file)");
  add_reconstruct_options(sub, opt);
  sub->callback([opt] { run(*opt); });
}

}  // namespace neb::cmd
