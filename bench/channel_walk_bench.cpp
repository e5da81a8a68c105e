// Issue #22 lever "all colour channels in one ray walk", measured before it
// is built: three channels projected (and back-projected) by three walks of
// each ray against one walk that carries three values per sample. Both run
// the same loops on one thread over the tilted turntable (every ray walked,
// projectors/ray_walk.h), so the ratio is the lever's ceiling on A and Aᵀ.
// The result is in docs/performance.md ("All colour channels in one walk").
#include <benchmark/benchmark.h>

#include "bench_setup.h"
#include "nebula3d/projectors/projector.h"

namespace {

using namespace neb;
using P = CpuLanes;
using IE = Lanes<P>::IntElem;
constexpr int kLanes = Lanes<P>::width;

P load(const float* p) {
  P v{};
  for (int l = 0; l < kLanes; ++l) lane_set(v, l, p[l]);
  return v;
}

// Three channels' gathers on one walk: the forward policy of ray_walk.h
// repeated per channel on the same segment.
struct GatherThree {
  const float* v[3];
  IE sy, sz;
  P sum[3] = {};
  void operator()(Lanes<P>::Int base, const Segment<P>& s, Lanes<P>::Mask m) {
    const Lanes<P>::Int b1 = base + sy, b2 = base + sz, b3 = b2 + sy;
    for (int ch = 0; ch < 3; ++ch) {
      P c[8];
      lane_gather_pair(v[ch], base, m, c[0], c[1]);
      lane_gather_pair(v[ch], b1, m, c[2], c[3]);
      lane_gather_pair(v[ch], b2, m, c[4], c[5]);
      lane_gather_pair(v[ch], b3, m, c[6], c[7]);
      sum[ch] += s.half * (GatherCorners<P>::trilinear(c, s.a) + GatherCorners<P>::trilinear(c, s.b));
    }
  }
};

// The transpose: one segment's weights, scattered once per channel.
struct ScatterThree {
  float* v[3];
  IE sy, sz;
  P value[3];
  void operator()(Lanes<P>::Int base, const Segment<P>& s, Lanes<P>::Mask m) {
    P w[8];
    s.weights(w);
    for (int ch = 0; ch < 3; ++ch) {
      P q[8];
      for (int k = 0; k < 8; ++k) q[k] = value[ch] * w[k];
      lane_scatter_add_corners(v[ch], base, sy, sz, q, m);
    }
  }
};

struct Setup {
  int n = 0;
  RayGrid grid{};
  std::vector<ViewRays> rays;
  std::vector<Field> x;
  std::vector<std::vector<float>> images;  // per channel: views × rows × columns
};

Setup& setup(int n) {
  static std::map<int, Setup> cache;
  Setup& s = cache[n];
  if (s.n) return s;
  s.n = n;
  const VolumeGeometry g{{n, n, n}, 1.0};
  for (const View& v : bench::turntable_views(128, n, 4)) s.rays.push_back(make_view_rays(g, v));
  const auto ml = make_phantom("marschner-lobb", g);
  for (int ch = 0; ch < 3; ++ch) {
    s.x.emplace_back(g, Box3::whole(g));
    std::vector<float> d = ml;
    for (float& f : d) f *= 1.0f + 0.3f * ch;
    s.x.back().from_dense(d.data());
    s.images.emplace_back(s.rays.size() * std::size_t(n) * n, 1.0f);
  }
  s.grid = ray_grid(s.x[0]);
  return s;
}

// Every packet of kLanes pixels of every row of every view.
template <class F>
void each_packet(const Setup& s, F&& f) {
  for (std::size_t k = 0; k < s.rays.size(); ++k)
    for (int r = 0; r < s.n; ++r)
      for (int c0 = 0; c0 < s.n; c0 += kLanes) f(s.rays[k], r, c0, (k * s.n + r) * s.n + c0);
}

void BM_ForwardThreeWalks(benchmark::State& state) {
  Setup& s = setup(int(state.range(0)));
  for (auto _ : state)
    for (int ch = 0; ch < 3; ++ch)
      each_packet(s, [&](const ViewRays& vr, int r, int c0, std::size_t at) {
        const P v = project_pixels<P>(s.grid, s.x[ch].data(), vr, lane_iota<P>() + float(c0), r);
        for (int l = 0; l < kLanes; ++l) s.images[ch][at + l] = lane_get(v, l);
      });
}

void BM_ForwardOneWalk(benchmark::State& state) {
  Setup& s = setup(int(state.range(0)));
  for (auto _ : state)
    each_packet(s, [&](const ViewRays& vr, int r, int c0, std::size_t at) {
      P o[3], d[3];
      pixel_rays(vr, lane_iota<P>() + float(c0), r, o, d);
      GatherThree g{{s.x[0].data(), s.x[1].data(), s.x[2].data()}, IE(s.grid.stride[1]), IE(s.grid.stride[2])};
      walk_ray(s.grid, o, d, g);
      for (int ch = 0; ch < 3; ++ch)
        for (int l = 0; l < kLanes; ++l) s.images[ch][at + l] = lane_get(g.sum[ch], l) * vr.scale;
    });
}

void BM_BackwardThreeWalks(benchmark::State& state) {
  Setup& s = setup(int(state.range(0)));
  for (auto _ : state)
    for (int ch = 0; ch < 3; ++ch)
      each_packet(s, [&](const ViewRays& vr, int r, int c0, std::size_t at) {
        backproject_pixels<P>(s.grid, s.x[ch].data(), vr, lane_iota<P>() + float(c0), r,
                              load(s.images[ch].data() + at));
      });
}

void BM_BackwardOneWalk(benchmark::State& state) {
  Setup& s = setup(int(state.range(0)));
  for (auto _ : state)
    each_packet(s, [&](const ViewRays& vr, int r, int c0, std::size_t at) {
      P o[3], d[3];
      pixel_rays(vr, lane_iota<P>() + float(c0), r, o, d);
      ScatterThree sc{{s.x[0].data(), s.x[1].data(), s.x[2].data()}, IE(s.grid.stride[1]), IE(s.grid.stride[2]), {}};
      for (int ch = 0; ch < 3; ++ch) sc.value[ch] = load(s.images[ch].data() + at) * vr.scale;
      walk_ray(s.grid, o, d, sc);
    });
}

BENCHMARK(BM_ForwardThreeWalks)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ForwardOneWalk)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_BackwardThreeWalks)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_BackwardOneWalk)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
