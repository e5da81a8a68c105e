// Reconstruction jobs for the pipeline tests.
#pragma once
#include "nebula3d/schedule/reconstruct.h"
#include "nebula3d/symmetry/cameras.h"

namespace neb::test {

// An axial job of n³ voxels and `views` cameras of n² pixels (images to add).
inline ReconstructJob axial_job(int n, int views, double jitter) {
  CameraSetup cs;
  cs.symmetry = Symmetry::axial;
  cs.views = views;
  cs.jitter = jitter;
  cs.width = cs.height = n;
  ReconstructJob job;
  job.geometry = {{n, n, n}, 1.0};
  job.views = make_symmetry_views(cs);
  return job;
}

}  // namespace neb::test
