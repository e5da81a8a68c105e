// Coarse to fine (schedule/multilevel.h): the coarse grid and views describe
// the same world (coarse projections of a restricted smooth volume equal the
// 2×2 means of the fine projections), prolongation is exact on linear fields,
// τ keeps the objective's balance, λmax halves per finer level, and a
// multilevel solve reaches a smaller error than the fine level alone for the
// same fine iterations.
#include <gtest/gtest.h>

#include <fstream>

#include <cmath>

#include "nebula3d/projectors/projection_operator.h"
#include "nebula3d/phantoms/phantom.h"
#include "nebula3d/schedule/multilevel.h"
#include "test_dir.h"
#include "test_jobs.h"
#include "nebula3d/schedule/reconstruct.h"
#include "nebula3d/projectors/projector.h"
#include "nebula3d/solvers/fista.h"
#include "nebula3d/symmetry/cameras.h"

namespace neb {
namespace {

// A smooth blob (a Gaussian of σ = n/6 voxels) on the n³ grid.
Field blob(const VolumeGeometry& g) {
  Field x(g, Box3::whole(g));
  const double s = g.size.x * g.voxel_size / 6;
  for (int k = 0; k < g.size.z; ++k)
    for (int j = 0; j < g.size.y; ++j)
      for (int i = 0; i < g.size.x; ++i) {
        const Vec3 p = g.voxel_position(i, j, k) - Vec3{0.1 * s, -0.2 * s, 0.15 * s};
        x.at(i, j, k) = float(std::exp(-dot(p, p) / (2 * s * s)));
      }
  return x;
}

std::vector<View> oblique_views(int n) {
  CameraSetup cs;
  cs.symmetry = Symmetry::spherical;
  cs.views = 6;
  cs.width = cs.height = n;
  return make_symmetry_views(cs);
}

double relative_difference(const std::vector<float>& a, const std::vector<float>& b) {
  double d = 0, n = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    d += (double(a[i]) - b[i]) * (double(a[i]) - b[i]);
    n += double(b[i]) * b[i];
  }
  return std::sqrt(d / n);
}

// The worst relative difference over the views between the coarse
// projections of the restricted blob and the 2×2 means of the fine ones.
double coarse_fine_mismatch(int n) {
  const VolumeGeometry g{{n, n, n}, 1.0};
  const VolumeGeometry c = coarser(g);
  const Field fine = blob(g);
  Field coarse(c, Box3::whole(c));
  restrict_field(fine, coarse);
  const std::vector<View> views = oblique_views(n);
  std::vector<View> cviews;
  for (const View& v : views) cviews.push_back(coarser(v));
  Projector pf(g, Box3::whole(g), views), pc(c, Box3::whole(c), cviews);
  std::vector<float> yf(std::size_t(pf.range_size())), yc(std::size_t(pc.range_size()));
  pf.forward(fine, yf.data());
  pc.forward(coarse, yc.data());
  double worst = 0;
  for (std::size_t k = 0; k < views.size(); ++k) {
    const std::vector<float> img(yf.begin() + pf.image_offset(int(k)), yf.begin() + pf.image_offset(int(k) + 1));
    const std::vector<float> mean = coarser_image(img, n, n);
    const std::vector<float> got(yc.begin() + pc.image_offset(int(k)), yc.begin() + pc.image_offset(int(k) + 1));
    worst = std::max(worst, relative_difference(got, mean));
  }
  return worst;
}

TEST(Multilevel, CoarseProjectionsAreMeansOfFineOnes) {
  const VolumeGeometry c = coarser(VolumeGeometry{{32, 32, 32}, 1.0});
  EXPECT_EQ(c.size.x, 16);
  EXPECT_DOUBLE_EQ(c.voxel_size, 2.0);
  // The same world on a grid twice as coarse: the difference is the
  // interpolation's, second order in the voxel size (a misplaced grid or
  // pixel would leave a first-order or constant difference).
  const double at32 = coarse_fine_mismatch(32), at64 = coarse_fine_mismatch(64);
  EXPECT_LT(at32, 0.02);
  EXPECT_LT(at64, at32 / 3) << at32 << " " << at64;
}

TEST(Multilevel, ProlongationIsExactOnLinearFieldsAndRestrictionOnConstants) {
  const VolumeGeometry g{{8, 10, 12}, 1.5};
  const VolumeGeometry c = coarser(g);
  Field lin(c, Box3::whole(c));
  auto f = [](Vec3 p) { return float(2 + 0.3 * p.x - 0.2 * p.y + 0.1 * p.z); };
  for (int k = 0; k < c.size.z; ++k)
    for (int j = 0; j < c.size.y; ++j)
      for (int i = 0; i < c.size.x; ++i) lin.at(i, j, k) = f(c.voxel_position(i, j, k));
  // Any brick of the fine grid.
  Field fine(g, {{0, 2, 3}, {8, 9, 12}});
  prolong_field(lin, fine);
  // Exact between the outermost coarse centres (fine voxels 1 … n−2).
  for (int k = 3; k < 11; ++k)
    for (int j = 2; j < 9; ++j)
      for (int i = 1; i < 7; ++i) EXPECT_NEAR(fine.at(i, j, k), f(g.voxel_position(i, j, k)), 1e-5);
  // The field vanishes one coarse voxel beyond the last centre: a quarter of the way there, ¾ of it.
  Field one(c, Box3::whole(c));
  one.fill(1.0f);
  Field whole(g, Box3::whole(g));
  prolong_field(one, whole);
  EXPECT_NEAR(whole.at(0, 5, 5), 0.75f, 1e-6);
  EXPECT_NEAR(whole.at(4, 5, 5), 1.0f, 1e-6);
  Field back(c, Box3::whole(c));
  whole.fill(3.0f);
  restrict_field(whole, back);
  for (int k = 0; k < c.size.z; ++k) EXPECT_FLOAT_EQ(back.at(1, 2, k), 3.0f);
}

// A correction that is a inside a ball and b outside it, carried up 8×
// (64³ → 512³ in a run, 8³ → 64³ here): each fine voxel gets its own side's
// value exactly, so the ball's edge is the fine grid's sphere. Plain
// trilinear weights blend the two across a coarse voxel on a staircase of
// the coarse grid's voxels, which the finer voxels inside the ball show.
TEST(Multilevel, ProlongedBySideKeepsEachSidesValues) {
  const VolumeGeometry g{{64, 64, 64}, 1.0}, c{{8, 8, 8}, 8.0};
  const double radius = 22.0;
  const float a = 2.0f, b = -0.5f, s = 1.0f;
  Field coarse(c, Box3::whole(c));
  for (int k = 0; k < 8; ++k)
    for (int j = 0; j < 8; ++j)
      for (int i = 0; i < 8; ++i) coarse.at(i, j, k) = norm(c.voxel_position(i, j, k)) <= radius ? a : b;
  const std::vector<std::uint8_t> cs = ball_taper(coarse, radius);
  Field side(g, Box3::whole(g)), plain(g, Box3::whole(g));
  side.fill(s);
  plain.fill(s);
  const std::vector<std::uint8_t> fs = ball_taper(side, radius);
  prolong_by_side(coarse, cs, side, fs);
  prolong_field(coarse, plain, true);
  int inside = 0, blended = 0;
  for (int k = 0; k < 64; ++k)
    for (int j = 0; j < 64; ++j)
      for (int i = 0; i < 64; ++i) {
        const bool in = fs[std::size_t(side.index(i, j, k))] != 0;
        ASSERT_EQ(in, norm(g.voxel_position(i, j, k)) <= radius);
        // Within the grid's outermost coarse centres (fine 4 … 59), where
        // the halo takes no weight.
        if (std::min({i, j, k}) < 4 || std::max({i, j, k}) > 59) continue;
        EXPECT_NEAR(side.at(i, j, k), in ? s + a : s + b, 1e-5) << i << " " << j << " " << k;
        inside += in;
        blended += in && plain.at(i, j, k) < s + a - 0.1f;
      }
  EXPECT_GT(inside, 5000);
  EXPECT_GT(blended, 1000);  // what plain weights do to the rim
  // The sum is clipped at 0, as a correction on a start is.
  Field low(g, Box3::whole(g));
  prolong_by_side(coarse, cs, low, fs);
  EXPECT_FLOAT_EQ(low.at(32, 32, 60), 0.0f);
  EXPECT_FLOAT_EQ(low.at(32, 32, 32), a);
}

TEST(Multilevel, TauKeepsTheBalanceAtTheSameWorldPoint) {
  const VolumeGeometry g{{16, 16, 16}, 1.0};
  const VolumeGeometry c = coarser(g);
  TauField radial;
  radial.kind = TauField::Kind::radial;
  radial.value = 0.7;
  TauField axial = radial;
  axial.kind = TauField::Kind::axial;
  axial.axis = normalized(Vec3{1, 1, 0});
  TauField constant;
  constant.value = 0.3;
  for (const TauField& t : {radial, axial, constant}) {
    const TauField tc = coarser_tau(t, g);
    // Coarse voxel (3, 5, 6) sits between fine voxels 6, 7 / 10, 11 / 12, 13.
    const Vec3 p = c.voxel_position(3, 5, 6);
    if (t.kind == TauField::Kind::constant) {
      EXPECT_DOUBLE_EQ(tc.at(c, 3, 5, 6), 2 * t.value);
    } else {
      // 2·τ_fine at that world point, r in fine voxels.
      const Vec3 d = t.kind == TauField::Kind::radial ? p : p - dot(p, t.axis) * t.axis;
      EXPECT_NEAR(tc.at(c, 3, 5, 6), 2 * t.value * norm(d) / g.voxel_size, 1e-9);
    }
  }
  // A τ volume: 2× the 2×2×2 mean.
  auto s = std::make_shared<std::vector<float>>(std::size_t(g.voxel_count()));
  for (std::size_t i = 0; i < s->size(); ++i) (*s)[i] = float(i % 7);
  TauField vol;
  vol.kind = TauField::Kind::volume;
  vol.samples = s;
  const TauField vc = coarser_tau(vol, g);
  double sum = 0;
  for (int c8 = 0; c8 < 8; ++c8) sum += vol.at(g, 2 + (c8 & 1), 4 + (c8 >> 1 & 1), 6 + (c8 >> 2));
  EXPECT_NEAR(vc.at(c, 1, 2, 3), 2 * sum / 8, 1e-5);
}

TEST(Multilevel, LargestEigenvalueHalvesPerFinerLevel) {
  const VolumeGeometry g{{32, 32, 32}, 1.0};
  const std::vector<View> views = oblique_views(32);
  std::vector<View> cviews;
  for (const View& v : views) cviews.push_back(coarser(v));
  const ProjectionOperator af(Projector(g, Box3::whole(g), views));
  const ProjectionOperator ac(Projector(coarser(g), Box3::whole(coarser(g)), cviews));
  Field v = ac.make_domain();
  const double lc = largest_eigenvalue(ac, 200, 1e-7, 0, &v);
  const double lf = largest_eigenvalue(af, 200, 1e-7, 0);
  EXPECT_NEAR(lf / lc, 0.5, 0.02);
  // From the coarse eigenvector, one quotient is enough and within 0.5 % of λmax.
  Field w = af.make_domain();
  prolong_field(v, w);
  const double warm = largest_eigenvalue(af, 30, 1e-4, 0.003, &w, lc / 2);
  EXPECT_LE(warm, lf * (1 + 1e-6));
  EXPECT_GT(warm, lf * 0.995);
}

TEST(Multilevel, PossibleLevelsKeepSizesEven) {
  const VolumeGeometry g{{128, 128, 128}, 1.0};
  std::vector<View> views{earth_view(128, 128, 1.0)};
  EXPECT_EQ(possible_levels(g, views, 3), 3);   // 128, 64, 32
  EXPECT_EQ(possible_levels(g, views, 5), 3);   // 16 would be below 32
  EXPECT_EQ(possible_levels(g, views, 5, 8), 5);
  views.push_back(earth_view(100, 101, 1.0));   // an odd image height stops at once
  EXPECT_EQ(possible_levels(g, views, 3), 1);
  EXPECT_EQ(possible_levels({{96, 96, 96}, 1.0}, {earth_view(96, 96, 1.0)}, 3), 2);  // 48 (24 < 32)
}

using test::axial_job;

// A phantom's axial job: the views, and every view's image the phantom's
// exact Earth view.
struct PhantomJob {
  ReconstructJob job;
  std::vector<float> truth;
  std::shared_ptr<std::vector<float>> earth;
};
PhantomJob phantom_job(const std::string& name, int n, int views, double jitter) {
  PhantomJob p;
  const VolumeGeometry g{{n, n, n}, 1.0};
  p.truth = make_phantom(name, g);
  Field xt(g, Box3::whole(g));
  xt.from_dense(p.truth.data());
  p.job = axial_job(n, views, jitter);
  Projector earth(g, Box3::whole(g), {p.job.views[0]});
  p.earth = std::make_shared<std::vector<float>>(std::size_t(n) * n);
  earth.forward(xt, p.earth->data());
  p.job.channel_images = {std::vector<std::shared_ptr<const std::vector<float>>>(p.job.views.size(), p.earth)};
  return p;
}

double relative_error(const std::vector<float>& r, const std::vector<float>& truth) {
  return relative_difference(r, truth);
}

// A symmetric phantom from jittered axial views with the Earth view enforced:
// two coarser levels give a smaller error than the fine level alone, for the
// same fine iterations.
TEST(Multilevel, CoarseLevelsReachASmallerErrorForTheSameFineIterations) {
  PhantomJob p = phantom_job("bipolar", 32, 32, 0);
  ReconstructJob& job = p.job;
  job.options.iterations = 4;
  job.options.inner = 2;
  job.quiet = true;
  auto error = [&](const BrickResult& r) { return relative_error(r.data, p.truth); };
  job.levels = 1;
  const double single = error(run_reconstruction(job));
  job.levels = 2;
  job.coarse_iterations = 20;
  const double multi = error(run_reconstruction(job));
  EXPECT_LT(multi, 0.8 * single) << single << " " << multi;
}

TEST(CoarseToFine, ProbedPowerIterationFindsTheSameLipschitzConstant) {
  // probe_power: λmax on a grid half as fine, its eigenvector prolonged,
  // then one or two quotients at the level itself. L must agree with the
  // full power iteration to well inside the 5 % margin, and never exceed
  // λmax (a Rayleigh quotient cannot).
  const int n = 32;
  ReconstructJob job = axial_job(n, 24, 4);
  auto img = std::make_shared<std::vector<float>>(std::size_t(n) * n, 0.1f);
  job.channel_images = {std::vector<std::shared_ptr<const std::vector<float>>>(job.views.size(), img)};
  job.options.iterations = 1;
  job.options.inner = 0;
  job.quiet = true;
  const std::string dir = test::test_dir("multilevel_test_files");
  auto lipschitz = [&](bool probe) {
    job.probe_power = probe;
    job.log_json = dir + (probe ? "/probe.json" : "/full.json");
    run_reconstruction(job);
    std::ifstream in(job.log_json);
    const nlohmann::json log = nlohmann::json::parse(in);
    return log["levels"][0]["lipschitz"].get<double>();
  };
  const double full = lipschitz(false), probed = lipschitz(true);
  EXPECT_NEAR(probed / full, 1.0, 0.01) << full << " " << probed;
  EXPECT_LE(probed, full * 1.0001);
}

}  // namespace
}  // namespace neb

