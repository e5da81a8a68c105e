// Issue validation: an exactly symmetric phantom projected into the Earth
// view alone and reconstructed with the symmetry setup. Prints the relative
// squared error ‖x − x′‖²/‖x‖².
// Usage: validate_symmetric PHANTOM axial|spherical N VIEWS ITERATIONS JITTER TAU_K [random]
#include <cstdio>
#include <cstdlib>
#include <string>

#include "nebula3d/phantoms/phantom.h"
#include "nebula3d/pipeline/reconstruct.h"
#include "nebula3d/symmetry/cameras.h"

int main(int argc, char** argv) {
  using namespace neb;
  if (argc < 8) {
    std::fprintf(stderr, "usage: validate_symmetric PHANTOM axial|spherical N VIEWS ITERATIONS JITTER TAU_K [random]\n");
    return 2;
  }
  const std::string phantom = argv[1];
  const Symmetry sym = parse_symmetry(argv[2]);
  const int n = std::atoi(argv[3]), views = std::atoi(argv[4]), iterations = std::atoi(argv[5]);
  const double jitter = std::atof(argv[6]), k = std::atof(argv[7]);
  VolumeGeometry g{{n, n, n}, 1.0};
  const auto truth = make_phantom(phantom, g);
  Field xt(g, Box3::whole(g));
  xt.from_dense(truth.data());
  Projector earth(g, Box3::whole(g), {earth_view(n, n, 1.0)});
  auto img = std::make_shared<std::vector<float>>(std::size_t(n) * n);
  earth.forward(xt, img->data());
  ReconstructJob job;
  job.geometry = g;
  CameraSetup cs;
  cs.symmetry = sym;
  cs.distribution = argc > 8 ? Distribution::random : Distribution::uniform;
  cs.views = views;
  cs.jitter = jitter;
  cs.width = cs.height = n;
  job.views = make_symmetry_views(cs);
  job.channel_images = {std::vector<std::shared_ptr<const std::vector<float>>>(job.views.size(), img)};
  job.options.iterations = iterations;
  job.options.inner = 0;
  job.tau.kind = sym == Symmetry::axial ? TauField::Kind::axial : TauField::Kind::radial;
  job.tau.value = k;
  job.quiet = true;
  const BrickResult out = run_reconstruction(job);
  double e = 0, t = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    e += (double(out.data[i]) - truth[i]) * (double(out.data[i]) - truth[i]);
    t += double(truth[i]) * truth[i];
  }
  std::printf("%s %s N=%d views=%d iterations=%d jitter=%g tau=r*%g %s: relative squared error %.4g (%.1f s)\n",
              phantom.c_str(), argv[2], n, views, iterations, jitter, k, argc > 8 ? "random" : "uniform", e / t,
              out.solver_seconds);
}
