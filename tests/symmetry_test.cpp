// Proves the virtual cameras of CONTRACT §3: axial views are perpendicular to
// their (jittered) axis and within ±90° of the Earth view; without jitter they
// are rotations about the axis itself; spherical directions are uniform (a
// χ² test over octants and a mean-vector test); the Earth view is view 0; the
// same seed gives the same views. The symmetric (Abel) inversion: the
// transforms of a Gaussian and of a uniform ball against their closed forms,
// exact round trips, and axisymmetric fields at any axis angle recovered from
// their Earth view, whose exact projection they then reproduce; the average
// over the cameras' axis tilts against a Monte Carlo of tilted axes.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "nebula3d/core/error.h"
#include "nebula3d/projectors/projector.h"
#include "nebula3d/symmetry/abel.h"
#include "nebula3d/symmetry/cameras.h"

namespace neb {
namespace {

TEST(Cameras, AxialViewsAreFrontViewsPerpendicularToTheAxis) {
  for (double jitter : {0.0, 4.0})
    for (double theta : {0.0, 30.0, 95.0}) {
      CameraSetup s;
      s.axis_angle_deg = theta;
      s.views = 200;
      s.jitter = jitter;
      const auto views = make_symmetry_views(s);
      ASSERT_EQ(views.size(), 200u);
      EXPECT_TRUE(views[0].constraint);
      EXPECT_NEAR(views[0].direction.z, -1.0, 1e-12);
      const Vec3 a = axial_axis(theta);
      for (const View& v : views) {
        // Rotation about a tilted axis keeps the direction ⟂ to that axis; the
        // tilt is at most J, so |d·a| ≤ sin J.
        EXPECT_LE(std::abs(dot(v.direction, a)), std::sin(jitter * M_PI / 180.0) + 1e-9);
        EXPECT_LE(v.direction.z, 1e-9);  // a front view: within ±90° of the Earth view
        EXPECT_NEAR(dot(v.direction, v.up), 0.0, 1e-12);
      }
    }
}

// --inclination (issue #26): the cameras turn about the inclined axis
// a = (−sin θ cos i, cos θ cos i, sin i), so every unjittered view keeps the
// Earth view's angles to it (d·a = −sin i, up·a = cos θ cos i), the Earth
// view is the first and the constraint; the turns cover the full circle; with jitter J the axis
// of each lies within J of a. At i = 0 the views are today's.
TEST(Cameras, ViewsTurnAboutTheInclinedAxis) {
  for (double theta : {0.0, 40.0})
    for (double incl : {30.0, -55.0}) {
      CameraSetup s;
      s.axis_angle_deg = theta;
      s.inclination_deg = incl;
      s.views = 200;
      const auto views = make_symmetry_views(s);
      ASSERT_EQ(views.size(), 200u);
      EXPECT_TRUE(views[0].constraint);
      EXPECT_NEAR(views[0].direction.z, -1.0, 1e-12);
      const Vec3 a = axial_axis(theta, incl);
      EXPECT_NEAR(norm(a), 1.0, 1e-12);
      EXPECT_NEAR(a.z, std::sin(incl * M_PI / 180), 1e-12);  // +end toward the observer for i > 0
      int behind = 0;
      for (const View& v : views) {
        EXPECT_NEAR(dot(v.direction, a), -std::sin(incl * M_PI / 180), 1e-9);
        EXPECT_NEAR(dot(v.up, a), a.y, 1e-9);  // the Earth view's up (0, 1, 0)
        behind += v.direction.z > 0;
      }
      // A turn by φ looks from behind (d_z > 0) where cos φ < −tan² i: for
      // i = 30° the turns beyond ±109.5°, 39 % of a full circle.
      if (std::abs(incl) < 45) {
        EXPECT_GT(behind, 50);
      }
      s.jitter = 4;
      for (const View& v : make_symmetry_views(s))
        EXPECT_NEAR(dot(v.direction, a), -std::sin(incl * M_PI / 180), std::sin(4 * M_PI / 180) + 1e-9);
    }
  CameraSetup flat;
  flat.axis_angle_deg = 25;
  CameraSetup zero = flat;
  zero.inclination_deg = 0;
  const auto a = make_symmetry_views(flat), b = make_symmetry_views(zero);
  for (std::size_t k = 0; k < a.size(); ++k) EXPECT_EQ(a[k].direction.x, b[k].direction.x);
  EXPECT_EQ(axial_axis(25).x, axial_axis(25, 0).x);
  zero.inclination_deg = 90;
  EXPECT_THROW(make_symmetry_views(zero), InputError);
}

TEST(Cameras, UniformAxialViewsAreEvenlySpaced) {
  CameraSetup s;
  s.distribution = Distribution::uniform;
  s.views = 8;
  const auto views = make_symmetry_views(s);
  ASSERT_EQ(views.size(), 8u);
  std::vector<double> angles;
  for (const View& v : views) angles.push_back(std::atan2(-v.direction.x, -v.direction.z) * 180 / M_PI);
  std::sort(angles.begin(), angles.end());
  for (std::size_t i = 1; i < angles.size(); ++i) EXPECT_NEAR(angles[i] - angles[i - 1], 22.5, 1e-9);
  EXPECT_NEAR(angles.front(), -90.0, 1e-9);
}

TEST(Cameras, SphericalDirectionsAreUniform) {
  for (Distribution dist : {Distribution::random, Distribution::uniform}) {
    CameraSetup s;
    s.symmetry = Symmetry::spherical;
    s.distribution = dist;
    s.views = 4000;
    const auto views = make_symmetry_views(s);
    int octant[8] = {};
    Vec3 mean{};
    for (const View& v : views) {
      octant[(v.direction.x > 0) + 2 * (v.direction.y > 0) + 4 * (v.direction.z > 0)]++;
      mean = mean + v.direction;
    }
    double chi2 = 0;
    for (int o : octant) chi2 += (o - 500.0) * (o - 500.0) / 500.0;
    EXPECT_LT(chi2, 24.3);  // χ²(7) at p = 0.001
    EXPECT_LT(norm((1.0 / views.size()) * mean), 4.0 / std::sqrt(double(views.size())));
  }
}

TEST(Cameras, SameSeedSameViews) {
  CameraSetup s;
  s.symmetry = Symmetry::spherical;
  s.jitter = 2;
  s.seed = 99;
  const auto a = make_symmetry_views(s), b = make_symmetry_views(s);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].direction.x, b[i].direction.x);
    EXPECT_EQ(a[i].offset.y, b[i].offset.y);
  }
  s.seed = 100;
  EXPECT_NE(make_symmetry_views(s)[3].direction.x, a[3].direction.x);
  // Centre jitter stays within J voxels, in the image plane.
  for (const View& v : a) {
    EXPECT_LE(norm(v.offset), 2.0 + 1e-12);
    EXPECT_NEAR(dot(v.offset, v.direction), 0.0, 1e-12);
  }
}

