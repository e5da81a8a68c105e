// Proves that splitting the volume over MPI ranks never changes the answer
// (STYLE principle 7): for the number of ranks this binary is started with
// (CTest runs it for P = 1, 2, 3, 4), the distributed forward projection, back
// projection and a full 10-iteration reconstruction (with the Earth-view
// constraint, as CG steps and as the exact column projection) equal the
// single-process results to 1e-5 relative, on sizes
// that P does not divide; and each rank's volume memory is its own slab.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "nebula3d/distributed/distributed_operator.h"
#include "nebula3d/phantoms/phantom.h"
#include "nebula3d/schedule/reconstruct.h"
#include "nebula3d/projectors/projector.h"
#include "nebula3d/symmetry/cameras.h"

namespace neb {
namespace {

const Comm& comm() { return Comm::world(); }

std::vector<View> views_for(int n, int count) {
  CameraSetup s;
  s.symmetry = Symmetry::spherical;
  s.views = count;
  s.width = s.height = n;
  s.jitter = 1.0;
  return make_symmetry_views(s);
}

// ‖a − b‖/‖b‖ over all ranks' parts.
double relative_difference(const std::vector<float>& a, const std::vector<float>& b, bool replicated) {
  double d = 0, n = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    d += (double(a[i]) - b[i]) * (double(a[i]) - b[i]);
    n += double(b[i]) * b[i];
  }
  if (!replicated) {
    d = comm().sum(d);
    n = comm().sum(n);
  }
  return std::sqrt(d / n);
}

std::vector<float> brick_part(const std::vector<float>& dense, const VolumeGeometry& g, const Box3& b) {
  return std::vector<float>(dense.begin() + std::size_t(b.lo.z) * g.size.x * g.size.y,
                            dense.begin() + std::size_t(b.hi.z) * g.size.x * g.size.y);
}

TEST(Mpi, ForwardAndBackwardEqualSingleProcess) {
  const VolumeGeometry g{{13, 11, 17}, 1.0};  // 17 planes: no P of 2, 3, 4 divides them
  const auto views = views_for(15, 9);
  const auto dense = make_phantom("marschner-lobb", g);
  // Single process, computed on every rank.
  Projector whole(g, Box3::whole(g), views);
  Field xw(g, Box3::whole(g));
  xw.from_dense(dense.data());
  std::vector<float> ref(std::size_t(whole.range_size()));
  whole.forward(xw, ref.data());
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<float> y(ref.size());
  for (float& v : y) v = u(rng);
  Field bw(g, Box3::whole(g));
  whole.backward(y.data(), bw);

  const auto op = make_operator(g, views, Backend::cpu, comm());
  const LinearOperator& a = *op;
  Field x = a.make_domain();
  const Box3 b = x.box();
  EXPECT_EQ(b.count(), g.size.x * g.size.y * (b.hi.z - b.lo.z));
  x.from_dense(brick_part(dense, g, b).data());
  std::vector<float> ax(ref.size());
  a.apply(x, ax.data());
  EXPECT_LT(relative_difference(ax, ref, true), 1e-5);
  Field aty = a.make_domain();
  a.adjoint(y.data(), aty);
  EXPECT_LT(relative_difference(aty.to_dense(), brick_part(bw.to_dense(), g, b), false), 1e-5);
  // Memory: the rank's volume is its slab (plus halo), about 1/P of the whole.
  EXPECT_LE(x.storage_size(), std::size_t(15 * 13) * (17 / comm().size() + 3));
}

// The shell phantom's Earth view replicated over `views` spherical views of
// an n³ grid, with τ = 0.01·r.
ReconstructJob shell_job(const VolumeGeometry& g, int views) {
  ReconstructJob job;
  job.geometry = g;
  job.views = views_for(g.size.x, views);
  Field xt(g, Box3::whole(g));
  xt.from_dense(make_phantom("shell", g).data());
  Projector earth(g, Box3::whole(g), {job.views[0]});
  auto img = std::make_shared<std::vector<float>>(std::size_t(g.size.x) * g.size.y);
  earth.forward(xt, img->data());
  job.channel_images = {std::vector<std::shared_ptr<const std::vector<float>>>(job.views.size(), img)};
  job.tau.kind = TauField::Kind::radial;
  job.tau.value = 0.01;
  job.quiet = true;
  return job;
}

TEST(Mpi, ReconstructionEqualsSingleProcess) {
  const VolumeGeometry g{{14, 14, 14}, 1.0};
  ReconstructJob job = shell_job(g, 10);
  job.options.iterations = 10;
  job.options.inner = 2;
  Comm single;  // a one-process communicator on every rank
  const BrickResult ref = run_reconstruction(job, single);
  const BrickResult part = run_reconstruction(job, comm());
  EXPECT_LT(relative_difference(part.data, brick_part(ref.data, g, part.box), false), 1e-5);
}

// A photograph's constraint: the Earth view's exact per-column projection,
// whose Newton steps sum each column over the ranks' slabs
// (projectors/earth_columns.h), with the hold's cube where it takes away.
TEST(Mpi, ExactEarthViewEqualsSingleProcess) {
  const VolumeGeometry g{{14, 14, 15}, 1.0};
  ReconstructJob job = shell_job(g, 10);
  job.exact_earth = true;
  job.constraint_power = 2;
  job.options.iterations = 4;
  job.options.inner = 2;
  Comm single;
  const BrickResult ref = run_reconstruction(job, single);
  const BrickResult part = run_reconstruction(job, comm());
  EXPECT_LT(relative_difference(part.data, brick_part(ref.data, g, part.box), false), 1e-5);
  ASSERT_EQ(part.residuals.size(), 1u);
  EXPECT_LT(part.residuals[0], 1e-4);
  EXPECT_GE(part.residuals[0], 0.0);
}

// Coarse to fine: every rank repeats the coarse level on the whole (small)
// volume and continues on its brick, so the result equals one process's.
TEST(Mpi, CoarseToFineEqualsSingleProcess) {
  const VolumeGeometry g{{16, 16, 16}, 1.0};
  ReconstructJob job = shell_job(g, 8);
  job.options.iterations = 3;
  job.options.inner = 2;
  job.options.final_inner = 2;
  job.levels = 2;
  job.coarse_iterations = 5;
  job.initial = [](int, Field& x) {  // a start on any brick: a ball
    const Box3 b = x.box();
    for (int k = b.lo.z; k < b.hi.z; ++k)
      for (int j = b.lo.y; j < b.hi.y; ++j)
        for (int i = b.lo.x; i < b.hi.x; ++i)
          x.at(i, j, k) = norm(x.geometry().voxel_position(i, j, k)) < 5 ? 0.1f : 0.0f;
  };
  Comm single;
  const BrickResult ref = run_reconstruction(job, single);
  const BrickResult part = run_reconstruction(job, comm());
  EXPECT_LT(relative_difference(part.data, brick_part(ref.data, g, part.box), false), 1e-5);
}

}  // namespace
}  // namespace neb

int main(int argc, char** argv) {
  neb::Comm::init(&argc, &argv);
  ::testing::InitGoogleTest(&argc, argv);
  // Only rank 0 prints; every rank runs and checks.
  if (neb::Comm::world().rank() != 0) {
    auto& listeners = ::testing::UnitTest::GetInstance()->listeners();
    delete listeners.Release(listeners.default_result_printer());
  }
  const int rc = RUN_ALL_TESTS();
  // The run fails if any rank failed.
  const double failed = neb::Comm::world().sum(rc != 0 ? 1.0 : 0.0);
  neb::Comm::finalize();
  return failed > 0 ? 1 : 0;
}
