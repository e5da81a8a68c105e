// Validation experiments shared by the tests and the validation programs:
// an exactly symmetric phantom projected into its Earth view alone and
// reconstructed with the matching symmetry setup (docs/validation.md).
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "nebula3d/symmetry/cameras.h"

namespace neb {

// A phantom of g (experiments use n³ voxels of size 1) and its Earth view
// (n × n pixels of the voxel size), projected exactly.
struct PhantomView {
  std::vector<float> truth;                    // dense, x fastest
  std::shared_ptr<std::vector<float>> image;   // the Earth view
};
PhantomView phantom_earth_view(const std::string& phantom, const VolumeGeometry& g);

struct SymmetricExperiment {
  std::string phantom = "bipolar";
  Symmetry symmetry = Symmetry::axial;
  Distribution distribution = Distribution::uniform;
  int size = 32, views = 32, iterations = 40;
  double jitter = 0, tau_k = 0;  // τ = K·r (r to the axis or the centre)
  bool abel_start = false;       // FISTA starts from the symmetric inversion (0 iterations: it alone)
};

struct ExperimentResult {
  double relative_squared_error = 0;  // ‖x − x′‖²/‖x‖²
  double seconds = 0;
};

ExperimentResult run_symmetric_experiment(const SymmetricExperiment& e);

}  // namespace neb