TEST(Abel, GaussianProjectsToAGaussian) {
  // f(r) = exp(−r²/2σ²) projects to √(2π)σ·exp(−x²/2σ²); the piecewise-linear
  // profile's projection is within 0.2 % of the peak (σ = 6 nodes), and the
  // inversion of the closed form returns f within 1 % of its peak.
  const double sigma = 6, h = 1;
  std::vector<double> f(60), exact(60);
  for (int k = 0; k < 60; ++k) {
    f[k] = std::exp(-k * k / (2 * sigma * sigma));
    exact[k] = std::sqrt(2 * M_PI) * sigma * std::exp(-k * k / (2 * sigma * sigma));
  }
  const std::vector<double> p = abel_project(f, h);
  for (int k = 0; k < 60; ++k) EXPECT_NEAR(p[k], exact[k], 2e-3 * exact[0]) << k;
  const std::vector<double> back = abel_invert(exact, h);
  for (int k = 0; k < 60; ++k) EXPECT_NEAR(back[k], f[k], 1e-2) << k;
}

TEST(Abel, UniformBallProjectsToItsChords) {
  // A ball of radius R = 20 (spacing 0.5): chords 2√(R² − x²). Its inversion
  // is 1 inside within 3 % (but for the last 4 nodes, where the linear
  // profile cannot follow the step and rings) and 0 outside.
  const double h = 0.5, R = 20;
  std::vector<double> p(60);
  for (int k = 0; k < 60; ++k) p[k] = k * h < R ? 2 * std::sqrt(R * R - k * h * k * h) : 0.0;
  const std::vector<double> f = abel_invert(p, h);
  for (int k = 0; k < 60; ++k) {
    if (k * h < R - 4 * h) {
      EXPECT_NEAR(f[k], 1.0, 0.03) << k;
    }
    if (k * h > R + h) {
      EXPECT_EQ(f[k], 0.0) << k;
    }
  }
}

TEST(Abel, InversionUndoesTheProjection) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<double> f(40);
  for (double& v : f) v = u(rng);
  const std::vector<double> back = abel_invert(abel_project(f, 0.7), 0.7);
  for (int k = 0; k < 40; ++k) EXPECT_NEAR(back[k], f[k], 1e-9) << k;
}

