// Throughput of a backend (issue #14), one line of figures per run, for
// bench/gpu_check.sh (and the CPU for comparison):
//   backend_bench project BACKEND N VIEWS       A and Aᵀ: G voxel-view updates/s (N³·VIEWS per call)
//   backend_bench reconstruct BACKEND N VIEWS IT  FISTA, Marschner–Lobb N³ from VIEWS turntable views
//   backend_bench render BACKEND N W             a W×W perspective emission–absorption render of N³
// Under mpiexec the operator is composited over the ranks (one GPU each).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "bench_setup.h"
#include "nebula3d/projectors/projection_operator.h"
#include "nebula3d/distributed/backend.h"
#include "nebula3d/render/render.h"
#include "nebula3d/solvers/fista.h"

namespace {
double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}
}  // namespace

int run(int argc, char** argv);

int main(int argc, char** argv) {
  try {
    neb::Comm::init(&argc, &argv);
    const int rc = run(argc, argv);
    neb::Comm::finalize();
    return rc;
  } catch (const std::exception& e) {
    std::printf("backend_bench %s: %s\n", argc > 2 ? argv[2] : "", e.what());  // one table row
    return 1;
  }
}

int run(int argc, char** argv) {
  using namespace neb;
  const Comm& comm = Comm::world();
  if (argc < 5) {
    std::fprintf(stderr, "usage: backend_bench project|reconstruct|render BACKEND N VIEWS|WIDTH [ITERATIONS]\n");
    return 2;
  }
  const std::string mode = argv[1];
  const Backend backend = resolve_backend(parse_backend(argv[2]));
  const int n = std::atoi(argv[3]), m = std::atoi(argv[4]);
  const VolumeGeometry g{{n, n, n}, 1.0};
  const std::vector<float> truth = make_phantom("marschner-lobb", g);
  auto brick_of_truth = [&](Field& x) {
    const Box3 b = x.box();
    std::vector<float> sub;
    sub.reserve(std::size_t(b.count()));
    for (int k = b.lo.z; k < b.hi.z; ++k)
      for (int j = b.lo.y; j < b.hi.y; ++j)
        for (int i = b.lo.x; i < b.hi.x; ++i) sub.push_back(truth[i + std::size_t(n) * (j + std::size_t(n) * k)]);
    x.from_dense(sub.data());
  };
  const bool talk = comm.rank() == 0;
  if (mode == "render") {
    Volume v;
    v.geometry = g;
    v.data = truth;
    const Renderer r(v, backend);
    RenderOptions o;
    o.camera.projection = Projection::perspective;
    o.camera.width = o.camera.height = m;
    o.absorption = 0.02;
    r.render(o);  // warm-up (device set-up)
    const auto t0 = std::chrono::steady_clock::now();
    const int reps = 5;
    for (int k = 0; k < reps; ++k) r.render(o);
    const double s = seconds_since(t0) / reps;
    if (talk) std::printf("render %s %d^3 %dx%d: %.4f s per frame (%.1f frames/s)\n", argv[2], n, m, m, s, 1 / s);
  } else if (mode == "project") {
    const auto a = make_operator(g, bench::turntable_views(m, n, 4.0), backend, comm);
    Field x = a->make_domain();
    brick_of_truth(x);
    std::vector<float> y(std::size_t(a->range_size()));
    a->apply(x, y.data());  // warm-up
    const int reps = 3;
    auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < reps; ++k) a->apply(x, y.data());
    const double f = seconds_since(t0) / reps;
    t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < reps; ++k) a->adjoint(y.data(), x);
    const double b = seconds_since(t0) / reps;
    const double updates = double(n) * n * n * m;
    if (talk)
      std::printf("project %s %d^3 x %d views, %d rank(s): forward %.3f s (%.1f G/s), backward %.3f s (%.1f G/s)\n",
                  argv[2], n, m, comm.size(), f, updates / f * 1e-9, b, updates / b * 1e-9);
  } else if (mode == "reconstruct") {
    const int iterations = argc > 5 ? std::atoi(argv[5]) : 40;
    const std::vector<View> views = bench::turntable_views(m, n, 4.0);
    const auto a = make_operator(g, views, backend, comm);
    Field xt = a->make_domain();
    brick_of_truth(xt);
    std::vector<float> flat(std::size_t(a->range_size()));
    a->apply(xt, flat.data());
    const ImageStack b = split_by_views(Projector(g, Box3::whole(g), views), flat);
    FistaOptions o;
    o.iterations = iterations;
    o.evaluate_last = false;
    const auto t0 = std::chrono::steady_clock::now();
    Field x;
    const FistaResult r = fista(*a, b, TauField{}, nullptr, x, o);
    const double s = seconds_since(t0);
    double e = 0, t2 = 0;
    const std::vector<float> d = x.to_dense(), tb = xt.to_dense();
    for (std::size_t i = 0; i < d.size(); ++i) {
      e += (double(d[i]) - tb[i]) * (double(d[i]) - tb[i]);
      t2 += double(tb[i]) * tb[i];
    }
    e = comm.sum(e) / comm.sum(t2);
    if (talk)
      std::printf("reconstruct %s %d^3 x %d views x %d iterations, %d rank(s): %.1f s (power iteration %.1f s), "
                  "relative squared error %.3g\n",
                  argv[2], n, m, iterations, comm.size(), s, r.power_seconds, e);
  } else {
    std::fprintf(stderr, "unknown mode '%s'\n", mode.c_str());
    return 2;
  }
  return 0;
}
