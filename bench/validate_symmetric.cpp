// Issue validation: an exactly symmetric phantom projected into the Earth
// view alone and reconstructed with the symmetry setup. Prints the relative
// squared error ‖x − x′‖²/‖x‖².
// Usage: validate_symmetric PHANTOM axial|spherical N VIEWS ITERATIONS JITTER TAU_K [random|uniform] [abel|zero]
#include <cstdio>
#include <cstdlib>
#include <string>

#include "nebula3d/schedule/experiments.h"

int main(int argc, char** argv) {
  using namespace neb;
  if (argc < 8) {
    std::fprintf(stderr,
                 "usage: validate_symmetric PHANTOM axial|spherical N VIEWS ITERATIONS JITTER TAU_K [random|uniform] "
                 "[abel|zero]\n");
    return 2;
  }
  SymmetricExperiment e;
  e.phantom = argv[1];
  e.symmetry = parse_symmetry(argv[2]);
  e.size = std::atoi(argv[3]);
  e.views = std::atoi(argv[4]);
  e.iterations = std::atoi(argv[5]);
  e.jitter = std::atof(argv[6]);
  e.tau_k = std::atof(argv[7]);
  if (argc > 8) e.distribution = parse_distribution(argv[8]);
  e.abel_start = argc > 9 && std::string(argv[9]) == "abel";
  const ExperimentResult r = run_symmetric_experiment(e);
  std::printf("%s %s N=%d views=%d iterations=%d jitter=%g tau=r*%g %s, start %s: relative squared error %.4g "
              "(%.2f s)\n",
              argv[1], argv[2], e.size, e.views, e.iterations, e.jitter, e.tau_k,
              e.distribution == Distribution::random ? "random" : "uniform", e.abel_start ? "abel" : "zero",
              r.relative_squared_error, r.seconds);
}