// Two Gaussian lobes along the axis at θ: f(s, ρ) = g(s)·exp(−ρ²/2a²) with
// g(s) = exp(−(|s| − d)²/2b²); its Earth view is g(s)·√(2π)a·exp(−x²/2a²).
double lobes(double s, double rho) {
  const double a = 5, b = 6, d = 10;
  return std::exp(-(std::abs(s) - d) * (std::abs(s) - d) / (2 * b * b)) * std::exp(-rho * rho / (2 * a * a));
}

// Relative L2 difference between the exact projector's Earth view of `f`
// (a whole n³ volume) and `img`.
double earth_view_error(const Field& f, const Image& img) {
  const VolumeGeometry& g = f.geometry();
  Projector earth(g, Box3::whole(g), {earth_view(g.size.x, g.size.y, g.voxel_size)});
  std::vector<float> back(std::size_t(g.size.x) * g.size.y);
  earth.forward(f, back.data());
  double d2 = 0, i2 = 0;
  for (std::size_t i = 0; i < back.size(); ++i) {
    d2 += (back[i] - img.data[i]) * (back[i] - img.data[i]);
    i2 += double(img.data[i]) * img.data[i];
  }
  return std::sqrt(d2 / i2);
}

TEST(Abel, AxisymmetricFieldRecoveredAtAnyAngle) {
  const int n = 48;
  const VolumeGeometry g{{n, n, n}, 1.0};
  for (double theta : {0.0, 37.0, 120.0}) {
    const double t = theta * M_PI / 180;
    const Vec3 a{-std::sin(t), std::cos(t), 0};
    Image img(n, n, 1);
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) {
        const Vec3 p{c - (n - 1) / 2.0, (n - 1) / 2.0 - r, 0};
        const double s = dot(p, a), x = norm(p - s * a);
        img.at(c, r) = float(lobes(s, 0) * std::sqrt(2 * M_PI) * 5 * std::exp(-x * x / (2 * 25.0)));
      }
    Field f(g, Box3::whole(g));
    axial_inversion(img, theta, f);
    double err = 0, norm2 = 0;
    for (int k = 0; k < n; ++k)
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
          const Vec3 p = g.voxel_position(i, j, k);
          const double s = dot(p, a), truth = lobes(s, norm(p - s * a));
          err += (f.at(i, j, k) - truth) * (f.at(i, j, k) - truth);
          norm2 += truth * truth;
        }
    EXPECT_LT(err / norm2, 1e-3) << theta;
    // The exact projector reproduces the Earth view within 2 % (L2; measured
    // 1.1 %: the sweep samples voxel centres, the projector integrates
    // their trilinear interpolant).
    EXPECT_LT(earth_view_error(f, img), 0.02) << theta;
  }
}

TEST(Abel, AxialInversionKeepsThinWallsOnAnEvenGrid) {
  // Two thin-walled shells along the axis (walls σ 1.2 voxels), sampled at
  // the voxels' centres and projected by the exact projector, as the
  // phantoms are. An even grid's centre lies between pixels: with the lines
  // and nodes on the pixels' centres no sample is interpolated, and the
  // inversion's own Earth view is within 1 % of the image (measured 0.39 %;
  // with nodes at whole pixels from the centre, sampled bilinearly as before
  // 2026-12-22, 5.6 %, bicubically 3.3 %). The axis along the grid's rows
  // (±90°) and the axis reversed (180°) are the same case turned.
  const int n = 48;
  const VolumeGeometry g{{n, n, n}, 1.0};
  for (double theta : {0.0, 90.0, 180.0, -90.0}) {
    const double t = theta * M_PI / 180;
    const Vec3 a{-std::sin(t), std::cos(t), 0};
    Field truth(g, Box3::whole(g));
    for (int k = 0; k < n; ++k)
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
          const Vec3 p = g.voxel_position(i, j, k);
          const double s = dot(p, a), rho = norm(p - s * a);
          const double r = std::hypot(std::abs(s) - 9, rho);
          truth.at(i, j, k) = float(std::exp(-(r - 8) * (r - 8) / (2 * 1.44)));
        }
    Projector earth(g, Box3::whole(g), {earth_view(n, n, 1.0)});
    Image img(n, n, 1);
    earth.forward(truth, img.data.data());
    Field f(g, Box3::whole(g));
    axial_inversion(img, theta, f);
    EXPECT_LT(earth_view_error(f, img), 0.01) << theta;
  }
}

