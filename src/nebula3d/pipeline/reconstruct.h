// A whole reconstruction job, shared by `reconstruct IMAGE` (symmetry views)
// and `reconstruct --views-file` (general tomography): checks memory, runs
// FISTA per colour channel with progress and logs, and assembles the volume.
#pragma once
#include <string>
#include <vector>

#include "nebula3d/io/volume_io.h"
#include "nebula3d/solvers/fista.h"

namespace neb {

struct ReconstructJob {
  VolumeGeometry geometry;
  std::vector<View> views;
  // Per channel, per view: the image data (views may share a buffer).
  std::vector<std::vector<std::shared_ptr<const std::vector<float>>>> channel_images;
  TauField tau;
  FistaOptions options;
  bool quiet = false;
  std::string log_json;  // path; empty: none
};

// Memory the job will need, in bytes, and what is available (MemAvailable).
std::uint64_t job_memory_bytes(const ReconstructJob& job);
std::uint64_t available_memory_bytes();

Volume run_reconstruction(const ReconstructJob& job);

// FNV-1a fingerprint of the problem (geometry, views, data, τ, options that
// change the iterates), to refuse resuming another problem's checkpoint.
std::uint64_t problem_fingerprint(const ReconstructJob& job, int channel);

}  // namespace neb
