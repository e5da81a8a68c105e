#include "nebula3d/schedule/experiments.h"

#include "nebula3d/phantoms/phantom.h"
#include "nebula3d/projectors/projector.h"
#include "nebula3d/schedule/reconstruct.h"
#include "nebula3d/symmetry/abel.h"

namespace neb {

PhantomView phantom_earth_view(const std::string& phantom, const VolumeGeometry& g) {
  PhantomView out;
  out.truth = make_phantom(phantom, g);
  Field x(g, Box3::whole(g));
  x.from_dense(out.truth.data());
  const Projector earth(g, Box3::whole(g), {earth_view(g.size.x, g.size.y, g.voxel_size)});
  out.image = std::make_shared<std::vector<float>>(std::size_t(g.size.x) * g.size.y);
  earth.forward(x, out.image->data());
  return out;
}

ExperimentResult run_symmetric_experiment(const SymmetricExperiment& e) {
  const int n = e.size;
  const VolumeGeometry g{{n, n, n}, 1.0};
  const auto [truth, img] = phantom_earth_view(e.phantom, g);
  ReconstructJob job;
  job.geometry = g;
  CameraSetup cs;
  cs.symmetry = e.symmetry;
  cs.distribution = e.distribution;
  cs.views = e.views;
  cs.jitter = e.jitter;
  cs.width = cs.height = n;
  job.views = make_symmetry_views(cs);
  job.channel_images = {std::vector<std::shared_ptr<const std::vector<float>>>(job.views.size(), img)};
  job.options.iterations = e.iterations;
  job.options.inner = 0;
  job.tau.kind = e.symmetry == Symmetry::axial ? TauField::Kind::axial : TauField::Kind::radial;
  job.tau.value = e.tau_k;
  job.quiet = true;
  if (e.abel_start) {
    Image earth_image(n, n, 1);
    earth_image.data = *img;
    job.initial = [earth_image, e](int, Field& x) {
      if (e.symmetry == Symmetry::axial)
        axial_inversion(earth_image, 0.0, x);  // the phantoms' axis is +y
      else
        spherical_inversion(earth_image, x);
    };
  }
  Comm single;
  const BrickResult out = run_reconstruction(job, single);
  double err = 0, t = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    err += (double(out.data[i]) - truth[i]) * (double(out.data[i]) - truth[i]);
    t += double(truth[i]) * truth[i];
  }
  return {err / t, out.solver_seconds};
}

}  // namespace neb