// A profile table f(s, ρ) (profiles[reach + s][ρ], node units) from a function.
template <class F>
std::vector<std::vector<double>> profile_table(int reach, F f) {
  std::vector<std::vector<double>> t(std::size_t(2 * reach + 1), std::vector<double>(std::size_t(reach + 1)));
  for (int l = 0; l <= 2 * reach; ++l)
    for (int k = 0; k <= reach; ++k) t[std::size_t(l)][std::size_t(k)] = f(double(l - reach), double(k));
  return t;
}

TEST(Abel, TiltAverageLeavesFieldsOfTheRadiusAlone) {
  // A field of r = √(s² + ρ²) alone is spherically symmetric: no tilt of the
  // axis changes it. No jitter leaves any table as it is.
  const int reach = 60;
  const auto ball = profile_table(reach, [](double s, double rho) { return std::exp(-(s * s + rho * rho) / 800); });
  const auto averaged = tilt_averaged(ball, reach, 4.0);
  double worst = 0;
  for (std::size_t l = 0; l < ball.size(); ++l)
    for (std::size_t k = 0; k < ball[l].size(); ++k) {
      const double s = double(l) - reach;
      if (s * s + double(k * k) <= 50.0 * 50.0)  // circles that stay inside the table
        worst = std::max(worst, std::abs(averaged[l][k] - ball[l][k]));
    }
  EXPECT_LT(worst, 1e-3);  // interpolation along the circles
  EXPECT_EQ(tilt_averaged(ball, reach, 0.0), ball);
}

TEST(Abel, TiltAverageIsTheMeanOverTheCamerasTiltedAxes) {
  // A ring (a blob in the meridional plane at s = 25, ρ = 25, σ 2 nodes),
  // averaged over axes tilted by θ uniform in [0, 4°] toward a uniform
  // direction (cameras.h), by Monte Carlo with the exact rotation: p = (ρ, 0,
  // s) about the tilted axis a′ lies at s′ = p·a′ and ρ′ = √(|p|² − s′²).
  const int reach = 60;
  const auto blob = [](double s, double rho) {
    return std::exp(-((s - 25) * (s - 25) + (rho - 25) * (rho - 25)) / 8);
  };
  const auto table = profile_table(reach, blob);
  const auto averaged = tilt_averaged(table, reach, 4.0);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double jitter = 4.0 * M_PI / 180;
  double worst = 0, unaveraged = 0;
  for (int s = 19; s <= 31; s += 3)
    for (int rho = 19; rho <= 31; rho += 3) {
      const int samples = 40000;
      double mean = 0;
      for (int m = 0; m < samples; ++m) {
        const double theta = jitter * u(rng), psi = 2 * M_PI * u(rng);
        const double along = rho * std::sin(theta) * std::cos(psi) + s * std::cos(theta);
        mean += blob(along, std::sqrt(std::max(0.0, double(rho * rho + s * s) - along * along)));
      }
      mean /= samples;
      const double got = averaged[std::size_t(s + reach)][std::size_t(rho)];
      worst = std::max(worst, std::abs(got - mean));
      unaveraged = std::max(unaveraged, std::abs(table[std::size_t(s + reach)][std::size_t(rho)] - mean));
    }
  EXPECT_LT(worst, 0.01);       // first order in θ, interpolation, 40 000 samples
  EXPECT_GT(unaveraged, 0.08);  // the blur is real: the peak falls by about a tenth
}

TEST(Abel, InclinedSweepPutsAKnotWhereTheAxisLeans) {
  // A Gaussian knot on an axis leaning i toward the observer, at s0 along it:
  // its Earth view is a Gaussian at s0·cos i along the projected axis. The
  // inclined sweep stretches by 1/cos i, so the start's brightest voxel lies
  // at s0·a (a = axial_axis: +z toward the observer), not at s0·cos i in the
  // sky plane.
  const int n = 48;
  const VolumeGeometry g{{n, n, n}, 1.0};
  for (double inclination : {30.0, -30.0}) {
    const double theta = 20, s0 = 14, sigma = 2.5;
    const Vec3 a = axial_axis(theta, inclination), a0 = axial_axis(theta, 0);
    const double ci = std::cos(inclination * M_PI / 180);
    Image img(n, n, 1);
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) {
        const double x = c - (n - 1) / 2.0 - s0 * ci * a0.x, y = (n - 1) / 2.0 - r - s0 * ci * a0.y;
        img.at(c, r) = float(std::exp(-(x * x + y * y) / (2 * sigma * sigma)));
      }
    Field f(g, Box3::whole(g));
    axial_inversion(img, theta, f, 0.0, inclination);
    Vec3 best{};
    float top = -1;
    for (int k = 0; k < n; ++k)
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i)
          if (f.at(i, j, k) > top) {
            top = f.at(i, j, k);
            best = g.voxel_position(i, j, k);
          }
    const Vec3 want = s0 * a;
    EXPECT_LT(std::sqrt(dot(best - want, best - want)), 1.5) << inclination << ": " << best.x << " " << best.y << " "
                                                           << best.z;
  }
}

