// Proves the solver's mathematics on small problems with known answers:
// F falls to its known minimum on consistent data; τ = 0 yields the
// non-negative least-squares solution (its KKT conditions hold); a τ above
// max 2Aᵀb yields x = 0; x ≥ 0 holds exactly; the Earth-view constraint's
// residual falls with n_inner and is below 1% at n_inner = 5 on inconsistent
// views; an interrupted and resumed run equals an uninterrupted one; and
// Marschner–Lobb is reconstructed to a measured error (paper Fig. 12).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "nebula3d/projectors/projection_operator.h"
#include "nebula3d/core/error.h"
#include "nebula3d/phantoms/phantom.h"
#include "nebula3d/projectors/earth_columns.h"
#include "nebula3d/solvers/fista.h"
#include "nebula3d/symmetry/cameras.h"

namespace neb {
namespace {

std::vector<View> turntable(int n_views, int w, int h, double step_deg = 180.0) {
  std::vector<View> views;
  for (int k = 0; k < n_views; ++k) {
    View v = earth_view(w, h, 1.0);
    const double phi = (-90.0 + step_deg * k / n_views) * M_PI / 180.0;
    v.direction = rotate(v.direction, {0, 1, 0}, phi);
    v.up = rotate(v.up, {0, 1, 0}, phi);
    validate_view(v, "test");
    views.push_back(v);
  }
  return views;
}

struct Problem {
  VolumeGeometry g;
  std::unique_ptr<ProjectionOperator> a;
  std::vector<float> truth;
  ImageStack b;
};

Problem make_problem(const std::string& phantom, int n, int n_views) {
  Problem p;
  p.g = {{n, n, n}, 1.0};
  p.a = std::make_unique<ProjectionOperator>(Projector(p.g, Box3::whole(p.g), turntable(n_views, n, n)));
  p.truth = make_phantom(phantom, p.g);
  Field x(p.g, Box3::whole(p.g));
  x.from_dense(p.truth.data());
  std::vector<float> flat(std::size_t(p.a->range_size()));
  p.a->apply(x, flat.data());
  p.b = split_by_views(p.a->projector(), flat);
  return p;
}

double relative_squared_error(const Field& x, const std::vector<float>& truth) {
  const auto d = x.to_dense();
  double e = 0, n = 0;
  for (std::size_t i = 0; i < d.size(); ++i) {
    e += (double(d[i]) - truth[i]) * (double(d[i]) - truth[i]);
    n += double(truth[i]) * truth[i];
  }
  return e / n;
}

bool nonnegative(const Field& x) {
  for (std::size_t i = 0; i < x.storage_size(); ++i)
    if (!(x.data()[i] >= 0.0f)) return false;
  return true;
}

TEST(Solver, PowerIterationFindsLargestEigenvalue) {
  // For one axis-aligned view of a 1-voxel-thick slab A is a column sum, so
  // AᵀA has the known top eigenvalue N_z (ones along each column: ‖A‖² = N_z·h²
  // per column ... here h = 1 and columns of length 6).
  VolumeGeometry g{{5, 4, 6}, 1.0};
  ProjectionOperator a(Projector(g, Box3::whole(g), {earth_view(5, 4, 1.0)}));
  EXPECT_NEAR(largest_eigenvalue(a, 50, 1e-9), 6.0, 1e-3);
}

TEST(Solver, PowerIterationStopsEarlyButWithinItsMargin) {
  // Random axial views converge slowly; the extrapolated stop must leave the
  // estimate below λmax (it is a Rayleigh quotient) and within 1 % of it, well
  // inside the 5 % margin of L.
  CameraSetup c;
  c.axis_angle_deg = 123.4;
  c.views = 24;
  c.jitter = 4;
  c.width = c.height = 24;
  VolumeGeometry g{{24, 24, 24}, 1.0};
  ProjectionOperator a(Projector(g, Box3::whole(g), make_symmetry_views(c)));
  const double fast = largest_eigenvalue(a, 30), exact = largest_eigenvalue(a, 400, 1e-10, 0);
  EXPECT_LE(fast, exact * (1 + 1e-6));
  EXPECT_GT(fast, 0.99 * exact);
}

TEST(Solver, ObjectiveFallsToKnownMinimum) {
  // Consistent data b = A x_true with τ = 0: min F = 0.
  Problem p = make_problem("ball", 12, 8);
  Field x;
  FistaOptions o;
  o.iterations = 150;
  const auto res = fista(*p.a, p.b, TauField{}, nullptr, x, o);
  const double f0 = [&] {
    double s = 0;
    for (float v : p.b.flatten()) s += double(v) * v;
    return s;
  }();
  EXPECT_LT(res.log.back().objective, 1e-4 * f0);
  EXPECT_LT(res.log.back().objective, res.log.front().objective);
  EXPECT_TRUE(nonnegative(x));
}

TEST(Solver, ZeroTauGivesNonNegativeLeastSquares) {
  // Inconsistent random data: the NNLS solution satisfies the KKT conditions
  // g = 2Aᵀ(Ax − b) ≥ 0, with g ≈ 0 where x > 0.
  VolumeGeometry g{{6, 6, 6}, 1.0};
  ProjectionOperator a(Projector(g, Box3::whole(g), turntable(5, 8, 8)));
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-0.5f, 2.0f);
  std::vector<float> flat(std::size_t(a.range_size()));
  for (float& v : flat) v = u(rng);
  const ImageStack b = split_by_views(a.projector(), flat);
  Field x;
  FistaOptions o;
  o.iterations = 3000;
  o.restart = true;
  fista(a, b, TauField{}, nullptr, x, o);
  EXPECT_TRUE(nonnegative(x));
  std::vector<float> ax(flat.size());
  a.apply(x, ax.data());
  for (std::size_t i = 0; i < ax.size(); ++i) ax[i] -= flat[i];
  Field grad = a.make_domain();
  a.adjoint(ax.data(), grad);
  double gmax = 0;
  for (std::size_t i = 0; i < grad.storage_size(); ++i) gmax = std::max(gmax, std::abs(2.0 * grad.data()[i]));
  int active = 0;
  for (int k = 0; k < 6; ++k)
    for (int j = 0; j < 6; ++j)
      for (int i = 0; i < 6; ++i) {
        const double gi = 2.0 * grad.at(i, j, k);
        if (x.at(i, j, k) > 1e-3f) {
          EXPECT_NEAR(gi, 0.0, 2e-3 * gmax);
          ++active;
        } else {
          EXPECT_GT(gi, -2e-3 * gmax);
        }
      }
  EXPECT_GT(active, 10);
}

TEST(Solver, LargeTauGivesZero) {
  // x = 0 is optimal iff τᵢ ≥ (2Aᵀb)ᵢ for all i (subgradient at 0).
  Problem p = make_problem("ball", 10, 6);
  Field atb = p.a->make_domain();
  const auto flat = p.b.flatten();
  p.a->adjoint(flat.data(), atb);
  double mx = 0;
  for (std::size_t i = 0; i < atb.storage_size(); ++i) mx = std::max(mx, 2.0 * atb.data()[i]);
  TauField tau;
  tau.value = 1.01 * mx;
  Field x;
  FistaOptions o;
  o.iterations = 20;
  fista(*p.a, p.b, tau, nullptr, x, o);
  for (std::size_t i = 0; i < x.storage_size(); ++i) ASSERT_EQ(x.data()[i], 0.0f);
  // Just below the threshold some voxel becomes positive.
  tau.value = 0.5 * mx;
  fista(*p.a, p.b, tau, nullptr, x, o);
  double sum = 0;
  for (std::size_t i = 0; i < x.storage_size(); ++i) sum += x.data()[i];
  EXPECT_GT(sum, 0.0);
}

TEST(Solver, ConstraintResidualFalls) {
  // Views that disagree: the side views see a ball, the constrained Earth
  // view sees a box. The constraint loop must pull the Earth view to its data.
  VolumeGeometry g{{16, 16, 16}, 1.0};
  auto views = turntable(12, 16, 16);
  View earth = earth_view(16, 16, 1.0);
  earth.constraint = true;
  Field ball(g, Box3::whole(g)), box(g, Box3::whole(g));
  ball.from_dense(make_phantom("ball", g).data());
  box.from_dense(make_phantom("box", g).data());
  ProjectionOperator a(Projector(g, Box3::whole(g), views));
  std::vector<float> flat(std::size_t(a.range_size()));
  a.apply(ball, flat.data());
  const ImageStack b = split_by_views(a.projector(), flat);
  ProjectionOperator bop(Projector(g, Box3::whole(g), {earth}));
  EqualityConstraint con{&bop, std::vector<float>(std::size_t(bop.range_size()))};
  bop.apply(box, con.data.data());
  double previous = 1e9;
  for (int inner : {0, 1, 2, 5}) {
    Field x;
    FistaOptions o;
    o.iterations = 15;
    o.inner = inner;
    fista(a, b, TauField{}, &con, x, o);
    Field work = bop.make_domain();
    const double res = enforce_constraint(con, x, work, 0, 0);
    std::printf("n_inner = %d: relative constraint residual %.4g\n", inner, res);
    EXPECT_LT(res, previous);
    previous = res;
    if (inner == 5) {
      EXPECT_LT(res, 0.01);  // measured: 0.0016
    }
    EXPECT_TRUE(nonnegative(x));
  }
}

TEST(Solver, ResumedRunEqualsUninterruptedRun) {
  Problem p = make_problem("marschner-lobb", 12, 8);
  const std::string ckpt = std::string(NEB_BINARY_DIR) + "/solver_test.ckpt";
  std::remove(ckpt.c_str());
  FistaOptions o;
  o.iterations = 12;
  o.problem_id = 42;
  Field whole;
  fista(*p.a, p.b, TauField{}, nullptr, whole, o);

  o.checkpoint = ckpt;
  o.checkpoint_every = 3;
  struct Killed {};
  o.on_iteration = [](const IterationRecord& r, const Field&) {
    if (r.iteration == 8) throw Killed{};  // dies after checkpoint 6, losing 2 iterations
  };
  Field x;
  EXPECT_THROW(fista(*p.a, p.b, TauField{}, nullptr, x, o), Killed);
  o.on_iteration = nullptr;
  o.resume = true;
  const auto res = fista(*p.a, p.b, TauField{}, nullptr, x, o);
  EXPECT_EQ(res.resumed_from, 6);
  for (std::size_t i = 0; i < x.storage_size(); ++i) ASSERT_EQ(x.data()[i], whole.data()[i]) << i;
  // A checkpoint of another problem is refused.
  o.problem_id = 43;
  EXPECT_THROW(fista(*p.a, p.b, TauField{}, nullptr, x, o), InputError);
  std::remove(ckpt.c_str());
}

TEST(Solver, MarschnerLobbSmall) {
  // Paper Fig. 12 at 32³ from 32 views over 180°, 100 iterations. Measured
  // here: e = 6.1e-3 (64³: 2.6e-3; 128³ in docs/validation.md). At 32³ the
  // f_M = 6 ripples of the phantom are close to the grid's Nyquist limit, so
  // the error is larger than at 128³; the bound leaves ~15% for other
  // compilers' rounding and would catch any broken step or adjoint.
  Problem p = make_problem("marschner-lobb", 32, 32);
  Field x;
  FistaOptions o;
  o.iterations = 100;
  const auto res = fista(*p.a, p.b, TauField{}, nullptr, x, o);
  const double e = relative_squared_error(x, p.truth);
  std::printf("Marschner-Lobb 32^3, 32 views, 100 iterations: e = %.4g\n", e);
  EXPECT_LT(e, 7e-3);
  EXPECT_TRUE(nonnegative(x));
}

TEST(Fista, WarmStartKeepsAGoodStartAndConvergesFaster) {
  // From the truth itself the iterates stay there (consistent data: F = 0 is
  // the minimum); from a start 20 % off they reach in 5 iterations an error
  // that 5 iterations from zero do not; restart and the Lipschitz estimate
  // behave as from zero.
  Problem p = make_problem("ball", 16, 12);
  FistaOptions o;
  o.iterations = 5;
  TauField tau;
  Field zero_start;
  const double from_zero = relative_squared_error((fista(*p.a, p.b, tau, nullptr, zero_start, o), zero_start), p.truth);
  o.warm_start = true;
  Field exact(p.g, Box3::whole(p.g));
  exact.from_dense(p.truth.data());
  const FistaResult r = fista(*p.a, p.b, tau, nullptr, exact, o);
  EXPECT_LT(relative_squared_error(exact, p.truth), 1e-8);
  double b2 = 0;  // ‖b‖² = F(0)
  for (const float v : p.b.flatten()) b2 += double(v) * v;
  EXPECT_LT(r.log.back().data_term, 1e-6 * b2);
  Field off(p.g, Box3::whole(p.g));
  std::vector<float> scaled = p.truth;
  for (float& v : scaled) v *= 0.8f;
  off.from_dense(scaled.data());
  fista(*p.a, p.b, tau, nullptr, off, o);
  EXPECT_LT(relative_squared_error(off, p.truth), 0.5 * from_zero);
}

TEST(Constraint, SupportRadiusKeepsEmptyVoxelsOutsideItEmpty) {
  // From x = 0 the constraint's correction D Bᵀ z lives on ε alone: with a
  // support ball it must stay inside the ball (exactly zero outside), and
  // still fit the Earth view's rays that cross the ball.
  const VolumeGeometry g{{20, 20, 20}, 1.0};
  const View earth = earth_view(20, 20, 1.0);
  ProjectionOperator bop(Projector(g, Box3::whole(g), {earth}));
  Field truth(g, Box3::whole(g));
  truth.from_dense(make_phantom("ball", g).data());
  EqualityConstraint con{&bop, std::vector<float>(std::size_t(bop.range_size()))};
  bop.apply(truth, con.data.data());
  con.support_radius = 7.0;
  Field x(g, Box3::whole(g)), work = bop.make_domain();
  const double before = enforce_constraint(con, x, work, 0, 0);
  const double after = enforce_constraint(con, x, work, 6, 8);
  int outside = 0, inside_positive = 0;
  for (int k = 0; k < 20; ++k)
    for (int j = 0; j < 20; ++j)
      for (int i = 0; i < 20; ++i) {
        const bool in = norm(g.voxel_position(i, j, k)) <= 7.0;
        if (!in && x.at(i, j, k) != 0.0f) ++outside;
        if (in && x.at(i, j, k) > 0.0f) ++inside_positive;
      }
  EXPECT_EQ(outside, 0);
  EXPECT_GT(inside_positive, 100);
  EXPECT_LT(after, 0.5 * before);
  // Without the ball the same correction reaches the volume's faces.
  con.support_radius = 0;
  Field y(g, Box3::whole(g));
  enforce_constraint(con, y, work, 6, 8);
  EXPECT_GT(y.at(10, 10, 0), 0.0f);
}

TEST(Constraint, EpsilonTapersInsideTheSupportBall) {
  // From x = 0 the correction is ε alone, so along one Earth ray through the
  // ball it follows the taper 1 − r²/R²: largest at the centre plane, falling
  // to a sliver at the ball's edge (it used to be flat up to the edge).
  const VolumeGeometry g{{24, 24, 24}, 1.0};
  EarthColumnOperator bop(g, Box3::whole(g));
  EqualityConstraint con{&bop, std::vector<float>(std::size_t(bop.range_size()), 0.0f)};
  con.data[std::size_t(12) * 24 + 12] = 10.0f;  // one pixel, its column through the centre
  con.support_radius = 10.0;
  Field x(g, Box3::whole(g)), work = bop.make_domain();
  enforce_constraint(con, x, work, 1, 0);
  const int j = 24 - 1 - 12, i = 12;
  double centre = x.at(i, j, 12), sum = 0;
  for (int k = 0; k < 24; ++k) sum += x.at(i, j, k);
  EXPECT_NEAR(sum * g.voxel_size, 10.0, 1e-3);  // the pixel is met exactly
  for (int k = 0; k < 24; ++k) {
    const Vec3 p = g.voxel_position(i, j, k);
    const double q = dot(p, p) / 100.0, want = q <= 1 ? std::max(1.0, std::round(255 * (1 - q))) / 255 : 0.0;
    EXPECT_NEAR(x.at(i, j, k) / centre, want / (std::round(255 * (1 - dot(g.voxel_position(i, j, 12), g.voxel_position(i, j, 12)) / 100.0)) / 255), 1e-4) << k;
  }
  EXPECT_LT(x.at(i, j, 2), 0.15 * centre);  // 9.5 from the centre of a ball of 10
}

// An axial nebula's revolved outline (geometry/outline.h) bounds the ε
// within the ball too: from x = 0, a ray 1.5 voxels from an axis along x,
// through an outline of radius 4, gets its pixel's flux only where
// y² + z² < 16, tapering as 1 − ρ²/16 (|z| < 3.7 instead of 9.6 in the ball
// of 10 alone).
TEST(Constraint, OutlinePlacesTheRestWithinIt) {
  const VolumeGeometry g{{24, 24, 24}, 1.0};
  EarthColumnOperator bop(g, Box3::whole(g));
  const int i = 14, row = 10, j = 24 - 1 - row;  // voxel column (14, 13): x = 2.5, y = 1.5
  for (const bool outlined : {false, true}) {
    EqualityConstraint con{&bop, std::vector<float>(std::size_t(bop.range_size()), 0.0f)};
    con.data[std::size_t(row) * 24 + i] = 10.0f;
    con.support_radius = 10.0;
    if (outlined) con.support_outline = {{1, 0, 0}, 1.0, std::vector<double>(21, 4.0)};
    Field x(g, Box3::whole(g)), work = bop.make_domain();
    enforce_constraint(con, x, work, 1, 0);
    double sum = 0, peak = 0;
    for (int k = 0; k < 24; ++k) {
      sum += x.at(i, j, k);
      peak = std::max(peak, double(x.at(i, j, k)));
    }
    EXPECT_NEAR(sum * g.voxel_size, 10.0, 1e-3) << outlined;  // met either way
    const double y = g.voxel_position(i, j, 0).y;
    for (int k = 0; k < 24; ++k) {
      const Vec3 p = g.voxel_position(i, j, k);
      const double rho2 = y * y + p.z * p.z;
      if (outlined && rho2 >= 16) {
        EXPECT_EQ(x.at(i, j, k), 0.0f) << k;
      }
      // Without the outline the ball's taper reaches well past it.
      if (!outlined && std::abs(p.z) > 6 && std::abs(p.z) < 9) {
        EXPECT_GT(x.at(i, j, k), 0.05 * peak) << k;
      }
      if (outlined && rho2 < 16) {
        const double q = std::max(dot(p, p) / 100, rho2 / 16);
        const double want = std::max(1.0, std::round(255 * (1 - q)));
        const Vec3 c = g.voxel_position(i, j, 12);
        const double at_c = std::max(1.0, std::round(255 * (1 - std::max(dot(c, c) / 100, (y * y + c.z * c.z) / 16))));
        EXPECT_NEAR(x.at(i, j, k) / x.at(i, j, 12), want / at_c, 1e-4) << k;
      }
    }
  }
}

// A level's channels share one taper (EqualityConstraint::taper): the first
// call makes it and places the rest exactly as a call that makes its own;
// the next call reuses it (so a taper altered in between alters its result).
TEST(Constraint, SharedTaperPlacesTheRestAsItsOwn) {
  const VolumeGeometry g{{24, 24, 24}, 1.0};
  EarthColumnOperator bop(g, Box3::whole(g));
  EqualityConstraint con{&bop, std::vector<float>(std::size_t(bop.range_size()), 0.0f)};
  for (int q = 0; q < 24 * 24; q += 7) con.data[std::size_t(q)] = 1.0f + float(q % 5);
  con.support_radius = 10.0;
  con.support_outline = {{1, 0, 0}, 1.0, std::vector<double>(21, 4.0)};
  auto solved = [&](const EqualityConstraint& c) {
    Field x(g, Box3::whole(g)), work = bop.make_domain();
    enforce_constraint(c, x, work, 1, 0);
    return std::vector<float>(x.data(), x.data() + x.storage_size());
  };
  const std::vector<float> own = solved(con);
  con.taper = std::make_shared<std::vector<std::uint8_t>>();
  const std::vector<float> first = solved(con);
  ASSERT_FALSE(con.taper->empty());
  std::fill(con.taper->begin(), con.taper->end(), std::uint8_t(255));  // now only the reuse can match this
  const std::vector<float> tampered = solved(con);
  EXPECT_EQ(first, own);
  EXPECT_NE(tampered, own);  // the second call used the shared taper, not its own
}

TEST(Constraint, SquaredWeightsGatherTheCorrectionOntoBrightVoxels) {
  // One ray holds two voxels of x (1 and 3; x̄ = 2, ε = 0.1 x̄ = 0.2). Its
  // pixel's residual is placed in proportion to x + ε (p = 1: 1.2 against
  // 3.2) or to x²/x̄ + ε (p = 2: 0.7 against 4.7), and met exactly.
  const VolumeGeometry g{{16, 16, 16}, 1.0};
  EarthColumnOperator bop(g, Box3::whole(g));
  const int i = 8, j = 16 - 1 - 8;
  for (int power : {1, 2}) {
    EqualityConstraint con{&bop, std::vector<float>(std::size_t(bop.range_size()), 0.0f)};
    con.weight_power = power;
    con.data[std::size_t(8) * 16 + 8] = 14.0f;  // the column's sum: 4 now, 14 wanted
    Field x(g, Box3::whole(g)), work = bop.make_domain();
    x.at(i, j, 4) = 1.0f;
    x.at(i, j, 11) = 3.0f;
    enforce_constraint(con, x, work, 1, 0);
    double sum = 0;
    for (int k = 0; k < 16; ++k) sum += x.at(i, j, k);
    EXPECT_NEAR(sum * g.voxel_size, 14.0, 1e-4) << power;
    const double dim = x.at(i, j, 4) - 1.0, bright = x.at(i, j, 11) - 3.0, empty = x.at(i, j, 0);
    const double want = power == 1 ? 3.2 / 1.2 : 4.7 / 0.7;
    EXPECT_NEAR(bright / dim, want, 1e-3 * want) << power;
    EXPECT_NEAR(empty / dim, power == 1 ? 0.2 / 1.2 : 0.2 / 0.7, 1e-3) << power;
  }
}

TEST(Constraint, FineRestGoesOntoTheBrightestVoxel) {
  // Every column of a 28 × 28 patch holds two voxels of x (1 and 3, x̄ = 2)
  // and wants 2 more; one column also wants a spike of 6. Placed in one
  // metric (x²/x̄ + ε), every column's increments go 4.7 : 0.7 to the bright
  // voxel. With fine_sigma the spike, the rest's fine part, goes in
  // x³/x̄² + ε (6.95 : 0.45): its column's bright voxel takes a larger share,
  // while a column of the smooth part far from the spike keeps 4.7 : 0.7.
  // Every column's sum is met exactly either way.
  const int n = 32;
  const VolumeGeometry g{{n, n, n}, 1.0};
  EarthColumnOperator bop(g, Box3::whole(g));
  const auto pixel = [&](int i, int j) { return std::size_t(n - 1 - j) * n + i; };  // row 0 the top
  double ratio[2][2];  // [fine_sigma off, on][the spike's column, the smooth column]
  for (int on : {0, 1}) {
    EqualityConstraint con{&bop, std::vector<float>(std::size_t(bop.range_size()), 0.0f)};
    con.weight_power = 2;
    con.fine_sigma = on ? 1.5 : 0.0;
    Field x(g, Box3::whole(g)), work = bop.make_domain();
    for (int j = 2; j < 30; ++j)
      for (int i = 2; i < 30; ++i) {
        x.at(i, j, 8) = 1.0f;
        x.at(i, j, 22) = 3.0f;
        con.data[pixel(i, j)] = 6.0f;
      }
    con.data[pixel(10, 10)] += 6.0f;
    enforce_constraint(con, x, work, 1, 0);
    for (int j = 2; j < 30; ++j)
      for (int i = 2; i < 30; ++i) {
        double sum = 0;
        for (int k = 0; k < n; ++k) sum += x.at(i, j, k);
        ASSERT_NEAR(sum, con.data[pixel(i, j)], 1e-4 * con.data[pixel(i, j)]) << i << " " << j << " " << on;
      }
    int c = 0;
    for (auto [i, j] : {std::pair{10, 10}, std::pair{21, 21}}) ratio[on][c++] = (x.at(i, j, 22) - 3.0) / (x.at(i, j, 8) - 1.0);
  }
  std::printf("bright : dim increments, one metric: spike %.2f, smooth %.2f; fine part apart: %.2f, %.2f\n",
              ratio[0][0], ratio[0][1], ratio[1][0], ratio[1][1]);
  EXPECT_NEAR(ratio[0][0], 4.7 / 0.7, 0.01 * 4.7 / 0.7);
  EXPECT_NEAR(ratio[0][1], 4.7 / 0.7, 0.01 * 4.7 / 0.7);
  EXPECT_GT(ratio[1][0], 1.3 * ratio[0][0]);
  EXPECT_NEAR(ratio[1][1], ratio[0][1], 0.02 * ratio[0][1]);
}

TEST(Constraint, CorrectionThatTakesAwayComesOffTheBrightestVoxel) {
  // The ray of the test above, its pixel now darker than x (4 now, 3
  // wanted). With p = 2 the loss is placed by x³/x̄² + ε: 6.95 on the bright
  // voxel against 0.45 on the dim one (x²/x̄ + ε gave 4.7 against 0.7), so the
  // dim one keeps 94 % of its light. The empty voxels' share (ε) would go
  // below zero; the exact projection of the columns clamps them and meets
  // the pixel in the one step.
  const VolumeGeometry g{{16, 16, 16}, 1.0};
  EarthColumnOperator bop(g, Box3::whole(g));
  const int i = 8, j = 16 - 1 - 8;
  EqualityConstraint con{&bop, std::vector<float>(std::size_t(bop.range_size()), 0.0f)};
  con.weight_power = 2;
  con.data[std::size_t(8) * 16 + 8] = 3.0f;
  Field x(g, Box3::whole(g)), work = bop.make_domain();
  x.at(i, j, 4) = 1.0f;
  x.at(i, j, 11) = 3.0f;
  enforce_constraint(con, x, work, 1, 0);
  double sum = 0;
  for (int k = 0; k < 16; ++k) {
    sum += x.at(i, j, k);
    if (k != 4 && k != 11) {
      EXPECT_EQ(x.at(i, j, k), 0.0f) << k;
    }
  }
  EXPECT_NEAR(sum * g.voxel_size, 3.0, 1e-5);
  const double dim = 1.0 - x.at(i, j, 4), bright = 3.0 - x.at(i, j, 11);
  EXPECT_NEAR(bright / dim, 6.95 / 0.45, 1e-3 * 6.95 / 0.45);
  EXPECT_NEAR(dim, 0.45 / 7.4, 1e-5);
}

TEST(Fista, EmissionRadiusKeepsXZeroOutsideItsBall) {
  // Inconsistent data (each view sees a different ball) leave emission all
  // over the cube; with an emission radius x is exactly 0 beyond it, the
  // start included, and the fit inside is as close to the truth.
  Problem p = make_problem("ball", 20, 8);
  std::vector<float> shifted(std::size_t(p.a->range_size()));
  Field moved(p.g, Box3::whole(p.g));
  moved.from_dense(make_phantom("box", p.g).data());
  p.a->apply(moved, shifted.data());
  for (std::size_t k = 0; k < p.b.images.size(); k += 2) {
    auto img = std::make_shared<std::vector<float>>(shifted.begin() + p.b.offsets[k], shifted.begin() + p.b.offsets[k + 1]);
    p.b.images[k] = img;
  }
  FistaOptions o;
  o.iterations = 30;
  auto outside = [&](const Field& x, double radius) {
    int count = 0;
    for (int k = 0; k < 20; ++k)
      for (int j = 0; j < 20; ++j)
        for (int i = 0; i < 20; ++i) count += norm(p.g.voxel_position(i, j, k)) > radius && x.at(i, j, k) != 0.0f;
    return count;
  };
  Field free_x;
  fista(*p.a, p.b, TauField{}, nullptr, free_x, o);
  EXPECT_GT(outside(free_x, 7.0), 100);  // the box's corners reach beyond the ball
  Field x = p.a->make_domain();
  x.fill(1.0f);  // a start with emission everywhere
  o.warm_start = true;
  o.emission_radius = 7.0;
  fista(*p.a, p.b, TauField{}, nullptr, x, o);
  EXPECT_EQ(outside(x, 7.0), 0);
  EXPECT_TRUE(nonnegative(x));
  EXPECT_LE(relative_squared_error(x, p.truth), relative_squared_error(free_x, p.truth));
}

}  // namespace
}  // namespace neb