namespace neb {
namespace {

// Any ratio (the solve level, issue #22): area averaging keeps an image's
// mean and a constant; the trilinear prolongation from a coarse grid of the
// same world cube is exact on linear fields between the outermost coarse
// centres, whatever N/M.
TEST(Multilevel, AnyRatioKeepsMeansAndLinearFields) {
  std::vector<float> img(20 * 20);
  for (std::size_t i = 0; i < img.size(); ++i) img[i] = float(i % 7) + 0.5f * float(i / 20);
  const std::vector<float> small = scaled_image(img, 20, 20, 8, 8);
  double a = 0, b = 0;
  for (float v : img) a += v;
  for (float v : small) b += v;
  EXPECT_NEAR(a / img.size(), b / small.size(), 1e-4);
  const std::vector<float> flat = scaled_image(std::vector<float>(400, 2.5f), 20, 20, 6, 6);
  for (float v : flat) EXPECT_NEAR(v, 2.5f, 1e-5);

  const VolumeGeometry g{{30, 30, 30}, 1.0};
  const VolumeGeometry c = scaled(g, 12);
  EXPECT_DOUBLE_EQ(c.voxel_size, 2.5);
  const View v = scaled(earth_view(30, 30, 1.0), g, c);
  EXPECT_EQ(v.width, 12);
  EXPECT_DOUBLE_EQ(v.pixel_size, 2.5);
  Field lin(c, Box3::whole(c));
  auto f = [](Vec3 p) { return float(3 + 0.2 * p.x - 0.1 * p.y + 0.05 * p.z); };
  for (int k = 0; k < 12; ++k)
    for (int j = 0; j < 12; ++j)
      for (int i = 0; i < 12; ++i) lin.at(i, j, k) = f(c.voxel_position(i, j, k));
  Field fine(g, {{0, 0, 4}, {30, 30, 25}});
  prolong_field(lin, fine);
  const double edge = 0.5 * (12 - 1) * 2.5;  // the outermost coarse centres
  int checked = 0;
  for (int k = 4; k < 25; ++k)
    for (int j = 0; j < 30; ++j)
      for (int i = 0; i < 30; ++i) {
        const Vec3 p = g.voxel_position(i, j, k);
        if (std::abs(p.x) > edge || std::abs(p.y) > edge || std::abs(p.z) > edge) continue;
        EXPECT_NEAR(fine.at(i, j, k), f(p), 1e-4);
        ++checked;
      }
  EXPECT_GT(checked, 10000);
  // With `add`: a correction on a start, clamped at zero.
  Field start(g, Box3::whole(g));
  start.fill(-100.0f);
  prolong_field(lin, start, true);
  EXPECT_EQ(start.at(15, 15, 15), 0.0f);
  // τ keeps its balance: K·r becomes s²·K at the solve grid.
  TauField t;
  t.kind = TauField::Kind::radial;
  t.value = 0.5;
  EXPECT_DOUBLE_EQ(scaled_tau(t, g, c).value, 0.5 * 2.5 * 2.5);
}

// The hold level: FISTA at the solve size, the job's N³ from the symmetric
// start plus the prolonged correction, held to the Earth view by exact
// column-sum steps. On an asymmetric phantom (a bipolar nebula with clumps)
// the Earth view is met at N and the volume is as close to the truth as
// FISTA's at N with the same iterations (which costs far more).
TEST(CoarseToFine, HoldLevelMeetsTheEarthViewAtTheFullSize) {
  const int n = 48;
  const VolumeGeometry g{{n, n, n}, 1.0};
  PhantomJob p = phantom_job("bipolar-clumps", n, 32, 4);
  ReconstructJob& job = p.job;
  const std::vector<float>& truth = p.truth;
  const std::shared_ptr<std::vector<float>>& img = p.earth;
  Projector earth(g, Box3::whole(g), {job.views[0]});
  job.options.iterations = 4;
  job.options.inner = 2;
  job.options.final_inner = 2;
  job.exact_earth = true;
  job.quiet = true;
  auto error = [&](const std::vector<float>& r) { return relative_error(r, truth); };
  auto earth_residual = [&](const std::vector<float>& r) {
    Field x(g, Box3::whole(g));
    x.from_dense(r.data());
    std::vector<float> y(img->size());
    earth.forward(x, y.data());
    return relative_difference(y, *img);
  };
  const std::string log = ::testing::TempDir() + "/hold_log.json";
  job.log_json = log;
  const double at_n = error(run_reconstruction(job).data);
  job.solve_size = 24;
  const BrickResult held = run_reconstruction(job);
  EXPECT_LT(earth_residual(held.data), 5e-3);  // measured 0.0029 (the start: 0.5)
  EXPECT_LT(error(held.data), 1.3 * at_n) << at_n;
  std::ifstream in(log);
  const auto doc = nlohmann::json::parse(in);
  EXPECT_EQ(doc["size"], n);
  EXPECT_EQ(doc["levels"][0]["size"], 24);
  EXPECT_TRUE(doc["levels"].back()["hold"].get<bool>());
}

}  // namespace
}  // namespace neb
