// Forward and backward projection of an N³ Marschner–Lobb volume into N views
// of N×N pixels (issue: under 1 s together for N = 128, under 15 s for 256 on
// 2 threads). Reports cell-steps per second, counted by a counting policy.
// The plain turntable's rows share walks (ray_families.h); the "Tilted" runs,
// whose axis leans by 4°, walk every ray (ray_walk.h).
#include <benchmark/benchmark.h>

#include "bench_setup.h"
#include "nebula3d/projectors/projector.h"

namespace {

using namespace neb;

struct Setup {
  VolumeGeometry g;
  std::vector<View> views;
  Field x;
  std::vector<float> images;
  double cell_steps = 0;
};

Setup& setup(int n, double tilt) {
  static std::map<std::pair<int, double>, Setup> cache;
  auto it = cache.find({n, tilt});
  if (it != cache.end()) return it->second;
  Setup& s = cache[{n, tilt}];
  s.g = {{n, n, n}, 1.0};
  s.views = bench::turntable_views(n, n, tilt);
  s.x = Field(s.g, Box3::whole(s.g));
  s.x.from_dense(make_phantom("marschner-lobb", s.g).data());
  s.images.resize(std::size_t(n) * n * n);
  // Count the cells crossed (every 8th view, scaled).
  const RayGrid grid = ray_grid(s.x);
  for (int k = 0; k < n; k += 8) {
    const ViewRays r = make_view_rays(s.g, s.views[k]);
    for (int row = 0; row < n; ++row)
      for (int c = 0; c < n; ++c) {
        float o[3];
        for (int a = 0; a < 3; ++a) o[a] = r.origin[a] + c * r.du[a] + row * r.dv[a];
        walk_ray(grid, o, r.dir, [&](std::int64_t, const CellSegment&, bool) { s.cell_steps += 8; });
      }
  }
  return s;
}

void forward(benchmark::State& state, double tilt) {
  Setup& s = setup(int(state.range(0)), tilt);
  Projector a(s.g, Box3::whole(s.g), s.views);
  for (auto _ : state) a.forward(s.x, s.images.data());
  state.counters["cell_steps_per_s"] = benchmark::Counter(s.cell_steps, benchmark::Counter::kIsIterationInvariantRate);
}

void backward(benchmark::State& state, double tilt) {
  Setup& s = setup(int(state.range(0)), tilt);
  Projector a(s.g, Box3::whole(s.g), s.views);
  a.forward(s.x, s.images.data());
  Field out(s.g, Box3::whole(s.g));
  for (auto _ : state) a.backward(s.images.data(), out);
  state.counters["cell_steps_per_s"] = benchmark::Counter(s.cell_steps, benchmark::Counter::kIsIterationInvariantRate);
}

void BM_Forward(benchmark::State& state) { forward(state, 0); }
void BM_Backward(benchmark::State& state) { backward(state, 0); }
void BM_ForwardTilted(benchmark::State& state) { forward(state, 4); }
void BM_BackwardTilted(benchmark::State& state) { backward(state, 4); }

BENCHMARK(BM_Forward)->Arg(64)->Arg(128)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Backward)->Arg(64)->Arg(128)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ForwardTilted)->Arg(64)->Arg(128)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_BackwardTilted)->Arg(64)->Arg(128)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
