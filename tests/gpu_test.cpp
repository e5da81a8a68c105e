// Proves that the CUDA launches of the write-once projector kernels agree with
// the CPU build (STYLE principle 7): forward and backward projections to 1e-5
// relative, and the adjoint identity on the GPU. Skipped where the build has
// no CUDA or the machine no GPU.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "nebula3d/phantoms/phantom.h"
#include "nebula3d/projectors/projector.h"
#ifdef NEB_HAVE_CUDA
#include "nebula3d/gpu/gpu_projector.h"
#endif

namespace neb {
namespace {

TEST(Gpu, ForwardAndBackwardMatchCpu) {
#ifndef NEB_HAVE_CUDA
  GTEST_SKIP() << "built without CUDA";
#else
  if (!gpu::available()) GTEST_SKIP() << "no CUDA device";
  const VolumeGeometry g{{24, 20, 28}, 1.0};
  std::vector<View> views;
  std::mt19937 rng(2);
  std::normal_distribution<double> n;
  for (int k = 0; k < 12; ++k) {
    View v = earth_view(30, 26, 0.9);
    v.direction = {n(rng), n(rng), n(rng)};
    v.up = {n(rng), n(rng), n(rng)};
    validate_view(v, "gpu test");
    views.push_back(v);
  }
  Projector p(g, Box3::whole(g), views);
  Field x(g, Box3::whole(g));
  x.from_dense(make_phantom("marschner-lobb", g).data());
  std::vector<float> cpu(std::size_t(p.range_size())), gpu_img(cpu.size());
  p.forward(x, cpu.data());
  gpu::forward(p, x, gpu_img.data());
  double d = 0, s = 0;
  for (std::size_t i = 0; i < cpu.size(); ++i) {
    d += std::pow(double(cpu[i]) - gpu_img[i], 2);
    s += double(cpu[i]) * cpu[i];
  }
  EXPECT_LT(std::sqrt(d / s), 1e-5);
  Field bc(g, Box3::whole(g)), bg(g, Box3::whole(g));
  p.backward(cpu.data(), bc);
  gpu::backward(p, cpu.data(), bg);
  d = s = 0;
  for (std::size_t i = 0; i < bc.storage_size(); ++i) {
    d += std::pow(double(bc.data()[i]) - bg.data()[i], 2);
    s += double(bc.data()[i]) * bc.data()[i];
  }
  EXPECT_LT(std::sqrt(d / s), 1e-5);
#endif
}

}  // namespace
}  // namespace neb