TEST(Abel, SphericalFieldRecovered) {
  // A Gaussian ball of σ 6 voxels: its Earth view is √(2π)·6·exp(−r²/72).
  const int n = 40;
  const VolumeGeometry g{{n, n, n}, 1.0};
  Image img(n, n, 1);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const double x = c - (n - 1) / 2.0, y = (n - 1) / 2.0 - r;
      img.at(c, r) = float(std::sqrt(2 * M_PI) * 6 * std::exp(-(x * x + y * y) / 72));
    }
  Field f(g, Box3::whole(g));
  spherical_inversion(img, f);
  double err = 0, norm2 = 0;
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const double truth = std::exp(-dot(g.voxel_position(i, j, k), g.voxel_position(i, j, k)) / 72);
        err += (f.at(i, j, k) - truth) * (f.at(i, j, k) - truth);
        norm2 += truth * truth;
      }
  EXPECT_LT(err / norm2, 1e-3);
}

TEST(Abel, PointSourceBallIsTheStarInTheEarthViewAndRoundFromTheSide) {
  // A slightly elliptical star (σ 1.3 × 1.0 px, two channels) off the
  // centre at a sub-pixel place: its ball's Earth view through the exact
  // projector is the star itself (the columns scaled); from the side its
  // flux is the same, it sits where the Earth view's ray through the star
  // meets the sky plane, its rows are the Earth view's (every volume that
  // holds the Earth view keeps its row sums) and its depth is the star's
  // mean width, between its two widths in the Earth view.
  const int n = 40;
  const VolumeGeometry g{{n, n, n}, 1.0};
  const double u = 26.3, v = 13.6;
  Image light(n, n, 2);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const double e = std::exp(-0.5 * ((c - u) * (c - u) / 1.69 + (r - v) * (r - v)));
      light.at(c, r, 0) = float(e);
      light.at(c, r, 1) = float(0.25 * e);
    }
  const View earth = earth_view(n, n, 1.0);
  const PointSource ps = point_source_ball(light, u, v, 7, earth, g);
  ASSERT_EQ(ps.profile.size(), 2u);
  EXPECT_NEAR(ps.centre.x, u - (n - 1) / 2.0, 1e-12);
  EXPECT_NEAR(ps.centre.y, (n - 1) / 2.0 - v, 1e-12);
  EXPECT_EQ(ps.centre.z, 0.0);
  View side = earth;  // along −x: its columns run along −z, its rows as the Earth view's
  side.direction = {-1, 0, 0};
  for (int ch = 0; ch < 2; ++ch) {
    Field x(g, Box3::whole(g));
    add_point_source(ps, ch, x);
    Projector p(g, Box3::whole(g), {earth, side});
    std::vector<float> views(2 * std::size_t(n) * n);
    p.forward(x, views.data());
    double d2 = 0, i2 = 0, flux_earth = 0, flux_side = 0, mc = 0, mr = 0;
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) {
        const double want = light.at(c, r, ch), got = views[std::size_t(r) * n + c];
        d2 += (got - want) * (got - want);
        i2 += want * want;
        flux_earth += got;
        const double s = views[std::size_t(n) * n + std::size_t(r) * n + c];
        flux_side += s;
        mc += s * c;
        mr += s * r;
      }
    EXPECT_LT(std::sqrt(d2 / i2), 1e-4) << ch;  // the Earth view is the star
    EXPECT_NEAR(flux_side / flux_earth, 1.0, 1e-3) << ch;
    mc /= flux_side;
    mr /= flux_side;
    // From the side the star's row is the Earth view's and its column the
    // sky plane's (z = 0: the image's middle column).
    EXPECT_NEAR(mr, v, 0.05) << ch;
    EXPECT_NEAR(mc, (n - 1) / 2.0, 0.05) << ch;
    double vc = 0, vr = 0;
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) {
        const double s = views[std::size_t(n) * n + std::size_t(r) * n + c];
        vc += s * (c - mc) * (c - mc);
        vr += s * (r - mr) * (r - mr);
      }
    vc /= flux_side;
    vr /= flux_side;
    EXPECT_NEAR(vr, 1.0, 0.03) << ch;
    EXPECT_GT(vc, 1.1) << ch;
    EXPECT_LT(vc, 1.6) << ch;
  }
}

}  // namespace
}  // namespace neb
