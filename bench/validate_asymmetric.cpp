// Issue #16 validation: an asymmetric object (the bipolar phantom plus three
// off-axis Gaussian clumps) seen only from Earth and reconstructed with the
// axial setup, from zero and from the symmetric inversion. For every k it
// prints what `reconstruct --iterations k` would write (iteration k's x and
// the FINAL_INNER last constraint steps; k = 0 from the inversion: the
// preview, the inversion held by INNER + FINAL_INNER steps): the Earth view's
// residual ‖M₀x − b₀‖/‖b₀‖ and the error against the truth; then the
// iterations each start needs to bring the residual below 1 %.
// Usage: validate_asymmetric N VIEWS ITERATIONS INNER [JITTER_DEG [random|uniform [FINAL_INNER [CG_STEPS]]]]
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "nebula3d/projectors/projection_operator.h"
#include "nebula3d/schedule/experiments.h"
#include "nebula3d/solvers/fista.h"
#include "nebula3d/symmetry/abel.h"
#include "nebula3d/symmetry/cameras.h"

int main(int argc, char** argv) {
  using namespace neb;
  if (argc < 5) {
    std::fprintf(stderr, "usage: validate_asymmetric N VIEWS ITERATIONS INNER [JITTER_DEG [random|uniform [FINAL_INNER [CG_STEPS]]]]\n");
    return 2;
  }
  const int n = std::atoi(argv[1]), views = std::atoi(argv[2]), iterations = std::atoi(argv[3]);
  const int inner = std::atoi(argv[4]);
  const int final_inner = argc > 7 ? std::atoi(argv[7]) : 0, cg_steps = argc > 8 ? std::atoi(argv[8]) : 4;
  const VolumeGeometry g{{n, n, n}, 1.0};
  const auto [truth, img] = phantom_earth_view("bipolar-clumps", g);
  const Projector earth(g, Box3::whole(g), {earth_view(n, n, 1.0)});
  CameraSetup cs;
  cs.symmetry = Symmetry::axial;
  cs.distribution = argc > 6 ? parse_distribution(argv[6]) : Distribution::uniform;
  cs.jitter = argc > 5 ? std::atof(argv[5]) : 0.0;
  cs.views = views;
  cs.width = cs.height = n;
  const std::vector<View> vs = make_symmetry_views(cs);
  const ProjectionOperator a(Projector(g, Box3::whole(g), vs));
  const ProjectionOperator b_op(Projector(g, Box3::whole(g), {vs[0]}));
  ImageStack b;
  b.offsets.push_back(0);
  for (const View& v : vs) {
    b.images.push_back(img);
    b.offsets.push_back(b.offsets.back() + v.pixel_count());
  }
  EqualityConstraint con;
  con.op = &b_op;
  con.data = *img;
  double b2 = 0;
  for (float v : *img) b2 += double(v) * v;
  double t2 = 0;
  for (float v : truth) t2 += double(v) * v;
  for (const bool abel : {false, true}) {
    FistaOptions o;
    o.iterations = iterations;
    o.inner = inner;
    o.cg_steps = cg_steps;
    int below = -1;
    std::vector<float> bx(std::size_t(n) * n);
    Field held, work;
    // The output of a run of `it` iterations: x and its last constraint steps.
    auto report = [&](int it, const Field& x, int steps) {
      held = x;
      work = a.make_domain();
      if (inner > 0 && steps > 0) enforce_constraint(con, held, work, steps, cg_steps);
      earth.forward(held, bx.data());
      double r2 = 0;
      for (std::size_t i = 0; i < bx.size(); ++i) r2 += double(bx[i] - (*img)[i]) * (bx[i] - (*img)[i]);
      const auto d = held.to_dense();
      double e2 = 0;
      for (std::size_t i = 0; i < d.size(); ++i) e2 += (double(d[i]) - truth[i]) * (double(d[i]) - truth[i]);
      const double r = std::sqrt(r2 / b2);
      if (below < 0 && r < 0.01) below = it;
      std::printf("%s iteration %d: Earth residual %.4f, error %.4g\n", abel ? "abel" : "zero", it, r, e2 / t2);
    };
    o.on_iteration = [&](const IterationRecord& rec, const Field& x) { report(rec.iteration, x, final_inner); };
    Field x;
    if (abel) {
      x = a.make_domain();
      Image earth_image(n, n, 1);
      earth_image.data = *img;
      axial_inversion(earth_image, 0.0, x);
      o.warm_start = true;
      report(0, x, inner + final_inner);  // the preview (FISTA starts from x itself)
    }
    fista(a, b, TauField{}, inner > 0 ? &con : nullptr, x, o);
    std::printf("%s: Earth residual below 1%% after %d iterations\n", abel ? "abel" : "zero", below);
  }
}