namespace neb {
namespace {

// With the column-sum Earth view (B W Bᵀ diagonal) each constraint step is
// the exact weighted projection: one step meets Bx = c to float rounding
// when no voxel is clamped (c above Bx everywhere), where the projector's
// CG steps leave a residual.
TEST(Constraint, ExactEarthColumnsProjectInOneStep) {
  const VolumeGeometry g{{12, 12, 12}, 1.0};
  Field x(g, Box3::whole(g));
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<float> dense(std::size_t(g.voxel_count()));
  for (float& v : dense) v = u(rng) * u(rng);  // every column its own sum
  x.from_dense(dense.data());
  auto column = std::make_unique<EarthColumnOperator>(g, Box3::whole(g));
  ProjectionOperator general(Projector(g, Box3::whole(g), {earth_view(12, 12, 1.0)}));
  EqualityConstraint con{column.get(), std::vector<float>(144)};
  column->apply(x, con.data.data());
  for (std::size_t i = 0; i < con.data.size(); ++i) con.data[i] = 1.3f * con.data[i] + 0.2f;
  Field a = x, work = x;
  const double before = enforce_constraint(con, a, work, 0, 0);
  const double exact = enforce_constraint(con, a, work, 1, 4);
  con.op = &general;
  Field b = x;
  const double cg = enforce_constraint(con, b, work, 1, 4);
  EXPECT_GT(before, 0.1);
  EXPECT_LT(exact, 1e-5);
  EXPECT_LT(exact, 0.1 * cg) << cg;
  EXPECT_TRUE(nonnegative(a));
  // Darker than x (0.4 of each column): the step takes away, voxels clamp at
  // zero, and the per-column projection (project_nonnegative) still meets the
  // view in one step. The clamped step max(x + D Bᵀz, 0) left 0.015 of it.
  con.op = column.get();
  con.weight_power = 2;
  column->apply(x, con.data.data());
  for (float& c : con.data) c *= 0.4f;
  Field d = x;
  EXPECT_LT(enforce_constraint(con, d, work, 1, 0), 1e-5);
  EXPECT_TRUE(nonnegative(d));
}

// MaskedOperator (solvers/operator.h) is W A with its exact adjoint, and
// passes W·diag(B D Bᵀ) on for the Earth view's columns.
TEST(Solver, MaskedOperatorIsWAAndItsAdjoint) {
  const VolumeGeometry g{{12, 12, 12}, 1.0};
  std::vector<View> views = {earth_view(12, 12, 1.0), earth_view(12, 12, 1.0)};
  views[1].direction = rotate(views[1].direction, {0, 1, 0}, 0.7);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  auto mask = std::make_shared<std::vector<float>>(144);
  for (float& w : *mask) w = u(rng) < 0.3f ? 0.0f : 1.0f;
  const auto whole = Box3::whole(g);
  const MaskedOperator a(std::make_unique<ProjectionOperator>(Projector(g, whole, views)), {mask, mask}, {0, 144, 288});
  const ProjectionOperator bare{Projector(g, whole, views)};
  std::vector<float> dense(std::size_t(g.voxel_count()));
  for (float& v : dense) v = u(rng);
  Field x(g, whole);
  x.from_dense(dense.data());
  std::vector<float> ax(288), bx(288), y(288);
  a.apply(x, ax.data());
  bare.apply(x, bx.data());
  for (int i = 0; i < 288; ++i) EXPECT_FLOAT_EQ(ax[i], (*mask)[i % 144] * bx[i]);
  for (float& v : y) v = u(rng);
  Field aty(g, whole);
  a.adjoint(y.data(), aty);
  double lhs = 0, rhs = 0;
  for (int i = 0; i < 288; ++i) lhs += double(ax[i]) * y[i];
  const std::vector<float> xd = x.to_dense(), ad = aty.to_dense();
  for (std::size_t i = 0; i < xd.size(); ++i) rhs += double(xd[i]) * ad[i];
  EXPECT_NEAR(lhs, rhs, 1e-5 * std::abs(lhs));
  // The Earth view's exact normal diagonal, masked.
  const MaskedOperator b(std::make_unique<EarthColumnOperator>(g, whole), {mask}, {0, 144});
  const EarthColumnOperator bb(g, whole);
  std::vector<float> d(144), dd(144);
  ASSERT_TRUE(b.normal_diagonal(x, d.data()));
  ASSERT_TRUE(bb.normal_diagonal(x, dd.data()));
  for (int i = 0; i < 144; ++i) EXPECT_FLOAT_EQ(d[i], (*mask)[i] * dd[i]);
}

}  // namespace
}  // namespace neb
