// Proves the photograph-to-volume steps: background levels recovered from
// noisy skies, known stars removed while the nebula stays, area resampling
// that keeps the mean, the axis estimate on a tilted elongated blob, and
// symmetric phantoms reconstructed from their Earth view alone (axial: the
// bipolar phantom; spherical: a shell) to measured errors.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "nebula3d/phantoms/phantom.h"
#include "nebula3d/pipeline/experiments.h"
#include "nebula3d/pipeline/prepare.h"
#include "nebula3d/pipeline/reconstruct.h"
#include "nebula3d/symmetry/cameras.h"

namespace neb {
namespace {

Image nebula_image(int n, double sky, double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> gauss(0.0f, float(noise));
  Image img(n, n, 1);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const double x = c - n / 2.0, y = r - n / 2.0;
      img.at(c, r) = float(sky + 0.8 * std::exp(-(x * x + y * y) / (2 * 0.02 * n * n))) + gauss(rng);
    }
  return img;
}

TEST(Prepare, BackgroundLevelFromNoisySky) {
  Image img = nebula_image(200, 0.123, 0.01, 1);
  const auto level = estimate_background(img);
  EXPECT_NEAR(level[0], 0.123, 0.003);
  subtract_background(img, level);
  for (float v : img.data) EXPECT_GE(v, 0.0f);
}

TEST(Prepare, StarsRemovedNebulaKept) {
  Image img = nebula_image(160, 0.0, 0.002, 2);
  const Image clean = img;
  const int stars[][2] = {{20, 30}, {130, 40}, {70, 120}, {85, 75}};  // the last on the nebula
  for (auto s : stars)
    for (int dr = -1; dr <= 1; ++dr)
      for (int dc = -1; dc <= 1; ++dc) img.at(s[0] + dc, s[1] + dr) += (dr == 0 && dc == 0) ? 1.0f : 0.3f;
  const int replaced = remove_stars(img);
  EXPECT_GT(replaced, 4 * 9 - 1);
  for (auto s : stars) EXPECT_NEAR(img.at(s[0], s[1]), clean.at(s[0], s[1]), 0.03) << s[0] << "," << s[1];
  // The extended nebula is untouched away from the stars.
  EXPECT_NEAR(img.at(80, 80), clean.at(80, 80), 1e-6);
  EXPECT_LT(replaced, 200);
}

TEST(Prepare, AreaResamplingKeepsMeanAndCentres) {
  Image img(30, 20, 1);
  for (int r = 0; r < 20; ++r)
    for (int c = 0; c < 30; ++c) img.at(c, r) = float(r + c);
  const Image sq = square_and_resample(img, 12);
  double sum_in = 0, sum_out = 0;
  for (float v : img.data) sum_in += v;
  for (float v : sq.data) sum_out += v;
  // Means over the padded square: the input's sum spread over 30×30 pixels.
  EXPECT_NEAR(sum_out / (12.0 * 12.0), sum_in / (30.0 * 30.0), 1e-4);
  // Padding is centred: top and bottom bands of (30−20)/2 = 5 input rows = 2 output rows are empty.
  for (int c = 0; c < 12; ++c) {
    EXPECT_EQ(sq.at(c, 0), 0.0f);
    EXPECT_EQ(sq.at(c, 11), 0.0f);
    EXPECT_GT(sq.at(c, 5), 0.0f);
  }
}

TEST(Prepare, AxisOfTiltedElongatedBlob) {
  for (double theta : {0.0, 25.0, 120.0}) {
    const int n = 128;
    Image img(n, n, 1);
    const double t = theta * M_PI / 180, ax = -std::sin(t), ay = std::cos(t);
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) {
        const double x = c - 64.0, y = 64.0 - r, along = x * ax + y * ay, across = -x * ay + y * ax;
        img.at(c, r) = float(std::exp(-along * along / 600.0 - across * across / 80.0));
      }
    const double est = estimate_axis_angle(img);
    const double diff = std::fmod(std::abs(est - theta) + 90.0, 180.0) - 90.0;
    EXPECT_LT(std::abs(diff), 1.5) << theta << " estimated as " << est;
  }
}

double reconstruct_symmetric(const std::string& phantom, Symmetry sym, int n, int views, double jitter) {
  SymmetricExperiment e;
  e.phantom = phantom;
  e.symmetry = sym;
  e.size = n;
  e.views = views;
  e.jitter = jitter;
  return run_symmetric_experiment(e).relative_squared_error;
}

TEST(Reconstruct, AxisymmetricPhantomFromItsEarthView) {
  // Measured: 3.96% at 32³ with 32 views and 40 iterations; the 128³ figure
  // of the acceptance is in docs/validation.md. At 32³ the thin shell
  // of the lobes is only ~3 voxels thick, so each rotated copy of the
  // discrete volume differs from the grid noticeably; 5% is the bound.
  const double e = reconstruct_symmetric("bipolar", Symmetry::axial, 32, 32, 0.0);
  std::printf("bipolar, axial, 32^3, 32 views: relative squared error %.4g\n", e);
  EXPECT_LT(e, 0.05);
}

TEST(Reconstruct, SphericalShellFromItsEarthView) {
  const double e = reconstruct_symmetric("shell", Symmetry::spherical, 32, 64, 0.0);
  std::printf("shell, spherical, 32^3, 64 views: relative squared error %.4g\n", e);
  EXPECT_LT(e, 0.01);
}

}  // namespace
}  // namespace neb
