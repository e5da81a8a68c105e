// One outer FISTA iteration (one Aᵀ, one A, the vector work and the
// objective) for N³ × N views of N×N pixels, N = 128 and 256, against one
// forward plus one backward projection of the same set-up (issue: an
// iteration costs at most 1.2× that). Times the second iteration, so that
// momentum and the cached projections are in play; L is given, so the power
// iteration is not timed.
#include <benchmark/benchmark.h>

#include "bench_setup.h"
#include "nebula3d/projectors/projection_operator.h"
#include "nebula3d/schedule/multilevel.h"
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

// The solve level's correction carried up from 64³ to N³ (the hold level's
// carry-up, once per channel): plain trilinear weights (0) against side by
// side within a ball of 0.93 N/2 (1).
void BM_CarryUp(benchmark::State& state) {
  const int n = int(state.range(0));
  const VolumeGeometry f{{n, n, n}, 1.0}, c{{64, 64, 64}, n / 64.0};
  Field coarse(c, Box3::whole(c)), fine(f, Box3::whole(f));
  coarse.fill(1.0f);
  const std::vector<std::uint8_t> cs = ball_taper(coarse, 0.465 * n), fs = ball_taper(fine, 0.465 * n);
  for (auto _ : state) {
    if (state.range(1))
      prolong_by_side(coarse, cs, fine, fs);
    else
      prolong_field(coarse, fine, true);
    benchmark::DoNotOptimize(fine.data());
  }
}

BENCHMARK(BM_CarryUp)->Args({256, 0})->Args({256, 1})->Args({512, 0})->Args({512, 1})->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
