// One outer FISTA iteration (one Aᵀ, one A, the vector work and the
// objective) for N³ × N views of N×N pixels, N = 128 and 256, against one
// forward plus one backward projection of the same set-up (issue: an
// iteration costs at most 1.2× that). Times the second iteration, so that
// momentum and the cached projections are in play; L is given, so the power
// iteration is not timed.
#include <benchmark/benchmark.h>

#include "bench_setup.h"
#include "nebula3d/projectors/projection_operator.h"
#include "nebula3d/solvers/fista.h"

namespace {

using namespace neb;

void BM_FistaIteration(benchmark::State& state) {
  const int n = int(state.range(0));
  VolumeGeometry g{{n, n, n}, 1.0};
  ProjectionOperator a(Projector(g, Box3::whole(g), bench::turntable_views(n, n)));
  Field xt(g, Box3::whole(g));
  xt.from_dense(make_phantom("marschner-lobb", g).data());
  std::vector<float> flat(std::size_t(a.range_size()));
  a.apply(xt, flat.data());
  const ImageStack b = split_by_views(a.projector(), flat);
  for (auto _ : state) {
    FistaOptions o;
    o.iterations = 2;
    o.lipschitz = 1.0e4 * n;
    double second = 0;
    o.on_iteration = [&](const IterationRecord& r, const Field&) {
      if (r.iteration == 2) second = r.seconds;
    };
    Field x;
    fista(a, b, TauField{}, nullptr, x, o);
    state.SetIterationTime(second);
  }
}

BENCHMARK(BM_FistaIteration)->Arg(128)->Arg(256)->Iterations(1)->UseManualTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
