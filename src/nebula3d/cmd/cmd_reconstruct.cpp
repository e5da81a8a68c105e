#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "nebula3d/cmd/commands.h"
#include "nebula3d/core/error.h"
#include "nebula3d/core/interrupt.h"
#include "nebula3d/distributed/comm.h"
#include "nebula3d/io/atomic_file.h"
#include "nebula3d/io/volume_io.h"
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
  require_volume_extension(o.out);
  require(!comm.distributed() || lower_extension(o.out) == ".nrrd", "an MPI run writes NRRD volumes: use -o OUT.nrrd");
  ReconstructionOutput r = reconstruct(o, comm);
  VolumeWriteOptions wo;
  wo.fits_cards = std::move(r.fits_cards);
  wo.compress = o.compress;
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

// The flags of `reconstruct`, bound to *opt (the command's table, and the
// one Python's keywords are parsed with).
void add_reconstruct_options(CLI::App* sub, const std::shared_ptr<ReconstructionOptions>& opt) {
  sub->option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  sub->add_option("image", opt->image, "input image (.png, .jpg, .tif, .fits)");
  sub->add_option("-o,--output", opt->out, "output volume (.nrrd, .fits, .vti, .vdb, .rawvolume)");
  sub->add_option("--config", opt->config, "TOML file with any of these options (flags override it)");
  sub->add_option("--views-file", opt->views_file, "general tomography: views and images from a views file");
  sub->add_option("--symmetry", opt->symmetry, "axial or spherical")->capture_default_str();
  sub->add_option("--axis-angle", opt->axis_angle, "axial: degrees counter-clockwise from image up, or 'auto'")
      ->capture_default_str();
  sub->add_option("--views", opt->views, "number of virtual cameras")->capture_default_str();
  sub->add_option("--size", opt->size, "volume edge N (N³ voxels), or auto: the nebula's region in pixels, rounded up to 16")
      ->capture_default_str();
  sub->add_option("--max-size", opt->max_size, "the largest N that --size auto takes")->capture_default_str();
  sub->add_option("--solve-size", opt->solve_size,
                  "photographs: FISTA runs at this edge and the N³ volume is its correction on the symmetric "
                  "inversion at N, held to the Earth view (0: FISTA at N)")
      ->capture_default_str();
  sub->add_option("--iterations", opt->iterations, "outer FISTA iterations at the solve size (default 6 for a photograph, 1 for a views file; 0: the symmetric inversion held to the Earth view; with --inner 0, the inversion alone)");
  sub->add_option("--levels", opt->levels, "coarse to fine: levels in all (1: the full size only), or auto")
      ->capture_default_str();
  sub->add_option("--coarse-iterations", opt->coarse_iterations, "FISTA iterations at each coarser level")
      ->capture_default_str();
  sub->add_option("--init", opt->init, "FISTA's start: abel (the symmetric inversion) or zero")->capture_default_str();
  sub->add_option("--inner", opt->inner, "Earth-view constraint iterations (0: none)")->capture_default_str();
  sub->add_option("--final-inner", opt->final_inner, "extra Earth-view constraint iterations after the last one (default 2 for a photograph, 8 for a views file)");
  sub->add_option("--cg-steps", opt->cg_steps, "CG steps per constraint iteration")->capture_default_str();
  sub->add_option("--tau", opt->tau, "number, r*K, a volume file, or auto")->capture_default_str();
  sub->add_option("--tau-scale", opt->tau_scale, "auto tau: tau at the edge as a fraction of max 2A'b")
      ->capture_default_str();
  sub->add_option("--jitter", opt->jitter, "axial: axis tilt in degrees (default 4); spherical: centre shift in voxels (default 0)");
  sub->add_option("--distribution", opt->distribution, "random or uniform")->capture_default_str();
  sub->add_option("--seed", opt->seed, "random seed")->capture_default_str();
  sub->add_option("--save-views", opt->save_views, "write the virtual cameras as a views file");
  sub->add_option("--centre,--center", opt->centre, "symmetry centre X,Y in input pixels (default: estimated)");
  sub->add_option("--crop", opt->crop, "auto (frame the nebula), none (the whole image) or X0,Y0,X1,Y1")
      ->capture_default_str();
  sub->add_option("--channels", opt->channels, "rgb (default for colour input) or luma")->capture_default_str();
  sub->add_flag("--compress", opt->compress, "smaller files: NRRD as gzip (lossless), OpenVDB with half floats");
  sub->add_flag("--keep-stars", opt->keep_stars, "leave point sources (stars) in the image");
  sub->add_option("--saturation", opt->saturation,
                  "mask pixels at or above this level in any channel (linear values as read; 0: none)");
  sub->add_flag("--linear", opt->linear, "take 8/16-bit values as linear instead of decoding sRGB");
  sub->add_flag("--no-background", opt->no_background, "keep the sky background");
  sub->add_option("--tolerance", opt->tolerance, "stop when the relative change of x falls below")->capture_default_str();
  sub->add_option("--log-json", opt->log_json, "write the per-iteration log as JSON");
  sub->add_option("--checkpoint", opt->checkpoint, "checkpoint file (written atomically)");
  sub->add_option("--checkpoint-every", opt->checkpoint_every, "iterations between checkpoints")->capture_default_str();
  sub->add_flag("--resume", opt->resume, "continue from --checkpoint (default OUT.checkpoint, written when a signal stops the run) if it exists");
  add_backend_option(sub, opt->backend);
  sub->add_flag("-q,--quiet", opt->quiet, "no progress output");
}

}  // namespace

void add_reconstruct(CLI::App& app) {
  auto opt = std::make_shared<ReconstructionOptions>();
  CLI::App* sub = app.add_subcommand("reconstruct", "Reconstruct a 3D emission volume from one image (or a views file)");
  add_reconstruct_options(sub, opt);
  sub->callback([opt] { run(*opt); });
}

ReconstructionOptions parse_reconstruct_options(const std::vector<std::string>& flags) {
  auto opt = std::make_shared<ReconstructionOptions>();
  CLI::App app;
  add_reconstruct_options(app.add_subcommand("reconstruct"), opt);
  std::vector<std::string> rev(flags.rbegin(), flags.rend());  // CLI11 takes them reversed
  rev.push_back("reconstruct");
  app.parse(rev);
  return *opt;
}

}  // namespace neb::cmd
