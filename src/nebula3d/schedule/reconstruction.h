// One reconstruction run's rules in one place (issue #24): the options of
// `nebula3d reconstruct` with every default, how they become a job
// (schedule/jobs.h: a photograph's preparation and cameras, or a views
// file), τ, the schedule of levels, and the run (schedule/reconstruct.h).
// The command and Python's reconstruct only fill the options and write or
// return the result.
//
// Test: python/test_nebula3d.py test_reconstruct_from_numpy_equals_cli_on_fits
// (in memory, no file written) and cli_test.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "nebula3d/core/image.h"
#include "nebula3d/distributed/comm.h"
#include "nebula3d/schedule/reconstruct.h"

namespace neb {

// The CLI's options (cmd/cmd_reconstruct.cpp names each flag), defaults
// included. `out` only names the default checkpoint (OUT.checkpoint); with
// neither out nor checkpoint, no checkpoint is written.
struct ReconstructionOptions {
  std::string image, out, views_file, save_views, log_json, checkpoint, config;
  std::string symmetry = "axial", axis_angle = "0", distribution = "random", tau = "auto", channels = "auto";
  std::string centre, crop = "auto", init = "abel", levels = "auto", backend = "auto", size = "auto";
  int views = 128, max_size = 512, solve_size = 64, iterations = -1, inner = 2, checkpoint_every = 5, cg_steps = 4;
  int coarse_iterations = 6, final_inner = -1;
  double jitter = -1, tolerance = 0, tau_scale = 0.02, saturation = 0;
  std::uint64_t seed = 1;
  bool compress = false, keep_stars = false, linear = false, no_background = false, resume = false, quiet = false;
};

struct ReconstructionOutput {
  BrickResult part;                       // this process's brick, header keys included
  std::vector<std::string> fits_cards;    // the input's WCS, resampled (FITS input)
  double prepare_seconds = 0;
};

// The run. `pixels`, when given, is the photograph in memory (linear values,
// rows top first) instead of the file o.image. Throws InputError on bad
// options or input, before any long work.
ReconstructionOutput reconstruct(const ReconstructionOptions& o, const Comm& comm = Comm::world(),
                                 std::shared_ptr<const Image> pixels = nullptr);

// Where the checkpoints go: o.checkpoint, else OUT.checkpoint, else none ("").
std::string checkpoint_base(const ReconstructionOptions& o);

}  // namespace neb
