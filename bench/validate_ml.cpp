// Validation of paper Fig. 12: Marschner–Lobb N³ from N views evenly spread
// over 180° about the up axis, projections by the forward projector; prints
// the relative squared error e = ‖x − x′‖²/‖x‖² after every iteration as CSV,
// over the cube and over the cylinder that every view sees whole (distance
// to the rotation axis at most N/2 voxels; the cube's corners outside it
// are crossed by the rays of only some views).
// Usage: validate_ml [N] [iterations] [restart 0|1]
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "bench_setup.h"
#include "nebula3d/projectors/projection_operator.h"
#include "nebula3d/solvers/fista.h"

int main(int argc, char** argv) {
  using namespace neb;
  const int n = argc > 1 ? std::atoi(argv[1]) : 128;
  const int iters = argc > 2 ? std::atoi(argv[2]) : 100;
  const bool restart = argc > 3 ? std::atoi(argv[3]) != 0 : true;
  VolumeGeometry g{{n, n, n}, 1.0};
  const auto truth = make_phantom("marschner-lobb", g);
  ProjectionOperator a(Projector(g, Box3::whole(g), bench::turntable_views(n, n)));
  Field xt(g, Box3::whole(g));
  xt.from_dense(truth.data());
  std::vector<float> flat(std::size_t(a.range_size()));
  a.apply(xt, flat.data());
  const ImageStack b = split_by_views(a.projector(), flat);
  // Dense index order is x fastest, then y, then z; the axis is +y.
  std::vector<std::uint8_t> seen(truth.size());
  double tn = 0, tc = 0;
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const std::size_t q = (std::size_t(k) * n + j) * n + i;
        const Vec3 p = g.voxel_position(i, j, k);
        seen[q] = p.x * p.x + p.z * p.z <= 0.25 * n * n * g.voxel_size * g.voxel_size;
        tn += double(truth[q]) * truth[q];
        if (seen[q]) tc += double(truth[q]) * truth[q];
      }
  FistaOptions o;
  o.iterations = iters;
  o.restart = restart;
  o.on_message = [](const std::string& s) { std::fprintf(stderr, "%s\n", s.c_str()); };
  std::printf("iteration,relative_squared_error,relative_squared_error_in_cylinder,objective,seconds\n");
  o.on_iteration = [&](const IterationRecord& r, const Field& x) {
    const auto d = x.to_dense();
    double e = 0, ec = 0;
    for (std::size_t i = 0; i < d.size(); ++i) {
      const double s = (double(d[i]) - truth[i]) * (double(d[i]) - truth[i]);
      e += s;
      if (seen[i]) ec += s;
    }
    std::printf("%d,%.6g,%.6g,%.6g,%.3f\n", r.iteration, e / tn, ec / tc, r.objective, r.seconds);
    std::fflush(stdout);
  };
  Field x;
  fista(a, b, TauField{}, nullptr, x, o);
}
