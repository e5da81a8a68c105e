// A 1024² emission-only render of a 256³ volume (issue: under 1 s on 2
// threads), orthographic from an oblique vantage point, and the same as a
// perspective render (per-pixel rays). Timed per image of an animation: the
// volume's padded copy is made once (first-touch page faults excluded).
#include <benchmark/benchmark.h>

#include "nebula3d/phantoms/phantom.h"
#include "nebula3d/render/render.h"

namespace {

using namespace neb;

const Volume& volume() {
  static Volume v = [] {
    Volume x;
    x.geometry = {{256, 256, 256}, 1.0};
    x.data = make_phantom("shell", x.geometry);
    return x;
  }();
  return v;
}

void BM_Render(benchmark::State& state) {
  RenderOptions o;
  o.camera.width = o.camera.height = 1024;
  o.camera.azimuth = 35;
  o.camera.elevation = 20;
  if (state.range(0)) o.camera.projection = Projection::perspective;
  static const Renderer renderer(volume());  // the padded copy made once, as for an animation
  for (auto _ : state) benchmark::DoNotOptimize(renderer.render(o));
}

BENCHMARK(BM_Render)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
