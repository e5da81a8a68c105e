// One suite for every backend present (issue #14, mitsuba-style variants):
// each case runs on the CPU brick operator, on the CPU behind the compositing
// decorator (DistributedOperator over one process), and on the same two with
// CUDA; the CUDA variants skip with their reason where the build has no CUDA
// or the machine no device. The cases: chord lengths through a constant
// volume, the adjoint identity, bricks whose projections sum to the whole,
// equality with the CPU projector (1e-5 relative), renders equal to the CPU's,
// and the backend choice itself (auto, and cuda without a device).
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "nebula3d/core/error.h"
#include "nebula3d/distributed/backend.h"
#include "nebula3d/projectors/projector.h"
#include "nebula3d/distributed/distributed_operator.h"
#include "nebula3d/gpu/cuda.h"
#include "nebula3d/phantoms/phantom.h"
#include "nebula3d/render/render.h"
#include "test_views.h"

namespace neb {
namespace {

struct Variant {
  std::string name;
  Backend backend;
  bool composited;  // behind DistributedOperator
};

void PrintTo(const Variant& v, std::ostream* os) { *os << v.name; }

const Comm& one_process() {
  static const Comm c;
  return c;
}

class BackendSuite : public ::testing::TestWithParam<Variant> {
 protected:
  void SetUp() override {
    if (GetParam().backend == Backend::cuda) {
      if (!gpu::compiled()) GTEST_SKIP() << "built without CUDA";
      if (gpu::devices().empty()) GTEST_SKIP() << "no CUDA device: " << gpu::no_device_reason();
    }
  }
  std::unique_ptr<LinearOperator> op(const VolumeGeometry& g, const Box3& brick, const std::vector<View>& views) const {
    auto a = make_brick_operator(g, brick, views, GetParam().backend);
    if (!GetParam().composited) return a;
    return std::make_unique<DistributedOperator>(std::move(a), one_process());
  }
  std::unique_ptr<LinearOperator> op(const VolumeGeometry& g, const std::vector<View>& views) const {
    return op(g, Box3::whole(g), views);
  }
};

using test::make_view;

std::vector<View> random_views(int n, int w, int h, double s, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<View> out;
  for (int k = 0; k < n; ++k) out.push_back(test::random_view(rng, w, h, s));
  return out;
}

double relative_difference(const float* a, const float* b, std::size_t n) {
  double d = 0, s = 0;
  for (std::size_t i = 0; i < n; ++i) {
    d += std::pow(double(a[i]) - b[i], 2);
    s += double(b[i]) * b[i];
  }
  return std::sqrt(d / std::max(s, 1e-300));
}

TEST_P(BackendSuite, ChordLengthsOfConstantVolume) {
  // For v ≡ 1 the field is 1 on the hull of the centres and ramps to 0 over
  // one voxel outside, so a ray through the two z faces integrates to the
  // slab's chord N_z·h/|d_z| exactly.
  const VolumeGeometry g{{20, 24, 28}, 0.5};
  const std::vector<View> views = {make_view({0, 0, -1}, {0, 1, 0}, 8, 8, 1.0),
                                   make_view({0.1, 0.2, -1}, {0, 1, 0}, 6, 6, 0.5)};
  const auto a = op(g, views);
  Field x = a->make_domain();
  x.fill(1.0f);
  std::vector<float> y(std::size_t(a->range_size()));
  a->apply(x, y.data());
  const Vec3 d1 = normalized(Vec3{0.1, 0.2, -1});
  for (int i = 0; i < 64; ++i) EXPECT_NEAR(y[i], 28 * 0.5, 1e-4) << "axis-aligned pixel " << i;
  for (int i = 64; i < 100; ++i) EXPECT_NEAR(y[i], 28 * 0.5 / std::abs(d1.z), 1e-4) << "oblique pixel " << i - 64;
}

TEST_P(BackendSuite, AdjointIdentity) {
  const VolumeGeometry g{{17, 13, 11}, 0.8};
  const auto a = op(g, random_views(7, 19, 15, 0.9, 3));
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0, 1);
  Field x = a->make_domain(), aty = a->make_domain();
  // Drawn in one thread (for_each_row runs rows in parallel, and one engine
  // shared by them raced: UBSan saw its state index run past 624).
  std::vector<float> dense(std::size_t(x.box().count()));
  for (float& v : dense) v = u(rng);
  x.from_dense(dense.data());
  std::vector<float> ax(std::size_t(a->range_size())), y(ax.size());
  for (float& v : y) v = u(rng);
  a->apply(x, ax.data());
  a->adjoint(y.data(), aty);
  double lhs = 0, rhs = 0;
  for (std::size_t i = 0; i < y.size(); ++i) lhs += double(ax[i]) * y[i];
  for (std::size_t i = 0; i < x.storage_size(); ++i) rhs += double(x.data()[i]) * aty.data()[i];
  EXPECT_NEAR(lhs / rhs, 1.0, 1e-5);
}

TEST_P(BackendSuite, BrickProjectionsSumToTheWhole) {
  const VolumeGeometry g{{15, 12, 19}, 1.0};
  const std::vector<View> views = random_views(5, 21, 17, 1.1, 7);
  const std::vector<float> dense = make_phantom("marschner-lobb", g);
  const auto whole = op(g, views);
  Field xw = whole->make_domain();
  xw.from_dense(dense.data());
  std::vector<float> ref(std::size_t(whole->range_size())), sum(ref.size(), 0.0f), part(ref.size());
  whole->apply(xw, ref.data());
  for (int r = 0; r < 3; ++r) {
    const Box3 b = brick_of(g, r, 3);
    const auto a = op(g, b, views);
    Field x = a->make_domain();
    std::vector<float> sub;
    for (int k = b.lo.z; k < b.hi.z; ++k)
      for (int j = b.lo.y; j < b.hi.y; ++j)
        for (int i = b.lo.x; i < b.hi.x; ++i) sub.push_back(dense[i + std::size_t(g.size.x) * (j + g.size.y * k)]);
    x.from_dense(sub.data());
    a->apply(x, part.data());
    for (std::size_t i = 0; i < sum.size(); ++i) sum[i] += part[i];
  }
  EXPECT_LT(relative_difference(sum.data(), ref.data(), ref.size()), 1e-5);
}

TEST_P(BackendSuite, EqualsTheCpuProjector) {
  const VolumeGeometry g{{24, 20, 28}, 1.0};
  const std::vector<View> views = random_views(12, 30, 26, 0.9, 2);
  const Projector cpu(g, Box3::whole(g), views);
  const auto a = op(g, views);
  Field x = a->make_domain();
  x.from_dense(make_phantom("marschner-lobb", g).data());
  std::vector<float> ref(std::size_t(cpu.range_size())), got(ref.size());
  cpu.forward(x, ref.data());
  a->apply(x, got.data());
  EXPECT_LT(relative_difference(got.data(), ref.data(), ref.size()), 1e-5);
  Field bref = a->make_domain(), bgot = a->make_domain();
  cpu.backward(ref.data(), bref);
  a->adjoint(ref.data(), bgot);
  EXPECT_LT(relative_difference(bgot.data(), bref.data(), bref.storage_size()), 1e-5);
}

Volume test_volume() {
  Volume v;
  v.geometry = {{20, 20, 20}, 1.0};
  v.channels = 1;
  v.data = make_phantom("marschner-lobb", v.geometry);
  return v;
}

TEST_P(BackendSuite, RenderKernelEqualsTheProjector) {
  // An orthographic emission render goes through the projector; with a
  // vanishing absorption it goes through the render kernel's own rays and
  // walk (render_kernel.h) instead. Both are the exact line integral.
  if (GetParam().composited) GTEST_SKIP() << "renders use the brick operator alone";
  const Renderer r(test_volume(), GetParam().backend);
  RenderOptions o;
  o.camera.azimuth = 30;
  o.camera.elevation = 20;
  o.camera.width = 40;
  o.camera.height = 32;
  const Image projected = r.render(o);
  o.absorption = 1e-9;
  const Image walked = r.render(o);
  EXPECT_LT(relative_difference(walked.data.data(), projected.data.data(), projected.data.size()), 1e-5);
}

TEST_P(BackendSuite, RendersEqualTheCpuRender) {
  if (GetParam().composited) GTEST_SKIP() << "renders use the brick operator alone";
  if (GetParam().backend == Backend::cpu) GTEST_SKIP() << "the CPU render is the reference";
  const Volume v = test_volume();
  const Renderer cpu(v, Backend::cpu), other(v, GetParam().backend);
  for (const Projection p : {Projection::orthographic, Projection::perspective, Projection::fisheye}) {
    RenderOptions o;
    o.camera.projection = p;
    o.camera.azimuth = 30;
    o.camera.elevation = 20;
    o.camera.width = 40;
    o.camera.height = 32;
    o.absorption = 0.05;
    const Image a = cpu.render(o), b = other.render(o);
    EXPECT_LT(relative_difference(b.data.data(), a.data.data(), a.data.size()), 1e-5) << "projection " << int(p);
  }
}

INSTANTIATE_TEST_SUITE_P(Backends, BackendSuite,
                         ::testing::Values(Variant{"cpu", Backend::cpu, false}, Variant{"cpu_composited", Backend::cpu, true},
                                           Variant{"cuda", Backend::cuda, false},
                                           Variant{"cuda_composited", Backend::cuda, true}),
                         [](const ::testing::TestParamInfo<Variant>& i) { return i.param.name; });

TEST(BackendChoice, ParsesTheThreeNames) {
  EXPECT_EQ(parse_backend("auto"), Backend::automatic);
  EXPECT_EQ(parse_backend("cpu"), Backend::cpu);
  EXPECT_EQ(parse_backend("cuda"), Backend::cuda);
  EXPECT_THROW(parse_backend("gpu"), InputError);
}

TEST(BackendChoice, AutoTakesTheCpuWithoutADeviceAndCudaFailsInOneLine) {
  if (!gpu::devices().empty()) GTEST_SKIP() << "a CUDA device is present: auto takes it";
  EXPECT_EQ(resolve_backend(Backend::automatic), Backend::cpu);
  try {
    resolve_backend(Backend::cuda);
    FAIL() << "--backend cuda without a device must fail";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.find('\n'), std::string::npos);
    EXPECT_NE(m.find(gpu::compiled() ? "no CUDA device found" : "no CUDA backend"), std::string::npos) << m;
  }
}

}  // namespace
}  // namespace neb
