// One reconstruction run's rules in one place (issue #24): the options of
// `nebula3d reconstruct` (schedule/options.h), how they become a job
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
#include "nebula3d/schedule/options.h"
#include "nebula3d/schedule/reconstruct.h"

namespace neb {

// A photograph in memory (Python) instead of the file o.image: linear
// values, rows top first, and its FITS header cards when it came from one
// (an astropy HDU), whose WCS the output keeps.
struct PhotoInMemory {
  std::shared_ptr<const Image> pixels;
  std::vector<std::string> header_cards;
};

struct ReconstructionOutput {
  BrickResult part;                       // this process's brick, header keys, residuals and levels
  std::vector<std::string> fits_cards;    // the input's WCS, resampled (FITS input)
  double prepare_seconds = 0;
};

// One run (issue #24): constructed from the options (and the photograph in
// memory, when given), it prepares the
// photograph or reads the views file, sets the cameras, τ and the schedule,
// and checks the memory, throwing InputError on bad options or input before
// any long work. Then run() steps it level by level (schedule/reconstruct.h),
// and finish() runs the rest and returns the result.
class Reconstruction {
 public:
  explicit Reconstruction(const ReconstructionOptions& o, const Comm& comm = Comm::world(),
                          const PhotoInMemory& photo = {});
  ~Reconstruction();
  Reconstruction(const Reconstruction&) = delete;  // the run refers to the job
  Reconstruction& operator=(const Reconstruction&) = delete;
  const ReconstructJob& job() const { return job_; }
  ScheduledRun& run() { return *run_; }
  ReconstructionOutput finish();  // once

 private:
  ReconstructJob job_;
  std::vector<std::string> fits_cards_;
  std::vector<std::pair<std::string, std::string>> keys_;
  double prepare_seconds_ = 0;
  std::unique_ptr<ScheduledRun> run_;
};

// Reconstruction(o, comm, photo).finish().
ReconstructionOutput reconstruct(const ReconstructionOptions& o, const Comm& comm = Comm::world(),
                                 const PhotoInMemory& photo = {});

// Where the checkpoints go: o.checkpoint, else OUT.checkpoint, else none ("").
std::string checkpoint_base(const ReconstructionOptions& o);

}  // namespace neb
