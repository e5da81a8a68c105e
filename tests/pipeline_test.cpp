// Proves the photograph-to-volume steps: background levels recovered from
// noisy skies; planted stars found and removed while the nebula's flux stays
// (and a central star kept, a nebula's knots left); the axis and the centre
// of bipolar nebulae in star fields at five angles; the automatic crop and
// crop boxes; the photograph metrics on exact cases; area resampling that
// keeps the mean, the axis estimate on a tilted elongated blob, and
// symmetric phantoms reconstructed from their Earth view alone (axial: the
// bipolar phantom; spherical: a shell) to measured errors.
#include <gtest/gtest.h>

#include <array>

#include <thread>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <random>
#include <variant>
#include <type_traits>

#include <nlohmann/json.hpp>

#include "nebula3d/phantoms/phantom.h"
#include "nebula3d/schedule/experiments.h"
#include "nebula3d/schedule/jobs.h"
#include "nebula3d/core/error.h"
#include "nebula3d/photo/photo_metrics.h"
#include "nebula3d/photo/prepare.h"
#include "nebula3d/photo/stars.h"
#include "nebula3d/schedule/ensemble.h"
#include "nebula3d/schedule/options.h"
#include "nebula3d/schedule/reconstruct.h"
#include "nebula3d/schedule/reconstruction.h"
#include "nebula3d/projectors/projector.h"
#include "nebula3d/render/render.h"
#include "nebula3d/symmetry/abel.h"
#include "nebula3d/symmetry/cameras.h"
#include "test_dir.h"
#include "test_jobs.h"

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

// A Gaussian point-spread function of peak `peak` at (x, y), σ 1.1 px unless given.
void add_star(Image& img, double x, double y, double peak, double sigma = 1.1) {
  const int reach = std::max(8, int(std::ceil(6 * sigma)));
  for (int r = std::max(0, int(y) - reach); r < std::min(img.height, int(y) + reach + 1); ++r)
    for (int c = std::max(0, int(x) - reach); c < std::min(img.width, int(x) + reach + 1); ++c) {
      const double d2 = (c - x) * (c - x) + (r - y) * (r - y);
      for (int ch = 0; ch < img.channels; ++ch) img.at(c, r, ch) += float(peak * std::exp(-d2 / (2 * sigma * sigma)));
    }
}

// The Earth view of a one-channel cube of voxels: its column sums along z,
// laid out as the prepared image is (row r from the top holds y = m − 1 − r).
std::vector<double> earth_column_sums(const Volume& v) {
  const int m = v.geometry.size.x;
  std::vector<double> sums(std::size_t(m) * m, 0.0);
  for (int r = 0; r < m; ++r)
    for (int c = 0; c < m; ++c)
      for (int k = 0; k < m; ++k)
        sums[std::size_t(r) * m + std::size_t(c)] +=
            v.data[std::size_t(c) + std::size_t(m) * (std::size_t(m - 1 - r) + std::size_t(m) * std::size_t(k))];
  return sums;
}

// The photograph job of an image file, uncropped, at n³.
PhotoJob uncropped_photo_job(const std::string& path, int n, Symmetry symmetry) {
  PhotoSetup setup;
  setup.image = path;
  setup.prepare.size = n;
  setup.prepare.crop = CropMode::none;
  setup.cameras.symmetry = symmetry;
  return photo_job(setup, false, Comm::world());
}

// How many of the positions `at` have a detected star within `tolerance` px.
int stars_found_near(const StarField& field, const std::vector<std::pair<double, double>>& at, double tolerance) {
  int found = 0;
  for (const auto& [x, y] : at)
    for (const Star& s : field.stars)
      if (std::hypot(s.x - x, s.y - y) <= tolerance) {
        ++found;
        break;
      }
  return found;
}

// A ring of radius `radius` and width σ `width` about the centre of an n²
// image, peak `peak` over a sky of 0.01, with noise σ 0.002.
Image ring_image(int n, double radius, double width, double peak, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.0f, 0.002f);
  Image img(n, n, 1);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const double rho = std::hypot(c - n / 2.0, r - n / 2.0);
      img.at(c, r) = float(0.01 + peak * std::exp(-(rho - radius) * (rho - radius) / (2 * width * width))) + noise(rng);
    }
  return img;
}

struct Planted {
  double x, y, peak;
};

TEST(Stars, PlantedStarsRemovedNebulaKept) {
  // 80 stars of peaks 0.08–0.8 over the sky and a Gaussian nebula (peak 0.8,
  // σ 30 px), one saturated star with diffraction spikes; noise 0.002.
  const int n = 256;
  Image clean = nebula_image(n, 0.0, 0.002, 3);
  for (float& v : clean.data) v = std::max(0.0f, v);
  Image img = clean;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> pos(6, n - 6), bright(0.08, 0.8);
  std::vector<Planted> planted;
  double star_flux = 0;
  for (int k = 0; k < 80; ++k) {
    Planted p{pos(rng), pos(rng), bright(rng)};
    // Stars on the nebula are planted bright enough to show on it (≥ half
    // its level): fainter ones are left alone by design.
    p.peak = std::max(p.peak, 0.5 * clean.at(int(p.x), int(p.y)) + 0.1);
    add_star(img, p.x, p.y, p.peak);
    planted.push_back(p);
    star_flux += p.peak * 2 * M_PI * 1.1 * 1.1;
  }
  const double sx = 40.3, sy = 210.6;
  add_star(img, sx, sy, 6.0);
  for (int d = 4; d < 20; ++d) {
    img.at(int(sx) + d, int(sy)) += 0.3f * float(20 - d) / 16;
    img.at(int(sx) - d, int(sy)) += 0.3f * float(20 - d) / 16;
    img.at(int(sx), int(sy) + d) += 0.3f * float(20 - d) / 16;
    img.at(int(sx), int(sy) - d) += 0.3f * float(20 - d) / 16;
  }
  for (float& v : img.data) v = std::min(v, 1.0f);  // the photograph saturates

  const StarField field = detect_stars(img);
  auto near = [](const Star& s, double x, double y) { return std::hypot(s.x - x, s.y - y) <= 2.0; };
  int found = 0;
  for (const Planted& p : planted)
    for (const Star& s : field.stars)
      if (near(s, p.x, p.y)) {
        ++found;
        break;
      }
  bool saturated_found = false;
  int spurious = 0;
  for (const Star& s : field.stars) {
    bool real = near(s, sx, sy);
    saturated_found |= real;
    for (const Planted& p : planted) real |= near(s, p.x, p.y);
    spurious += !real;
  }
  EXPECT_GE(found, 72) << "of 80 planted stars";
  EXPECT_TRUE(saturated_found);
  EXPECT_LE(spurious, 3);
  EXPECT_NEAR(field.fwhm, 2.355 * 1.1, 1.0);

  Image removed = img;
  inpaint(removed, field.mask());
  double left = 0, nebula = 0, kept = 0;
  for (std::size_t i = 0; i < clean.data.size(); ++i) {
    left += std::max(0.0f, removed.data[i] - clean.data[i]);
    nebula += clean.data[i];
    kept += removed.data[i];
  }
  // At most 12 % of the stars' flux is left (measured 10.4 %: the missed
  // faint stars, and fills a little above the clean nebula where it curves),
  // and the nebula's flux is kept within 3 %.
  EXPECT_LT(left, 0.12 * star_flux);
  EXPECT_NEAR(kept / nebula, 1.0, 0.03);
  // Away from every footprint the image is untouched.
  const auto mask = field.mask();
  for (std::size_t i = 0; i < mask.size(); i += 97)
    if (!mask[i]) {
      bool near_footprint = false;
      const int r = int(i) / n, c = int(i) % n;
      for (int dr = -2; dr <= 2 && !near_footprint; ++dr)
        for (int dc = -2; dc <= 2; ++dc)
          if (r + dr >= 0 && r + dr < n && c + dc >= 0 && c + dc < n && mask[std::size_t(r + dr) * n + c + dc])
            near_footprint = true;
      if (!near_footprint) {
        EXPECT_EQ(removed.data[i], img.data[i]);
      }
    }
}

TEST(Stars, SmallClippedCoresAreStars) {
  // Bright stars of a 4.5 px PSF whose clipped cores are a few pixels in a
  // ragged shape, as 8-bit photographs clip them: NGC 7008's star beside the
  // nebula clipped 4 pixels in a 4 × 2 box, and another 15 in 6 × 7. Their
  // bounding boxes fail the disc test that keeps elongated clipped rims out,
  // so before 2026-12-22 such stars stayed in the image, and the axial
  // inversion made each a ring about the axis. Round unsaturated stars set
  // the PSF.
  const int n = 160;
  std::mt19937 rng(11);
  std::normal_distribution<float> noise(0.0f, 0.002f);
  Image img(n, n, 1);
  for (float& v : img.data) v = 0.01f + noise(rng);
  const auto gauss = [&](double x, double y, double peak) { add_star(img, x, y, peak, 1.9); };
  for (int k = 0; k < 12; ++k) gauss(15 + 11.3 * k, 20 + 3.1 * (k % 4), 0.3 + 0.03 * k);
  std::vector<std::pair<double, double>> bright;
  for (int k = 0; k < 6; ++k) {
    const int x = 20 + 23 * k, y = 70 + 19 * (k % 3);
    bright.push_back({double(x), double(y)});
    gauss(x, y, 0.9);
    // The clipped core: 4 pixels in a 4 × 2 box (a disc of that box's
    // diameter would need 6.3), or 5 in 3 × 3.
    const std::vector<std::pair<int, int>> core = k % 2 ? std::vector<std::pair<int, int>>{{-1, 0}, {0, 0}, {1, 0}, {2, 1}}
                                                       : std::vector<std::pair<int, int>>{{-1, -1}, {0, 0}, {1, 0}, {0, 1}, {1, 1}};
    for (const auto& [dx, dy] : core) img.at(x + dx, y + dy) = 1.0f;
  }
  for (float& v : img.data) v = std::clamp(v, 0.0f, 1.0f);
  const StarField field = detect_stars(img);
  EXPECT_NEAR(field.fwhm, 4.5, 1.0);
  EXPECT_EQ(stars_found_near(field, bright, 2.0), 6);
}

TEST(Stars, BroadUnclippedCoresAreStars) {
  // A processed photograph compresses a bright star into a broad, flat core
  // below its white (M17's orange star: 0.64–0.88 where other stars clip at
  // 1, half-width 8 px against a 1.5 px PSF), neither saturated nor
  // PSF-sized. Such a star is found on dark sky and on the nebula (step 5
  // of stars.cpp); a broader core at the centre of a faint nebula, which
  // holds half of its light, is the nebula's (the Cat's Eye's), and is not.
  // A plateau between the two width limits (NGC 281's: half-width over the
  // seeds' limit, its blob at half the saturation, here 60 px, under the
  // seeds' limit's disc, 79 px with this PSF) is found too.
  const int n = 512;
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0.0f, 0.002f);
  Image img(n, n, 1);
  const auto broad = [](double d, double s) { return std::min(0.8, 2.5 * std::exp(-d * d / (2 * s * s))); };
  const auto plateau = [](double d) { return std::min(0.7, 0.8 * std::exp(-d * d / (2 * 4.5 * 4.5))); };
  const double cx = 256, cy = 256, sx = 420, sy = 80, ox = cx + 40, oy = cy, px = 100, py = 330;
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const double dn = std::hypot(c - cx, r - cy);
      img.at(c, r) = float(0.01 + 0.1 * std::exp(-dn * dn / (2 * 40.0 * 40.0)) + broad(dn, 8) +
                           broad(std::hypot(c - sx, r - sy), 4) + broad(std::hypot(c - ox, r - oy), 4) +
                           plateau(std::hypot(c - px, r - py))) +
                     noise(rng);
    }
  for (int k = 0; k < 30; ++k) add_star(img, 20 + 15.5 * k, 450 + 7.0 * (k % 5), 0.2 + 0.015 * k);
  add_star(img, 60, 40, 3.0);  // clips: the saturation is 1
  for (float& v : img.data) v = std::clamp(v, 0.0f, 1.0f);
  const StarField field = detect_stars(img);
  EXPECT_EQ(stars_found_near(field, {{sx, sy}}, 3.0), 1) << "the broad star on dark sky";
  EXPECT_EQ(stars_found_near(field, {{ox, oy}}, 3.0), 1) << "the broad star on the nebula";
  EXPECT_EQ(stars_found_near(field, {{px, py}}, 3.0), 1) << "the plateau between the two width limits";
  EXPECT_EQ(stars_found_near(field, {{cx, cy}}, 12.0), 0) << "the nebula's broad core";
  EXPECT_EQ(stars_found_near(field, {{60.0, 40.0}}, 2.0), 1) << "the clipped star";
}

TEST(Stars, KnotsOnAThinRingKept) {
  // A thin bright ring (radius 30 px, width σ 1.5 px, as NGC 6369's) with
  // eight knots on it, twice the PSF's width, and 30 field stars on dark sky.
  // The top-hat's disc is wider than the ring, so it keeps the ring whole
  // and leaves nothing under the knots: they passed as bright stars on dark
  // sky (wider than the PSF is allowed there), and their footprints filled
  // the ring away. The line openings keep the ring's level along it
  // (ridge_level), so the knots are on nebula and stay; the field stars
  // still go.
  const int n = 192;
  Image img = ring_image(n, 30, 1.5, 0.35, 13);
  const auto gauss = [&](double x, double y, double peak, double sigma) { add_star(img, x, y, peak, sigma); };
  std::vector<std::pair<double, double>> knots, field;
  for (int k = 0; k < 8; ++k) {
    const double a = 2 * M_PI * (k + 0.3) / 8;
    knots.push_back({96 + 30 * std::cos(a), 96 + 30 * std::sin(a)});
    gauss(knots.back().first, knots.back().second, 0.4, 2.6);
  }
  for (int k = 0; k < 30; ++k) {
    field.push_back({12.0 + 17 * (k % 10), 12.0 + 8 * (k / 10) + (k % 2 ? 0 : 150)});
    gauss(field.back().first, field.back().second, 0.5 + 0.01 * k, 1.3);
  }
  gauss(170, 100, 2.0, 1.3);  // a bright star clips at 1, as the photograph's do
  for (float& v : img.data) v = std::clamp(v, 0.0f, 1.0f);
  const StarField sf = detect_stars(img);
  const auto found = [&](const std::vector<std::pair<double, double>>& at) { return stars_found_near(sf, at, 2.5); };
  EXPECT_NEAR(sf.fwhm, 2.355 * 1.3, 0.7);
  EXPECT_GE(found(field), 29);
  EXPECT_LE(found(knots), 1);
}

// A thin noisy ring in an image where nothing clips (a synthetic shell, or a
// photograph exposed below its stars' clipping): its brightest grain lies
// within 5 % of the image's maximum, and was taken for clipped stars, whose
// tests skip the PSF's. Five such blobs were filled on a shell 56 px across
// (its Earth view 0.36 from the photograph), 6 on this ring. Where the
// maximum is no clip, a peak within 5 % of it is saturated only where it
// stands alone: the ring keeps its grain, and PSF-sized field stars as
// bright as the ring are still found.
TEST(Stars, UnclippedCrestIsNotSaturated) {
  const int n = 96;
  Image img = ring_image(n, 24, 1.0, 0.8, 5);
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.0f, 1.0f);
  for (float& v : img.data) v += (0.003f + 0.04f * v) * noise(rng);  // photon-like: σ 0.035 on the crest
  std::vector<std::pair<double, double>> field;
  for (int k = 0; k < 8; ++k) {
    field.push_back({10.0 + 10 * k, k % 2 ? 8.0 : 88.0});
    add_star(img, field.back().first, field.back().second, 0.6, 1.1);
  }
  for (float& v : img.data) v = std::round(std::clamp(v, 0.0f, 1.0f) * 255) / 255;  // 8 bits, as a PNG
  ASSERT_LT(*std::max_element(img.data.begin(), img.data.end()), 1.0f);
  const StarField sf = detect_stars(img);
  int on_ring = 0;
  for (const Star& s : sf.stars) on_ring += std::abs(std::hypot(s.x - n / 2.0, s.y - n / 2.0) - 24) < 4;
  EXPECT_EQ(on_ring, 0);
  EXPECT_GE(stars_found_near(sf, field, 2.5), 7);
}

// Bumps on the dark fringe just outside a bright nebula's edge (IC 418's rim
// ends in stellarium's 256² image): PSF-wide, isolated by the ring test (the
// nebula fills a minority of it) and on dark sky, they passed as stars, and
// their footprints took the nebula's edge, whose fill spread it over the sky
// as discs. A star is the brightest thing about it; these are outshone by
// the nebula 3 px away, and stay (all 8 were taken before). Field stars as
// faint still go.
TEST(Stars, BumpsBesideABrightEdgeKept) {
  const int n = 192;
  Image img(n, n, 1);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const double beyond = std::max(0.0, std::hypot(c - 96.0, r - 96.0) - 30);
      img.at(c, r) = float(0.5 * std::exp(-beyond * beyond / (2 * 0.8 * 0.8)));
    }
  std::vector<std::pair<double, double>> bumps, field;
  for (int k = 0; k < 8; ++k) {
    const double a = 2 * M_PI * (k + 0.3) / 8;
    bumps.push_back({96 + 33 * std::cos(a), 96 + 33 * std::sin(a)});
    add_star(img, bumps.back().first, bumps.back().second, 0.04, 1.2);
  }
  for (int k = 0; k < 30; ++k) {
    field.push_back({12.0 + 17 * (k % 10), 12.0 + 8 * (k / 10) + (k % 2 ? 0 : 150)});
    add_star(img, field.back().first, field.back().second, 0.04 + 0.002 * k, 1.3);
  }
  const StarField sf = detect_stars(img);
  EXPECT_GE(stars_found_near(sf, field, 2.5), 29);
  EXPECT_LE(stars_found_near(sf, bumps, 2.5), 1);
}

// Issue #23 item 1: a point source whose excess over its surroundings is
// red line emission stays (NGC 7009's ansae: R ≫ G ≈ B), while stars of
// every colour go: white, orange, a reddened giant (R > G > B, G/B ≈ 3) and
// a cyan one (as processed photographs show hot stars), on dark sky and on
// the nebula alike.
TEST(Stars, EmissionKnotsKeptByTheirColour) {
  const int n = 256;
  const Image grey = nebula_image(n, 0.0, 0.002, 5);
  Image img(n, n, 3);
  const float tint[3] = {0.5f, 0.6f, 0.7f};
  for (std::size_t i = 0; i < grey.data.size(); ++i)
    for (int c = 0; c < 3; ++c) img.data[i * 3 + c] = std::max(0.0f, grey.data[i] * tint[c]);
  auto plant = [&](double x, double y, double peak, std::array<double, 3> colour) {
    for (int r = int(y) - 8; r <= int(y) + 8; ++r)
      for (int c = int(x) - 8; c <= int(x) + 8; ++c) {
        const double d2 = (c - x) * (c - x) + (r - y) * (r - y);
        for (int ch = 0; ch < 3; ++ch) img.at(c, r, ch) += float(peak * colour[std::size_t(ch)] * std::exp(-d2 / 2.42));
      }
  };
  const std::array<std::array<double, 3>, 4> stars = {{{1, 1, 1}, {1, 0.7, 0.45}, {1, 0.35, 0.12}, {0.05, 0.85, 1}}};
  std::vector<std::pair<double, double>> star_at, knot_at;
  const double on_nebula[4] = {80.4, 110.4, 140.4, 200.4};
  for (std::size_t k = 0; k < stars.size(); ++k) {
    star_at.push_back({30.3 + 50 * double(k), 30.6});  // dark sky
    star_at.push_back({on_nebula[k], 185.2});          // on the nebula's flank (0.2–0.4 under it)
    plant(star_at[star_at.size() - 2].first, 30.6, 0.4, stars[k]);
    plant(star_at.back().first, 185.2, 0.5, stars[k]);
  }
  knot_at = {{100.5, 100.5}, {160.5, 160.5}, {60.5, 200.5}};
  plant(100.5, 100.5, 0.5, {1, 0.2, 0.17});  // Hα + [N II], on the nebula
  plant(160.5, 160.5, 0.5, {1, 0.15, 0.15});
  plant(60.5, 200.5, 0.5, {1, 0.1, 0.12});   // on its faint outskirts
  // A bright star with red wings (NGC 6894's field star on red nebula): a
  // narrow white core, and a wider halo in red alone that clips it in red.
  // Its core's mean is as red as Hα (0.58 / 0.15 / 0.15); its peak is white
  // (0.99 / 0.79 / 0.79). Judged by the mean alone, it was kept as a knot.
  star_at.push_back({220.4, 100.6});
  plant(220.4, 100.6, 0.9, {1, 1, 1});
  for (int r = 90; r <= 111; ++r)
    for (int c = 210; c <= 231; ++c)
      img.at(c, r, 0) += float(1.0 * std::exp(-(std::pow(c - 220.4, 2) + std::pow(r - 100.6, 2)) / (2 * 2.2 * 2.2)));
  for (float& v : img.data) v = std::min(v, 1.0f);
  const StarField field = detect_stars(img);
  auto found = [&](double x, double y) {
    return std::any_of(field.stars.begin(), field.stars.end(),
                       [&](const Star& s) { return std::hypot(s.x - x, s.y - y) <= 2.0; });
  };
  for (const auto& [x, y] : star_at) EXPECT_TRUE(found(x, y)) << "star at " << x << ", " << y;
  for (const auto& [x, y] : knot_at) EXPECT_FALSE(found(x, y)) << "knot at " << x << ", " << y;
}

TEST(Stars, CentralStarKeptNebulaKnotsKept) {
  // A ring nebula with a central star, and small bright knots on the ring of
  // 4 px σ (broader than the 1.1 px PSF): the central star is kept when asked,
  // and no knot is taken for a star.
  const int n = 200;
  Image img(n, n, 1);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const double rad = std::hypot(c - 100.0, r - 100.0);
      img.at(c, r) = float(0.5 * std::exp(-(rad - 50) * (rad - 50) / (2 * 8.0 * 8.0)));
    }
  for (int k = 0; k < 8; ++k) {
    const double a = k * M_PI / 4, x = 100 + 50 * std::cos(a), y = 100 + 50 * std::sin(a);
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c)
        img.at(c, r) += float(0.2 * std::exp(-((c - x) * (c - x) + (r - y) * (r - y)) / (2 * 4.0 * 4.0)));
  }
  add_star(img, 100.2, 99.7, 0.7);
  add_star(img, 30.5, 170.5, 0.6);
  add_star(img, 170.5, 20.5, 0.4);
  const StarField field = detect_stars(img);
  EXPECT_EQ(field.stars.size(), 3u);
  Image kept = img;
  EXPECT_EQ(remove_stars(kept, {}, std::make_pair(100.0, 100.0)), 2);
  EXPECT_NEAR(kept.at(100, 100), img.at(100, 100), 1e-6);  // the central star stays
  EXPECT_LT(kept.at(30, 170), 0.05f);                       // the others go
  EXPECT_LT(kept.at(170, 20), 0.05f);
}

// Issue #23 item 2: a kept central star loses its diffraction spikes and
// keeps its core. A bright saturated star in a Gaussian nebula, with four
// arms (two perpendicular pairs, 25° off the grid, fading over 45 px); after
// remove_stars with the centre kept, the arms are the nebula's level again,
// the core is as it was, and a nebula with a radial cross of broad features
// but no star spikes keeps them.
TEST(Stars, KeptCentralStarLosesItsSpikes) {
  const int n = 200;
  Image nebula(n, n, 1);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c)
      nebula.at(c, r) = float(0.3 * std::exp(-(std::pow(c - 100.0, 2) + std::pow(r - 100.0, 2)) / (2 * 40.0 * 40.0)));
  Image img = nebula;
  add_star(img, 100.2, 99.7, 4.0);
  const double cx = 100.2, cy = 99.7;
  auto arm_point = [&](int arm, double rho) {
    const double phi = (25 + 90 * arm) * M_PI / 180;
    return std::pair{cx + rho * std::cos(phi), cy - rho * std::sin(phi)};
  };
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c)
      for (int arm = 0; arm < 4; ++arm) {
        const double phi = (25 + 90 * arm) * M_PI / 180, dx = std::cos(phi), dy = -std::sin(phi);
        const double along = (c - cx) * dx + (r - cy) * dy, across = (c - cx) * dy - (r - cy) * dx;
        if (along > 2 && along < 45)
          img.at(c, r) += float(0.35 * (1 - along / 45) * std::exp(-across * across / (2 * 0.7 * 0.7)));
      }
  for (float& v : img.data) v = std::min(v, 1.0f);
  Image kept = img;
  remove_stars(kept, {}, std::make_pair(cx, cy));
  EXPECT_NEAR(kept.at(100, 100), img.at(100, 100), 1e-6);  // the core stays
  // Beyond four core radii the fill is the nebula's level; nearer, the
  // harmonic fill meets the saturated core at the arm's root, and at 10 px
  // (three core radii) keeps under a fifth of the arm.
  double before = 0, after = 0, root_before = 0, root_after = 0;
  for (int arm = 0; arm < 4; ++arm)
    for (double rho = 10; rho <= 35; rho += 5) {
      const auto [x, y] = arm_point(arm, rho);
      const int c = int(std::lround(x)), r = int(std::lround(y));
      const double b = img.at(c, r) - nebula.at(c, r), a = std::abs(kept.at(c, r) - nebula.at(c, r));
      if (rho < 15) {
        root_before = std::max(root_before, b);
        root_after = std::max(root_after, a);
      } else {
        before = std::max(before, b);
        after = std::max(after, a);
      }
    }
  EXPECT_GT(before, 0.15);  // the arms are there
  EXPECT_LT(after, 0.01) << "spike left after the fill";
  EXPECT_LT(root_after, 0.2 * root_before);
  // Without the star's spikes: four broad radial features (σ 4 px across)
  // in the same cross are the nebula's and stay.
  Image cross = nebula;
  add_star(cross, 100.2, 99.7, 4.0);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c)
      for (int arm = 0; arm < 4; ++arm) {
        const double phi = (25 + 90 * arm) * M_PI / 180, dx = std::cos(phi), dy = -std::sin(phi);
        const double along = (c - cx) * dx + (r - cy) * dy, across = (c - cx) * dy - (r - cy) * dx;
        if (along > 2 && along < 45) cross.at(c, r) += float(0.2 * std::exp(-across * across / (2 * 4.0 * 4.0)));
      }
  for (float& v : cross.data) v = std::min(v, 1.0f);
  Image cross_kept = cross;
  remove_stars(cross_kept, {}, std::make_pair(cx, cy));
  const auto [x, y] = arm_point(1, 25);
  EXPECT_NEAR(cross_kept.at(int(std::lround(x)), int(std::lround(y))), cross.at(int(std::lround(x)), int(std::lround(y))), 1e-6);
}

TEST(Stars, NebulaBesideASaturatedStarIsNotItsSpikes) {
  // NGC 6905 in stellarium's 256² image: a textured nebula 22 px across on
  // a black, nearly noiseless sky, joined by a faint narrow wing to a clipped
  // star above it. On such a sky the nebula's whole top-hat stands over 3σ.
  // Before 2026-12-24 a clipped star's spikes were all the top-hat structure
  // connected to it, so the wing joined the nebula to the star, and most of
  // the nebula was filled as spikes (NGC 6905 kept 7 % of its flux, this one
  // 75 %). The nebula's top-hat is a ripple on its own smooth level, not a
  // halo falling away from the star on dark sky, and stays.
  const int n = 128;
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0.0f, 0.0005f);  // a processed photograph's black sky
  Image img(n, n, 1);
  for (float& v : img.data) v = 0.001f + noise(rng);
  const double nx = 64, ny = 72, star_y = 42;
  auto nebula_at = [&](int c, int r) {
    const double q = std::hypot(c - nx, (r - ny) / 1.2) / 11;
    return q < 1 ? 0.35 * (1 - std::pow(q, 4)) * (1 + 0.25 * std::sin(1.9 * c) * std::sin(2.3 * r)) : 0.0;
  };
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      img.at(c, r) += float(nebula_at(c, r));
      // The wing: 3 px wide, from the nebula's top to the star.
      if (r > star_y && r < ny - 10) img.at(c, r) += float(0.03 * std::exp(-std::pow(c - nx, 2) / (2 * 1.2 * 1.2)));
    }
  add_star(img, nx, star_y, 8.0, 1.5);
  for (int k = 0; k < 10; ++k) add_star(img, 12 + 11 * k, 110 - 3 * (k % 3), 0.4, 0.9);  // they set the PSF
  for (float& v : img.data) v = std::clamp(v, 0.0f, 1.0f);
  Image cleaned = img;
  EXPECT_GE(remove_stars(cleaned), 1);
  EXPECT_LT(cleaned.at(int(nx), int(star_y)), 0.1f) << "the clipped star stays";
  double before = 0, after = 0;
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c)
      if (nebula_at(c, r) > 0) {
        before += img.at(c, r);
        after += cleaned.at(c, r);
      }
  EXPECT_GT(after, 0.97 * before) << "the nebula was taken for the star's spikes";
}

// The two halo tests' scene: a processed photograph's dark sky (0.004, σ
// 0.0004), and the share of a nebula's flux (where nebula_at > 0.01) that a
// star removal keeps.
Image dark_sky(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.0f, 0.0004f);
  Image img(n, n, 1);
  for (float& v : img.data) v = 0.004f + noise(rng);
  return img;
}

template <class Nebula>
double nebula_flux_kept(const Image& clean, const Image& cleaned, Nebula nebula_at) {
  double before = 0, after = 0;
  for (int r = 0; r < clean.height; ++r)
    for (int c = 0; c < clean.width; ++c)
      if (nebula_at(c, r) > 0.01) {
        before += clean.at(c, r);
        after += cleaned.at(c, r);
      }
  return after / before;
}

// The light of `img` over `clean` within the ring r0 ≤ ρ ≤ r1 about (x, y).
double excess_within(const Image& img, const Image& clean, double x, double y, double r0, double r1) {
  double sum = 0;
  for (int r = 0; r < clean.height; ++r)
    for (int c = 0; c < clean.width; ++c) {
      const double rho = std::hypot(c - x, r - y);
      if (rho >= r0 && rho <= r1) sum += img.at(c, r) - clean.at(c, r);
    }
  return sum;
}

// A clipped star at (sx, sy) with the halo `halo_at` added to `clean`,
// held in [0, 1] as a photograph holds it.
template <class Halo>
Image with_clipped_star(const Image& clean, double sx, double sy, Halo halo_at) {
  Image img = clean;
  for (int r = 0; r < img.height; ++r)
    for (int c = 0; c < img.width; ++c) img.at(c, r) += float(halo_at(c, r));
  add_star(img, sx, sy, 8.0, 1.4);
  for (float& v : img.data) v = std::clamp(v, 0.0f, 1.0f);
  return img;
}

TEST(Stars, HaloOfABrightStarOnDarkSkyGoesDownToTheSky) {
  // M58 in stellarium's 512² image (vasey): a clipped field star whose halo
  // falls by a third every 2 px in linear light, from the clip down to the
  // sky 30 px out, with four spikes 100 px long. Its footprint stopped at
  // 6.6 px, where the displayed (sRGB) profile first looks flat, and its
  // spikes were not followed: the level under a star was the top-hat's
  // opening at its peak, and a halo wider than the top-hat's disc is there
  // itself (0.3 of the saturation), so the star seemed to sit on nebula. A
  // disc 40 px across and the spikes stayed, a shell in every novel view.
  // Here a halo that the displayed walk follows to its cap as well, so that
  // what this proves is the second half: a halo followed down to a dark sky
  // is on dark sky, and its spikes go. (The first half, the walk judged in
  // linear light while the halo stays round, is measured on the photographs
  // in docs/gallery.md "A bright star's halo on dark sky".)
  const int n = 384;
  Image clean = dark_sky(n, 11);
  const double nx = 140, ny = 250, sx = 260.3, sy = 120.6;
  auto nebula_at = [&](int c, int r) { return 0.25 * std::exp(-(std::pow(c - nx, 2) + std::pow(r - ny, 2)) / (2 * 18.0 * 18.0)); };
  auto halo_at = [&](int c, int r) {
    const double rho = std::hypot(c - sx, r - sy);
    double v = 0.6 * std::exp(-rho / 5.0);
    // The spikes: 2 px wide, along the rows and columns, fading over 100 px.
    const double along = std::max(std::abs(c - sx), std::abs(r - sy)), across = std::min(std::abs(c - sx), std::abs(r - sy));
    if (along > 3 && along < 100) v += 0.25 * (1 - along / 100) * std::exp(-across * across / (2 * 0.8 * 0.8));
    return v;
  };
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) clean.at(c, r) += float(nebula_at(c, r));
  for (int k = 0; k < 12; ++k) add_star(clean, 20 + 29 * k, 350 - 5 * (k % 3), 0.3, 1.0);  // they set the PSF
  const Image img = with_clipped_star(clean, sx, sy, halo_at);
  Image cleaned = img;
  EXPECT_GE(remove_stars(cleaned), 13);
  // The star's light left within 105 px of it, beyond its core: measured
  // 8.1 %, nearly all of it 10–40 px out (the halo beyond the footprint's
  // cap, 0.06 of the image's side, and the fill's level from the halo at
  // its rim), and 0.9 % beyond 40 px (the spikes' ends); 42 % and 21 % when
  // the opening at the peak alone said whether the sky was dark.
  const double star = excess_within(img, clean, sx, sy, 4, 105);
  EXPECT_LT(excess_within(cleaned, clean, sx, sy, 4, 105), 0.12 * star) << "the halo and spikes stay";
  EXPECT_LT(excess_within(cleaned, clean, sx, sy, 40, 105), 0.03 * star) << "the spikes beyond 40 px stay";
  EXPECT_NEAR(nebula_flux_kept(clean, cleaned, nebula_at), 1.0, 0.01) << "the nebula's flux";
}

TEST(Stars, HaloWiderThanTheCapGoesDownToTheSky) {
  // NGC 3077 in stellarium's 256² image: the field's brightest star is
  // clipped out to 8 px and its halo reaches the sky only 35 px out, beyond
  // the footprint's cap (0.06 of the side, 15 px), where the ring is still
  // at 0.13 of the saturation. The halo outside the cap stayed about a fill
  // disc at the halo's level there, a grey disc in the Earth view. Here a
  // halo at 0.1 of the saturation at the cap and under 0.001 at 38 px, on a
  // dark sky beside a faint nebula.
  const int n = 256;
  Image clean = dark_sky(n, 12);
  const double nx = 100, ny = 160, sx = 170.4, sy = 60.7;
  auto nebula_at = [&](int c, int r) { return 0.2 * std::exp(-(std::pow(c - nx, 2) + std::pow(r - ny, 2)) / (2 * 25.0 * 25.0)); };
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) clean.at(c, r) += float(nebula_at(c, r));
  for (int k = 0; k < 10; ++k) add_star(clean, 15 + 24 * k, 235 - 5 * (k % 3), 0.3, 1.0);  // they set the PSF
  const Image img =
      with_clipped_star(clean, sx, sy, [&](int c, int r) { return 3.0 * std::exp(-std::hypot(c - sx, r - sy) / 4.5); });
  Image cleaned = img;
  EXPECT_GE(remove_stars(cleaned), 11);
  // The halo's light left 16–45 px out: measured 10.4 %, nearly all of it
  // the fill's level from the halo at its rim (33 px, where the halo is
  // one displayed step over the sky); 91 % with the walk held to the cap.
  EXPECT_LT(excess_within(cleaned, clean, sx, sy, 16, 45), 0.15 * excess_within(img, clean, sx, sy, 16, 45))
      << "the halo beyond the cap stays";
  EXPECT_NEAR(nebula_flux_kept(clean, cleaned, nebula_at), 1.0, 0.01) << "the nebula's flux";
}

TEST(Stars, HaloBesideANebulaIsTakenOffBeyondTheFootprint) {
  // The Cat's Eye in stellarium's 512² image: a clipped field star 145 px
  // from the nebula, on its faint outer halo. The footprint ends at 21 px,
  // where the star's halo is still 0.10 as displayed against 0.03 about
  // it; the fill took that level, a smooth patch in the Earth view. Here a
  // halo falling as ρ⁻³ from a 4 px clipped core (0.004 at the 25 px rim,
  // 0.0005 at 50 px), beside a nebula whose faint outskirts reach it.
  const int n = 512;
  Image clean = dark_sky(n, 13);
  for (float& v : clean.data) v -= 0.003f;  // the sky near black, as after background subtraction
  const double nx = 200, ny = 300, sx = 391, sy = 206;
  auto nebula_at = [&](int c, int r) {
    const double d2 = std::pow(c - nx, 2) + std::pow(r - ny, 2);
    return 0.5 * std::exp(-d2 / (2 * 30.0 * 30.0)) + 0.012 * std::exp(-d2 / (2 * 90.0 * 90.0));
  };
  auto halo_at = [&](int c, int r) { return std::pow(std::max(1.0, std::hypot(c - sx, r - sy)) / 4, -3.0); };
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) clean.at(c, r) += float(nebula_at(c, r));
  for (int k = 0; k < 14; ++k) add_star(clean, 20 + 34 * k, 470 - 5 * (k % 3), 0.3, 1.0);  // they set the PSF
  const Image img = with_clipped_star(clean, sx, sy, halo_at);
  Image cleaned = img;
  EXPECT_GE(remove_stars(cleaned), 15);
  // The halo's light left 25–70 px out (beyond the 25 px footprint):
  // measured 39 %, the part of its wing within the ring whose mean is the
  // sky (51–75 px, where the halo is still 0.0003–0.0005); 98 % with the
  // fill alone. Nearer, 10–70 px: 14 % against 44 %.
  EXPECT_LT(excess_within(cleaned, clean, sx, sy, 25, 70), 0.5 * excess_within(img, clean, sx, sy, 25, 70))
      << "the halo beyond the footprint stays";
  EXPECT_LT(excess_within(cleaned, clean, sx, sy, 10, 70), 0.2 * excess_within(img, clean, sx, sy, 10, 70));
  // Nothing under the sky: the nebula's faint outskirts about the star
  // (0.0001–0.003 within 70 px of it) are not taken for the halo.
  EXPECT_GT(excess_within(cleaned, clean, sx, sy, 25, 70), 0) << "taken below the sky";
  EXPECT_NEAR(nebula_flux_kept(clean, cleaned, nebula_at), 1.0, 0.01) << "the nebula's flux";
}

TEST(Stars, FillFollowsItsRimNotAShellNearby) {
  // A crowd of stars (one hole 28 px across) on a dark interior at 0.05,
  // 8 px inside a bright shell at 1.0 (issue #23 item 3): the fill is the
  // interior's level, which its whole rim holds. A wide window's mean would
  // reach the shell and leave a lighter patch.
  const int n = 128;
  Image img(n, n, 1);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const double rad = std::hypot(c - 64.0, r - 64.0);
      img.at(c, r) = rad >= 40 && rad <= 48 ? 1.0f : 0.05f;
    }
  std::vector<std::uint8_t> hole(std::size_t(n) * n, 0);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c)
      if (std::hypot(c - 82.0, r - 64.0) <= 14) hole[std::size_t(r) * n + c] = 1;
  Image filled = img;
  for (std::size_t i = 0; i < hole.size(); ++i)
    if (hole[i]) filled.data[i] = 0.8f;  // the stars
  inpaint(filled, hole);
  float worst = 0;
  for (std::size_t i = 0; i < hole.size(); ++i)
    if (hole[i]) worst = std::max(worst, std::abs(filled.data[i] - 0.05f));
  EXPECT_LT(worst, 0.005f) << "the fill strays from the interior's 0.05";
}

TEST(Stars, FillTakesTheTextureOfItsSurroundings) {
  // Stars on grainy nebula (issue #23 item 3): a level of 0.3 with white
  // noise of σ 0.02, and faint speckles of 0.05 on one pixel in 40. The
  // harmonic fill is smooth, a blotch on the grain; match_texture gives
  // each hole the grain of its surroundings. The grain is measured as a
  // pixel less the mean of its 4 neighbours, inside the holes and on the
  // untouched pixels between them; the level must stay.
  const int n = 160;
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.0f, 0.02f);
  std::uniform_int_distribution<int> one_in(0, 39);
  Image img(n, n, 1);
  for (float& v : img.data) v = 0.3f + noise(rng) + (one_in(rng) == 0 ? 0.05f : 0.0f);
  std::vector<std::uint8_t> hole(std::size_t(n) * n, 0);
  for (int k = 0; k < 9; ++k) {
    const double x = 32 + 48 * (k % 3), y = 32 + 48 * (k / 3), radius = 3 + k;
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c)
        if (std::hypot(c - x, r - y) <= radius) {
          hole[std::size_t(r) * n + c] = 1;
          img.at(c, r) += float(0.8 * std::exp(-std::pow(std::hypot(c - x, r - y) / 2, 2)));  // the star
        }
  }
  std::vector<std::uint8_t> near(hole.size(), 0);  // within 3 px of a hole (inpaint fills 2 px about each)
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c)
      for (int dr = -3; dr <= 3; ++dr)
        for (int dc = -3; dc <= 3; ++dc)
          if (r + dr >= 0 && r + dr < n && c + dc >= 0 && c + dc < n && hole[std::size_t(r + dr) * n + c + dc])
            near[std::size_t(r) * n + c] = 1;
  const auto grain = [&](const Image& im, bool inside) {
    double s = 0, ss = 0, cnt = 0;
    for (int r = 8; r < n - 8; ++r)
      for (int c = 8; c < n - 8; ++c) {
        const std::size_t i = std::size_t(r) * n + c;
        if (inside ? !hole[i] : near[i] != 0) continue;
        const double v = im.at(c, r), d = v - 0.25 * (im.at(c - 1, r) + im.at(c + 1, r) + im.at(c, r - 1) + im.at(c, r + 1));
        s += v, ss += d * d, cnt += 1;
      }
    return std::pair{s / cnt, std::sqrt(ss / cnt)};
  };
  Image smooth = img;
  inpaint(smooth, hole, true);
  Image textured = smooth;
  match_texture(textured, img, hole);
  const auto [ring_level, ring_grain] = grain(img, false);
  const auto [smooth_level, smooth_grain] = grain(smooth, true);
  const auto [level, fill_grain] = grain(textured, true);
  EXPECT_LT(smooth_grain, 0.3 * ring_grain) << "the harmonic fill was expected smooth";
  EXPECT_GT(fill_grain, 0.75 * ring_grain) << "the fills stay smoother than the nebula about them";
  EXPECT_LT(fill_grain, 1.3 * ring_grain) << "the fills are grainier than the nebula about them";
  EXPECT_NEAR(level, ring_level, 0.005) << "the texture moved the fills' level";
  for (std::size_t i = 0; i < hole.size(); ++i) {
    if (!near[i]) {
      ASSERT_EQ(textured.data[i], smooth.data[i]) << "a pixel outside the fills changed";
    }
  }
  // Dark sky, its noise clipped at 0 (as a processed photograph's is),
  // with faint stars left in it (0.05 on one pixel in 40): the fills stay
  // near black, with no speck a star count would find (a rise is at most
  // the fill's own level).
  Image sky(n, n, 1);
  for (float& v : sky.data) v = std::max(0.0f, 0.5f * noise(rng)) + (one_in(rng) == 0 ? 0.05f : 0.0f);
  Image sky_filled = sky;
  inpaint(sky_filled, hole, true);
  Image sky_textured = sky_filled;
  match_texture(sky_textured, sky, hole);
  float speck = 0;
  for (std::size_t i = 0; i < hole.size(); ++i)
    if (hole[i]) speck = std::max(speck, sky_textured.data[i] - sky_filled.data[i]);
  EXPECT_LT(speck, 0.01f) << "a fill on dark sky took a speck of its grain";  // 0.0077; 0.0117 unbounded
  // A smooth nebula has no grain to give.
  Image flat(n, n, 1);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) flat.at(c, r) = float(0.2 + 0.001 * c);
  Image flat_filled = flat;
  inpaint(flat_filled, hole, true);
  Image flat_textured = flat_filled;
  match_texture(flat_textured, flat, hole);
  float moved = 0;
  for (std::size_t i = 0; i < hole.size(); ++i) moved = std::max(moved, std::abs(flat_textured.data[i] - flat_filled.data[i]));
  EXPECT_LT(moved, 1e-4f) << "texture was added to a smooth nebula's fill";
}

TEST(Stars, EachFillSettlesOnItsOwn) {
  // The harmonic relaxation stops per hole (each 4-connected part of the
  // footprints), so a small star's fill is the same, to the bit, beside a
  // large footprint far away as alone. One stopping test for the whole
  // image swept it as long as the large one needed (stars.cpp, inpaint).
  // Run under ThreadSanitizer too (scripts/test): both of inpaint's
  // parallel paths.
  const int w = 320, h = 96;
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.0f, 0.01f);
  Image img(w, h, 1);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) img.at(c, r) = float(0.2 + 0.3 * c / w + 0.1 * std::sin(r / 7.0)) + noise(rng);
  const auto disc = [&](double x, double y, double radius, std::vector<std::uint8_t>& m) {
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c)
        if (std::hypot(c - x, r - y) <= radius) m[std::size_t(r) * w + c] = 1;
  };
  std::vector<std::uint8_t> small(std::size_t(w) * h, 0);
  disc(40, 48, 3, small);
  std::vector<std::uint8_t> both = small;
  disc(250, 48, 38, both);  // 4500 px: relaxed on both cores, the small one beside it
  Image alone = img, beside = img;
  inpaint(alone, small, true);
  inpaint(beside, both, true);
  int differ = 0;
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < 100; ++c) differ += alone.at(c, r) != beside.at(c, r);
  EXPECT_EQ(differ, 0);
}

TEST(Stars, FillAcrossAnEdgeStaysUnderThePhotograph) {
  // A star (σ 1.2 px, peak 0.5) with its footprint, a disc of 6 px. A star
  // only adds light, so the fill under the photograph is nowhere brighter
  // than the photograph (its largest value within 1 px, above its noise).
  const int n = 96;
  const auto hole = [&](double x, double y) {
    std::vector<std::uint8_t> h(std::size_t(n) * n, 0);
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) h[std::size_t(r) * n + c] = std::hypot(c - x, r - y) <= 6;
    return h;
  };
  // 1. On a nebula's sharp edge (0.6 to the left of column 48, dark sky to
  // the right). The harmonic fill alone averages the two sides and lays a
  // lighter half-disc over the sky (0.29); under the photograph the sky side,
  // from 2 px beyond the edge, keeps no more than the star's own wing.
  Image edge(n, n, 1);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) edge.at(c, r) = c < 48 ? 0.6f : 0.0f;
  add_star(edge, 48, 48, 0.5, 1.2);
  const std::vector<std::uint8_t> on_edge = hole(48, 48);
  Image plain = edge, under = edge;
  inpaint(plain, on_edge);
  inpaint(under, on_edge, true);
  float sky_plain = 0, sky_under = 0;
  for (int r = 1; r < n - 1; ++r)
    for (int c = 1; c < n - 1; ++c) {
      float bound = 0;
      for (int dr = -1; dr <= 1; ++dr)
        for (int dc = -1; dc <= 1; ++dc) bound = std::max(bound, edge.at(c + dc, r + dr));
      EXPECT_LE(under.at(c, r), bound);
      if (on_edge[std::size_t(r) * n + c] && c >= 50 && std::hypot(c - 48.0, r - 48.0) >= 4) {
        sky_plain = std::max(sky_plain, plain.at(c, r));
        sky_under = std::max(sky_under, under.at(c, r));
      }
    }
  EXPECT_GT(sky_plain, 0.1f) << "the harmonic fill alone should spread the edge (the test's premise)";
  EXPECT_LT(sky_under, 0.03f) << "more than the star's own wing (0.022 at 3 px) over the sky";
  // 2. On dark sky beside a bright knot (σ 1.5 px, 0.8) just outside the
  // footprint, which lifts the fill. The harmonic fill clipped to the
  // photograph afterwards keeps the star's wings where they fall below it
  // and leaves a plateau at the star, a smaller point source; held under the
  // photograph while it is solved, the fill has no maximum inside the hole.
  Image knot(n, n, 1);
  add_star(knot, 48, 48, 0.5, 1.2);
  add_star(knot, 56, 48, 0.8, 1.5);
  const std::vector<std::uint8_t> beside = hole(48, 48);
  Image filled = knot;
  inpaint(filled, beside, true);
  float ring = 0;
  for (int k = 0; k < 32; ++k)
    ring = std::max(ring, filled.at(int(std::lround(48 + 3 * std::cos(2 * M_PI * k / 32))),
                                    int(std::lround(48 + 3 * std::sin(2 * M_PI * k / 32)))));
  EXPECT_LE(filled.at(48, 48), ring + 1e-4f) << "a bump is left where the star was";
}

TEST(Stars, KnotsOnASharpRimKept) {
  // A small nebula's sharp rim (IC 418 in stellarium's 256² image): a ridge
  // of 2 px σ at radius 30 on a faint disc, with PSF-sized knots on it, as
  // bright again as the rim. A ring about a knot meets the rim twice, in a
  // minority of its samples, so the median alone passes it as a star; on the
  // nebula the ring's 90th percentile must be low too. Stars on dark sky
  // (one 10 px from another) and on the disc's smooth inside still go.
  const int n = 160;
  Image img(n, n, 1);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const double rad = std::hypot(c - 80.0, r - 80.0);
      img.at(c, r) = float(0.4 * std::exp(-(rad - 30) * (rad - 30) / (2 * 2.0 * 2.0)) + (rad < 30 ? 0.15 : 0.0) +
                           (rad >= 30 && rad < 32 ? 0.15 * (32 - rad) / 2 : 0.0));
    }
  for (int k = 0; k < 7; ++k) {
    const double a = 0.4 + k * 2 * M_PI / 7;
    add_star(img, 80 + 30 * std::cos(a), 80 + 30 * std::sin(a), 0.4);
  }
  // The brightest is a star (an 8-bit photograph clips stars, not IC 418's rim).
  const Planted stars[] = {{20, 20, 1.0}, {30.5, 24.5, 0.3}, {140.2, 130.7, 0.4}, {72.3, 86.6, 0.5}};
  for (const Planted& s : stars) add_star(img, s.x, s.y, s.peak);
  const StarField field = detect_stars(img);
  for (const Star& s : field.stars)
    EXPECT_GT(std::abs(std::hypot(s.x - 80, s.y - 80) - 30), 4) << "a knot on the rim taken for a star at " << s.x
                                                                << ", " << s.y;
  for (const Planted& p : stars)
    EXPECT_NE(field.owner[std::size_t(std::lround(p.y)) * n + std::size_t(std::lround(p.x))], 0)
        << "star at " << p.x << ", " << p.y << " missed";
}

// A bipolar nebula (two lobes along the axis at θ, a waist between them),
// centred at (cx, cy), with 200 random stars up to twice as bright as the
// lobes, saturating at 1.
Image bipolar_star_field(int w, int h, double theta, double cx, double cy, unsigned seed) {
  Image img(w, h, 3);
  const double t = theta * M_PI / 180, ax = -std::sin(t), ay = std::cos(t);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const double x = c - cx, y = cy - r, along = x * ax + y * ay, across = -x * ay + y * ax;
      double v = 0;
      for (double d : {-38.0, 38.0}) v += 0.45 * std::exp(-((along - d) * (along - d) / (2 * 22.0 * 22.0) +
                                                          across * across / (2 * 14.0 * 14.0)));
      v += 0.2 * std::exp(-(along * along + across * across) / (2 * 8.0 * 8.0));
      for (int ch = 0; ch < 3; ++ch) img.at(c, r, ch) = float(v * (ch == 0 ? 1.0 : 0.7));
    }
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> px(3, w - 3), py(3, h - 3), bright(0.05, 1.0);
  for (int k = 0; k < 200; ++k) add_star(img, px(rng), py(rng), bright(rng));
  std::normal_distribution<float> noise(0.0f, 0.003f);
  for (float& v : img.data) v = std::clamp(v + noise(rng), 0.0f, 1.0f);
  return img;
}

TEST(Prepare, AutoAxisAndCentreInAStarField) {
  // Five angles, the nebula off the image centre: the axis within 3° and the
  // centre within 2 px of the truth.
  int seed = 11;
  for (double theta : {0.0, 27.0, 64.0, 111.0, 158.0}) {
    const double cx = 171.3, cy = 139.6;
    const Image photo = bipolar_star_field(320, 300, theta, cx, cy, seed++);
    PrepareOptions o;
    o.size = 64;
    o.auto_axis = true;
    const PreparedImage p = prepare_photograph(photo, o);
    const double diff = std::fmod(std::abs(p.axis_angle - theta) + 90.0, 180.0) - 90.0;
    EXPECT_LT(std::abs(diff), 3.0) << theta << " estimated as " << p.axis_angle;
    EXPECT_LT(std::hypot(p.centre_x - cx, p.centre_y - cy), 2.0) << theta;
    EXPECT_GE(p.stars_removed, 150) << theta;
  }
}

TEST(Prepare, AutomaticCropFramesTheNebula) {
  const double cx = 171.3, cy = 139.6;
  const Image photo = bipolar_star_field(320, 300, 30, cx, cy, 5);
  PrepareOptions o;
  o.size = 48;
  o.auto_axis = true;
  const PreparedImage p = prepare_photograph(photo, o);
  const CropBox b = p.input_box;
  EXPECT_EQ(b.width(), b.height());
  // Centred on the symmetry centre within half a pixel.
  EXPECT_NEAR(0.5 * (b.x0 + b.x1) - 0.5, p.centre_x, 0.5);
  EXPECT_NEAR(0.5 * (b.y0 + b.y1) - 0.5, p.centre_y, 0.5);
  // 8 % of white as displayed is 0.7 % in linear light: the lobes reach
  // 38 + 3.1·22 ≈ 106 px from the centre above it, and the box is that
  // radius with its margin (×1.15 + 2), inside the 320 × 300 image.
  EXPECT_GT(b.width(), 2 * 100);
  EXPECT_LT(b.width(), 2 * 135);
  EXPECT_NEAR(p.nebula_radius, 48 * 0.5 / 1.15, 3.0);
  // What the cameras see is the box resampled: its mean is the box's mean.
  double box_sum = 0, img_sum = 0;
  for (int r = std::max(0, b.y0); r < std::min(photo.height, b.y1); ++r)
    for (int c = std::max(0, b.x0); c < std::min(photo.width, b.x1); ++c) box_sum += p.cleaned.at(c, r, 0);
  for (int i = 0; i < 48 * 48; ++i) img_sum += p.image.data[i * 3];
  EXPECT_NEAR(img_sum / (48.0 * 48.0), box_sum / (double(b.width()) * b.height()), 1e-4);
  // --crop none frames the whole image about its own centre (CONTRACT §6).
  o.crop = CropMode::none;
  const CropBox whole = prepare_photograph(photo, o).input_box;
  EXPECT_NEAR(0.5 * (whole.x0 + whole.x1), 160.0, 0.5);
  EXPECT_NEAR(0.5 * (whole.y0 + whole.y1), 150.0, 0.5);
  EXPECT_LE(whole.x0, 0);
  EXPECT_LE(whole.y0, 0);
  EXPECT_GE(whole.x1, 320);
  EXPECT_GE(whole.y1, 300);
}

// A nebula that fills the frame brings its smooth gradient into the border
// that the region's threshold reads the sky's scatter from. A noise-free
// glow (σ 24 px in a 120 × 90 frame, 0.5 at its centre) had read that
// gradient as noise: its threshold was 0.99 of white, its region its core
// (radius 2.3 voxels of 40 with --crop none, a 19 px box with --crop auto),
// and its Earth view missed it by 0.6–0.85. The same glow on a noisy flat
// sky keeps the sky's noise as its scatter, and its region.
TEST(Prepare, FrameFillingGlowIsFramed) {
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.0f, 0.01f);
  for (const bool noisy : {false, true}) {
    Image img(120, 90, 1);
    for (int r = 0; r < 90; ++r)
      for (int c = 0; c < 120; ++c) {
        const double d2 = (c - 60.0) * (c - 60.0) + (r - 45.0) * (r - 45.0);
        img.at(c, r) = noisy ? float(0.05 + 0.5 * std::exp(-d2 / (2 * 8.0 * 8.0))) + noise(rng)
                             : float(0.5 * std::exp(-d2 / (2 * 24.0 * 24.0)));
      }
    PrepareOptions o;
    o.size = 40;
    const PreparedImage p = prepare_photograph(img, o);
    std::printf("%s: box %d px, nebula radius %.1f voxels\n", noisy ? "σ 8 on noisy sky" : "σ 24 glow",
                p.input_box.width(), p.nebula_radius);
    if (noisy) {
      // 8 % of white as displayed reaches about 2.6 σ: a box of about 50 px.
      EXPECT_GT(p.input_box.width(), 40);
      EXPECT_LT(p.input_box.width(), 64);
    } else {
      EXPECT_GT(p.input_box.width(), 100);
    }
  }
}

// A nebula that fills the frame, dim at the top and bright at the bottom
// (0.1 to 1, with a core): the border's median (0.55) was taken for the
// sky and the image's upper half was cut to black. The border's darkest
// part is the level instead. A sky with a gradient about a nebula, and a
// flat pedestal of raw counts under one, keep the median.
TEST(Prepare, FrameFillingNebulaKeepsItsDimSide) {
  const auto image = [](double sky, double gradient, double ramp) {
    Image img(120, 90, 1);
    for (int r = 0; r < 90; ++r)
      for (int c = 0; c < 120; ++c) {
        const double d2 = (c - 60.0) * (c - 60.0) + (r - 45.0) * (r - 45.0);
        img.at(c, r) = float(sky + gradient * c / 119.0 + ramp * (0.1 + 0.9 * r / 89.0) + 0.8 * std::exp(-d2 / 200));
      }
    return img;
  };
  bool nebula = false;
  const Image filled = image(0, 0, 1);
  const std::vector<float> level = sky_level(filled, &nebula);
  EXPECT_TRUE(nebula);
  EXPECT_NEAR(level[0], 0.1 + 0.9 * 1.5 / 89, 0.01);  // the top band's median (rows 0–3)
  EXPECT_GT(estimate_background(filled)[0], 0.5);     // the frame's median
  PrepareOptions o;
  o.size = 40;
  o.crop = CropMode::none;
  o.keep_stars = true;
  const PreparedImage p = prepare_photograph(filled, o);
  EXPECT_TRUE(p.frame_is_nebula);
  const auto black = std::count(p.cleaned.data.begin(), p.cleaned.data.end(), 0.0f);
  EXPECT_LT(double(black) / double(p.cleaned.data.size()), 0.05);  // 45 % before
  for (const auto& [sky, gradient] : {std::pair{0.05, 0.03}, std::pair{10.0, 0.2}}) {
    const Image img = image(sky, gradient, 0);
    EXPECT_EQ(sky_level(img, &nebula), estimate_background(img)) << sky;
    EXPECT_FALSE(nebula) << sky;
  }
}

// A lone compact source on black sky (600 × 20, σ 5 px as displayed) is
// taken for a star: with --keep-stars it is framed and kept, and without, the
// refusal says that the stars were everything (it had said the image was
// black after background subtraction, with --keep-stars too).
TEST(Prepare, LoneCompactSourceIsNotLost) {
  // As an 8-bit sRGB file of that profile decodes.
  Image img(600, 20, 3);
  for (int r = 0; r < 20; ++r)
    for (int c = 0; c < 600; ++c) {
      const double g = std::exp(-((c - 300.0) * (c - 300.0) + (r - 10.0) * (r - 10.0)) / 50.0);
      for (int ch = 0; ch < 3; ++ch) img.at(c, r, ch) = srgb_to_linear(float(std::floor(g * 255) / 255));
    }
  PrepareOptions o;
  o.size = 32;
  o.keep_stars = true;
  const PreparedImage kept = prepare_photograph(img, o);
  EXPECT_NEAR(kept.centre_x, 300.0, 1.0);
  EXPECT_NEAR(kept.centre_y, 10.0, 1.5);  // the frame clips the profile unevenly (rows 0–19)
  double sum = 0;
  for (float v : kept.image.data) sum += v;
  EXPECT_GT(sum, 0.0);
  o.keep_stars = false;
  try {
    prepare_photograph(img, o);
    ADD_FAILURE() << "a photograph of stars alone was accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("taken for a star"), std::string::npos) << e.what();
  }
}

// A bipolar nebula's Earth view with compact features that come in mirror
// pairs: its hourglass lobes (a cone wall, σ 2 px, cut at |s| = 30 px along
// the axis) and an equatorial ring (radius 12 px, tube σ `tube`) seen edge
// on, whose two ends are bright knots, or two ansae (knots of σ `tube` on the
// axis at ±34 px). The axis at `theta` degrees (CONTRACT §3), centre at the
// middle of the 96² image; line integrals along z through the voxel centres.
Image mirrored_knots_image(double theta, double tube, bool ansae) {
  const int n = 96;
  const double t = theta * M_PI / 180, ax = -std::sin(t), ay = std::cos(t), h = (n - 1) / 2.0;
  Image img(n, n, 1);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const double x = c - h, y = h - r, s = x * ax + y * ay;
      double sum = 0;
      for (int k = 0; k < n; ++k) {
        const double z = k - h, px = x - s * ax, py = y - s * ay, rho = std::sqrt(px * px + py * py + z * z);
        const double wall = rho - 0.55 * std::abs(s) - 3;
        if (std::abs(s) < 30) sum += std::exp(-wall * wall / 8);
        if (ansae)
          for (double end : {-34.0, 34.0}) sum += 3 * std::exp(-((s - end) * (s - end) + rho * rho) / (2 * tube * tube));
        else
          sum += 2 * std::exp(-((rho - 12) * (rho - 12) + s * s) / (2 * tube * tube));
      }
      img.at(c, r) = float(sum);
    }
  return img;
}

// The ring's two ends and the ansae were taken for stars (2 to 6 of them,
// with the PSF measured on themselves) and filled: the Earth view lost 19–43 %
// of the image (relative L2; docs/guide.md, step 2 of the preparation). They
// are mirror images of each other about the axis or the centre, which stars
// are not, and stay, also where noise hides one of the two from the
// detector. A 300-star field keeps losing its stars, an exact chance pair
// among them included.
TEST(Stars, MirrorPairsAreNebula) {
  for (const bool ansae : {false, true})
    for (const double theta : {0.0, 30.0, 45.0})
      for (const double tube : {1.5, 2.5}) {
        const Image img = mirrored_knots_image(theta, tube, ansae);
        PrepareOptions o;
        o.size = 96;
        o.crop = CropMode::none;
        o.axial = true;
        o.axis_angle = theta;
        const PreparedImage p = prepare_photograph(img, o);
        double err = 0, norm = 0;
        for (std::size_t i = 0; i < img.data.size(); ++i) {
          err += (p.image.data[i] - img.data[i]) * (p.image.data[i] - img.data[i]);
          norm += double(img.data[i]) * img.data[i];
        }
        EXPECT_EQ(p.stars_removed, 0) << (ansae ? "ansae" : "ring") << " at " << theta << "°, tube " << tube;
        EXPECT_LT(std::sqrt(err / norm), 1e-6) << (ansae ? "ansae" : "ring") << " at " << theta << "°, tube " << tube;
      }
  // On a pedestal of raw counts with noise (1000 + 10 × the image, σ 5), the
  // noise takes one end of the ring below the detector's tests in some
  // draws: the other then has no detected twin, but its mirror image in the
  // image is one.
  for (const unsigned seed : {1u, 2u, 5u, 6u, 11u, 16u}) {  // one end alone is found in draws 5, 6, 11 and 16
    std::mt19937 noise_rng(seed);
    std::normal_distribution<float> noise(0.0f, 5.0f);
    const Image clean = mirrored_knots_image(30, 2.5, false);
    Image raw = clean;
    for (float& v : raw.data) v = 1000 + 10 * v + noise(noise_rng);
    PrepareOptions o;
    o.size = 96;
    o.crop = CropMode::none;
    o.axis_angle = 30;
    const PreparedImage p = prepare_photograph(raw, o);
    EXPECT_EQ(p.stars_removed, 0) << "seed " << seed << ", " << p.stars_found << " found";
  }
  // A field of 300 stars of like brightness, one of them placed at another's
  // mirror point through the centre: a chance pair is likely among so many, so
  // none is taken for one.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> where(10, 246);
  Image field(256, 256, 1);
  for (float& v : field.data) v = 0.01f;
  std::vector<std::pair<double, double>> at;
  for (int k = 0; k < 300; ++k) at.push_back({std::round(where(rng)), std::round(where(rng))});
  at.back() = {255 - at.front().first, 255 - at.front().second};
  for (const auto& [x, y] : at) add_star(field, x, y, 0.5);
  StarField sf = detect_stars(field);
  const std::size_t found = sf.stars.size();
  EXPECT_GE(found, 200u);  // some overlap
  EXPECT_EQ(keep_mirror_pairs(sf, field, 127.5, 127.5, std::nullopt), 0);
  EXPECT_EQ(sf.stars.size(), found);
  // The same pair alone on the sky is a pair.
  Image two(256, 256, 1);
  for (float& v : two.data) v = 0.01f;
  add_star(two, at.front().first, at.front().second, 0.5);
  add_star(two, at.back().first, at.back().second, 0.5);
  add_star(two, 40, 200, 0.5);  // and a star without a partner
  StarField pair = detect_stars(two);
  ASSERT_EQ(pair.stars.size(), 3u);
  EXPECT_EQ(keep_mirror_pairs(pair, two, 127.5, 127.5, std::nullopt), 2);
  ASSERT_EQ(pair.stars.size(), 1u);
  EXPECT_NEAR(pair.stars[0].x, 40, 1.0);
}

// A dense field (600 stars at peaks of 0.01–0.2) with four bright stars
// (0.5–0.8), two of them placed through the centre. Counted per class of
// like brightness (within a factor 2), a chance pair of the four was rare
// (0.0005 expected), and the two were kept as knots. Over the field's
// classes chance pairs are not rare (0.07), and they stay stars: Barnard's
// Loop's tile 2 (636 detections) kept its brightest star and one of half its
// flux, 1.2 px from its mirror point, whose shell drew a ring through every
// novel view. The same four among 30 faint stars keep the pair.
TEST(Stars, ChancePairsInADenseFieldAreStars) {
  const std::pair<double, double> a{150, 200}, b{511 - 150, 511 - 200};
  const auto bright_four = [&](Image& img) {
    add_star(img, a.first, a.second, 0.8);
    add_star(img, b.first, b.second, 0.5);
    add_star(img, 420, 60, 0.6);
    add_star(img, 60, 430, 0.7);
  };
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> where(10, 502), decades(0, 1.3);
  Image field(512, 512, 1);
  for (float& v : field.data) v = 0.01f;
  for (int k = 0; k < 600; ++k) {
    const double x = std::round(where(rng)), y = std::round(where(rng));
    add_star(field, x, y, 0.2 * std::pow(10.0, -decades(rng)));
  }
  bright_four(field);
  StarField sf = detect_stars(field);
  ASSERT_EQ(stars_found_near(sf, {a, b}, 1.5), 2);
  EXPECT_GE(sf.stars.size(), 400u);
  EXPECT_EQ(keep_mirror_pairs(sf, field, 255.5, 255.5, std::nullopt), 0);
  EXPECT_EQ(stars_found_near(sf, {a, b}, 1.5), 2);
  Image sky(512, 512, 1);
  for (float& v : sky.data) v = 0.01f;
  for (int k = 0; k < 30; ++k) add_star(sky, 30 + 15 * k, 470 - 3 * k, 0.05);
  bright_four(sky);
  StarField sparse = detect_stars(sky);
  ASSERT_EQ(stars_found_near(sparse, {a, b}, 1.5), 2);
  EXPECT_EQ(keep_mirror_pairs(sparse, sky, 255.5, 255.5, std::nullopt), 2);
  EXPECT_EQ(stars_found_near(sparse, {a, b}, 1.5), 0);
}

TEST(Prepare, CropBoxesParsedAndRefused) {
  const CropBox b = parse_crop_box("10,20,110,70", 200, 100);
  EXPECT_EQ(b.as_array(), (std::array<int, 4>{10, 20, 110, 70}));
  EXPECT_THROW(parse_crop_box("10,20,10,70", 200, 100), InputError);    // empty
  EXPECT_THROW(parse_crop_box("300,20,400,70", 200, 100), InputError);  // outside
  EXPECT_THROW(parse_crop_box("-50,-50,0,0", 200, 100), InputError);    // outside
  EXPECT_THROW(parse_crop_box("10,20,110", 200, 100), InputError);      // malformed
  EXPECT_THROW(parse_crop_box("a,b,c,d", 200, 100), InputError);
  // A box that reaches past the image is allowed (padded with zeros).
  EXPECT_NO_THROW(parse_crop_box("-10,-10,50,50", 200, 100));
  // square_box: the least square centred within half a pixel (both sides
  // share the side's parity), within a quarter where the parities agree.
  const CropBox s = square_box(99.5, 49.0, 30.2);
  EXPECT_EQ(s.width(), s.height());
  EXPECT_GE(s.width(), 61);
  EXPECT_NEAR(0.5 * (s.x0 + s.x1) - 0.5, 99.5, 0.5);
  EXPECT_NEAR(0.5 * (s.y0 + s.y1) - 0.5, 49.0, 0.5);
  const CropBox t = square_box(99.4, 49.3, 30.2);
  EXPECT_NEAR(0.5 * (t.x0 + t.x1) - 0.5, 99.4, 0.25);
  EXPECT_NEAR(0.5 * (t.y0 + t.y1) - 0.5, 49.3, 0.25);
}

TEST(PhotoMetrics, ExactCases) {
  // The same image: no error; the render at half the photograph's exposure:
  // still none, the exposure being fitted.
  Image a(20, 20, 3);
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(0, 1);
  for (float& v : a.data) v = u(rng);
  Image half = a;
  for (float& v : half.data) v *= 0.5f;
  EXPECT_NEAR(displayed_error(half, a, false), 0.0, 1e-6);
  // 8-bit quantisation of the default tone map costs at most half a step
  // per value, relative to values of mean ≈ 0.7 displayed.
  EXPECT_LT(displayed_error(a, a, true), 0.03);
  // A disc of radius 5 inside r = 6 leaves nothing outside; one pixel of
  // value 1 outside, against 80 pixels of value 1 inside, is 1/81 of the flux.
  Image disc(21, 21, 1);
  for (int r = 0; r < 21; ++r)
    for (int c = 0; c < 21; ++c) disc.at(c, r) = std::hypot(c - 10, r - 10) <= 5 ? 1.0f : 0.0f;
  EXPECT_EQ(outside_flux_fraction(disc, 6), 0.0);
  double inside = 0;
  for (float v : disc.data) inside += v;
  disc.at(0, 10) = 1;
  EXPECT_NEAR(outside_flux_fraction(disc, 6), 1.0 / (inside + 1), 1e-9);
  EXPECT_NEAR(outside_peak(disc, 6), 1.0, 1e-9);
}

TEST(PhotoMetrics, PointSourcesLeftInTheRender) {
  // Six stars in a 200² photograph, five inside the box [40, 40, 160, 160]
  // and one of them at its centre (kept, not counted); the render (the box at
  // half resolution) shows two of the four others.
  Image photo(200, 200, 1), render(60, 60, 1);
  const double stars[][2] = {{100, 100}, {60, 70}, {140, 60}, {80, 150}, {150, 140}, {20, 20}};
  for (const auto& s : stars) add_star(photo, s[0], s[1], 0.6);
  for (int k : {1, 2}) add_star(render, (stars[k][0] - 40 + 0.5) * 0.5 - 0.5, (stars[k][1] - 40 + 0.5) * 0.5 - 0.5, 0.6);
  const PointSourceCount n = point_sources_left(photo, CropBox{40, 40, 160, 160}, render, 4.0);
  EXPECT_EQ(n.in_photo, 4);
  EXPECT_EQ(n.in_render, 2);
  // Four stars of flux 0.6·2π·1.1², a quarter of it per render pixel area.
  EXPECT_NEAR(n.star_flux, 4 * 0.6 * 2 * M_PI * 1.21 * 0.25, 0.15 * n.star_flux);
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

// A 128² image of profile(along, across) about its centre, `along` the
// axis at θ degrees counter-clockwise from up.
template <class Profile>
Image image_about_axis(double theta, Profile profile) {
  const int n = 128;
  Image img(n, n, 1);
  const double t = theta * M_PI / 180, ax = -std::sin(t), ay = std::cos(t);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const double x = c - 64.0, y = 64.0 - r;
      img.at(c, r) = float(profile(x * ax + y * ay, -x * ay + y * ax));
    }
  return img;
}

// How far (degrees, modulo 180) estimate_axis_angle lands from θ.
double axis_miss(const Image& img, double theta) {
  return std::abs(std::fmod(std::abs(estimate_axis_angle(img) - theta) + 90.0, 180.0) - 90.0);
}

TEST(Prepare, AxisOfTiltedElongatedBlob) {
  for (double theta : {0.0, 25.0, 120.0}) {
    const Image img = image_about_axis(theta, [](double along, double across) {
      return std::exp(-along * along / 600.0 - across * across / 80.0);
    });
    EXPECT_LT(axis_miss(img, theta), 1.5) << theta << " estimated as " << estimate_axis_angle(img);
  }
}

TEST(Prepare, AxisAlongTheRimOfABrightCoredEllipse) {
  // IC 418's shape: a faint elliptical rim (semi-axes 34 and 28 px) about a
  // bright core elongated the other way (σ 5 and 8 px). Both are mirror
  // lines; the linear moments are nearly round and point across (0.029),
  // the square-root ones along the rim as seen (0.081). Before, the search
  // started across and stayed there.
  for (double theta : {30.0, 140.0}) {
    const Image img = image_about_axis(theta, [](double along, double across) {
      const double rho = std::hypot(along / 34, across / 28);
      return 0.04 * std::exp(-(rho - 1) * (rho - 1) / (2 * 0.07 * 0.07)) +
             std::exp(-along * along / 50.0 - across * across / 128.0);
    });
    EXPECT_LT(axis_miss(img, theta), 1.5) << theta << " estimated as " << estimate_axis_angle(img);
  }
}

// PreparedImage::axial_extent, the region's distance from the axis along it
// (what the constraint's revolved outline is made of, schedule/jobs.cpp): a
// uniform ellipse with semi-axes 40 along the axis and 16 across has the
// half-width 16·√(1 − a²/40²) at a (input pixels), and none beyond its ends.
TEST(Prepare, AxialExtentIsTheRegionsHalfWidthAlongTheAxis) {
  for (double theta : {30.0, 125.0}) {
    const Image img = image_about_axis(theta, [](double along, double across) {
      return std::hypot(along / 40, across / 16) <= 1 ? 1.0 : 0.0;
    });
    PrepareOptions o;
    o.axial = true;
    o.auto_axis = false;
    o.axis_angle = theta;
    const PreparedImage p = prepare_photograph(img, o);
    const double scale = double(p.image.width) / p.input_box.width();
    const int half = int(p.axial_extent.size() / 2);
    // The region holds the edge's blur too (its threshold is 8 % of white
    // on the luminance smoothed by 1 px): up to 3 px more.
    for (double a : {0.0, 20.0, -30.0, 36.0}) {
      const double want = 16 * std::sqrt(1 - a * a / 1600) * scale;
      const double got = p.axial_extent[std::size_t(half + std::lround(a * scale))];
      EXPECT_GT(got, want - 0.5 * scale) << theta << " " << a;
      EXPECT_LT(got, want + 3 * scale) << theta << " " << a;
    }
    for (int i = 0; i < int(p.axial_extent.size()); ++i) {
      if (std::abs(i - half) > 43 * scale) {
        EXPECT_LT(p.axial_extent[std::size_t(i)], 0.0) << theta << " " << i;
      }
    }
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
  // of the issue's acceptance is in docs/validation.md. At 32³ the thin shell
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

TEST(Phantoms, BipolarClumpsIsTheBipolarPlusOffAxisClumps) {
  // Half the bipolar's peak at each clump's centre (the others add < 1e-6),
  // nothing at the centre mirrored across the axis: no axial symmetry.
  const double c[3] = {0.45, 0.2, 0.1};
  auto extra = [](double x, double y, double z) {
    return phantom_density("bipolar-clumps", x, y, z) - phantom_density("bipolar", x, y, z);
  };
  EXPECT_NEAR(extra(c[0], c[1], c[2]), 0.5, 1e-6);
  EXPECT_NEAR(extra(-c[0], c[1], c[2]), 0.0, 1e-6);
  EXPECT_NEAR(extra(0, 0, 0), 0.0, 1e-6);
}

// The approximately symmetric phantoms of bench/validate_novel_views.py
// depart from their symmetric bases as documented (phantom.cpp).
TEST(Phantoms, ApproximatelySymmetricOnesDepartAsDocumented) {
  // Lopsided: the bipolar × (1 + 0.45 x + 0.3 z), brighter toward +x than at the mirror point.
  const double p[3] = {0.3, 0.42, 0.1};
  EXPECT_NEAR(phantom_density("bipolar-lopsided", p[0], p[1], p[2]),
              phantom_density("bipolar", p[0], p[1], p[2]) * (1 + 0.45 * 0.3 + 0.03), 1e-12);
  EXPECT_GT(phantom_density("bipolar-lopsided", p[0], p[1], p[2]), phantom_density("bipolar-lopsided", -p[0], p[1], p[2]));
  // The gap: nothing within 0.35 rad of its direction, the shell beyond 0.45 rad.
  const double r = 0.55, a = std::atan2(0.574, 0.819);
  EXPECT_EQ(phantom_density("shell-gap", r * std::cos(a), 0, r * std::sin(a)), 0.0);
  EXPECT_GT(phantom_density("shell", r * std::cos(a), 0, r * std::sin(a)), 0.5);
  EXPECT_EQ(phantom_density("shell-gap", -r, 0, 0), phantom_density("shell", -r, 0, 0));
  EXPECT_EQ(phantom_density("shell-gap", 0, r, 0), phantom_density("shell", 0, r, 0));
  // Shell-clumps: half the peak more at a clump's centre, the shell alone far from them.
  EXPECT_NEAR(phantom_density("shell-clumps", 0.45, 0.25, 0.2) - phantom_density("shell", 0.45, 0.25, 0.2), 0.5, 1e-3);
  EXPECT_NEAR(phantom_density("shell-clumps", 0, -0.55, 0), phantom_density("shell", 0, -0.55, 0), 1e-9);
  // The ellipsoid's rim peaks at 0.85 of each semi-axis: 0.5525 in x, 0.34 in z.
  EXPECT_NEAR(phantom_density("ellipsoid", 0.85 * 0.65, 0, 0), 1.0, 1e-9);
  EXPECT_NEAR(phantom_density("ellipsoid", 0, 0, 0.85 * 0.4), phantom_density("ellipsoid", 0.85 * 0.65, 0, 0), 1e-12);
  EXPECT_LT(phantom_density("ellipsoid", 0, 0, 0.5525), 0.05);
}

TEST(Reconstruct, PreviewIsHeldToTheEarthView) {
  // --iterations 0 on an object that is not symmetric (the bipolar phantom
  // plus three off-axis clumps): the inversion alone misses the clump's share of
  // the Earth view; the preview, the inversion held by the constraint's
  // steps of a last iteration (inner + final_inner), reproduces the Earth
  // view within 1 % and is no farther from the truth. The log keeps both
  // residuals. Measured at 32³: 17 % → 0.11 %, error 11.8 % → 9.3 %.
  const int n = 32;
  const VolumeGeometry g{{n, n, n}, 1.0};
  const PhantomView pv = phantom_earth_view("bipolar-clumps", g);
  const std::vector<float>& truth = pv.truth;
  const std::shared_ptr<std::vector<float>> img = pv.image;
  const Projector earth(g, Box3::whole(g), {earth_view(n, n, 1.0)});
  ReconstructJob job = test::axial_job(n, 16, 0);
  job.channel_images = {std::vector<std::shared_ptr<const std::vector<float>>>(job.views.size(), img)};
  Image photo(n, n, 1);
  photo.data = *img;
  job.initial = [photo](int, Field& x) { axial_inversion(photo, 0.0, x); };
  job.options.iterations = 0;
  job.options.final_inner = 8;
  job.quiet = true;
  job.log_json = test::test_dir("pipeline_test_files") + "/preview.json";
  struct Figures {
    double residual, error;
  };
  auto run = [&](int inner) {
    job.options.inner = inner;
    const BrickResult r = run_reconstruction(job);
    Field x(g, Box3::whole(g));
    x.from_dense(r.data.data());
    std::vector<float> bx(img->size());
    earth.forward(x, bx.data());
    double r2 = 0, b2 = 0, e2 = 0, t2 = 0;
    for (std::size_t i = 0; i < bx.size(); ++i) {
      r2 += double(bx[i] - (*img)[i]) * (bx[i] - (*img)[i]);
      b2 += double((*img)[i]) * (*img)[i];
    }
    for (std::size_t i = 0; i < truth.size(); ++i) {
      e2 += (double(r.data[i]) - truth[i]) * (double(r.data[i]) - truth[i]);
      t2 += double(truth[i]) * truth[i];
    }
    return Figures{std::sqrt(r2 / b2), e2 / t2};
  };
  const Figures alone = run(0), held = run(2);
  std::printf("Earth residual %.4g -> %.4g, error %.4g -> %.4g\n", alone.residual, held.residual, alone.error,
              held.error);
  EXPECT_GT(alone.residual, 0.03);
  EXPECT_LT(held.residual, 0.01);
  EXPECT_LE(held.error, alone.error);
  std::ifstream in(job.log_json);
  const nlohmann::json log = nlohmann::json::parse(in)["iterations"].at(0);
  EXPECT_NEAR(log["inversion_residual"].get<double>(), alone.residual, 1e-4);
  EXPECT_NEAR(log["constraint_residual"].get<double>(), held.residual, 1e-4);
}

// Two reconstructions at once on two threads (what the Python module does
// with the GIL released) each give what they give alone. The ThreadSanitizer
// build runs it (scripts/test --sanitize).
TEST(Reconstruct, TwoThreadsAtOnceEqualAlone) {
  const int n = 16;
  const VolumeGeometry g{{n, n, n}, 1.0};
  std::vector<ReconstructJob> jobs;
  for (const char* phantom : {"bipolar", "bipolar-clumps"}) {
    const PhantomView pv = phantom_earth_view(phantom, g);
    ReconstructJob job = test::axial_job(n, 6, 0);
    job.channel_images = {std::vector<std::shared_ptr<const std::vector<float>>>(job.views.size(), pv.image)};
    job.options.iterations = 3;
    job.quiet = true;
    jobs.push_back(job);
  }
  const std::vector<float> alone[2] = {run_reconstruction(jobs[0]).data, run_reconstruction(jobs[1]).data};
  std::vector<float> together[2];
  std::thread a([&] { together[0] = run_reconstruction(jobs[0]).data; });
  std::thread b([&] { together[1] = run_reconstruction(jobs[1]).data; });
  a.join();
  b.join();
  EXPECT_EQ(together[0], alone[0]);
  EXPECT_EQ(together[1], alone[1]);
}

// The option table (issue #24) reaches every field of the options by its
// keyword and its long flag, parses text as the command line does, and says
// one line naming the flag on a bad value or an unknown name.
TEST(Options, EveryFieldIsReachableAndBadValuesAreOneLine) {
  std::vector<std::string> keywords;
  for (const OptionSpec& spec : reconstruction_option_specs()) {
    ReconstructionOptions o;
    const ReconstructionOptions before = o;
    std::visit(
        [&](auto member) {
          using T = std::remove_reference_t<decltype(o.*member)>;
          std::string text = "7";
          if constexpr (std::is_same_v<T, std::string>) text = "abc";
          if constexpr (std::is_same_v<T, bool>) text = before.*member ? "false" : "true";
          if constexpr (std::is_same_v<T, double>) text = "0.125";
          set_option(o, spec.keyword(), text);
          EXPECT_NE(o.*member, before.*member) << spec.flags;
          ReconstructionOptions by_flag;
          set_option(by_flag, spec.long_flag(), text);
          EXPECT_EQ(by_flag.*member, o.*member) << spec.flags;
          if constexpr (!std::is_same_v<T, std::string>) {
            try {
              set_option(o, spec.keyword(), "1x");
              ADD_FAILURE() << spec.flags << " took '1x'";
            } catch (const InputError& e) {
              EXPECT_EQ(std::string(e.what()).rfind(spec.long_flag() + " must be", 0), 0u) << e.what();
            }
          }
        },
        spec.field);
    keywords.push_back(spec.keyword());
  }
  // Keywords are unique, and the ones users type are spelled as documented.
  std::vector<std::string> sorted = keywords;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(std::adjacent_find(sorted.begin(), sorted.end()), sorted.end());
  for (const char* k : {"image", "output", "axis_angle", "centre", "quiet", "keep_stars", "no_background"})
    EXPECT_NE(std::find(keywords.begin(), keywords.end(), k), keywords.end()) << k;
  ReconstructionOptions o;
  set_option(o, "--center", "3,4");  // the second spelling of --centre
  EXPECT_EQ(o.centre, "3,4");
  set_option(o, "seed", "18446744073709551615");
  EXPECT_EQ(o.seed, 18446744073709551615ull);
  EXPECT_THROW(set_option(o, "seed", "-1"), InputError);
  EXPECT_THROW(set_option(o, "views", "99999999999"), InputError);
  EXPECT_THROW(set_option(o, "tolerance", "nan"), InputError);
  try {
    set_option(o, "no_such", "1");
    ADD_FAILURE() << "an unknown option was taken";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no option 'no_such'"), std::string::npos) << e.what();
  }
}

// A 40² colour photograph in memory: an elongated Gaussian blob (semi-axes
// a and b px, brighter in blue) on a faint sky, plus `knot` times an
// off-axis knot (a part the symmetry cannot place).
std::shared_ptr<Image> blob_photo(double a, double b, double knot) {
  const int n = 40;
  auto img = std::make_shared<Image>(n, n, 3);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x)
      for (int c = 0; c < 3; ++c) {
        const double r2 = (x - 19.5) * (x - 19.5) / (a * a) + (y - 19.5) * (y - 19.5) / (b * b);
        const double k = std::exp(-((x - 27.0) * (x - 27.0) + (y - 14.0) * (y - 14.0)) / 4.0);
        img->at(x, y, c) = float((0.2 + 0.3 * c) * std::exp(-r2) + knot * k + 0.01);
      }
  return img;
}

// Quick options for it: N, 8 views, 2 iterations, quiet, the stars kept.
ReconstructionOptions small_run(const std::string& size) {
  ReconstructionOptions o;
  o.size = size;
  o.views = 8;
  o.iterations = 2;
  o.quiet = true;
  o.keep_stars = true;
  return o;
}

// A run stepped level by level (issue #24: Python's Reconstruction) is the
// run in one call, bit for bit: a photograph in memory at 32³, FISTA at the
// solve size 16 and then the hold at 32, per colour channel.
TEST(Reconstruction, SteppedEqualsOneRunAndReportsEachLevel) {
  const auto img = blob_photo(8, 12, 0);
  ReconstructionOptions o = small_run("32");
  o.solve_size = 16;
  const PhotoInMemory photo{img, {}};
  const ReconstructionOutput whole = reconstruct(o, Comm::world(), photo);
  Reconstruction rec(o, Comm::world(), photo);
  ScheduledRun& run = rec.run();
  ASSERT_EQ(run.steps(), 6);  // 3 channels × (FISTA at 16³, the hold at 32³)
  std::vector<std::string> stages;
  while (!run.done()) {
    const StepReport r = run.step();
    stages.push_back(r.stage + std::to_string(r.level_size));
    EXPECT_EQ(r.channel, (run.steps_done() - 1) / 2);
    EXPECT_GE(r.constraint_residual, 0.0) << stages.back();
    EXPECT_LT(r.constraint_residual, r.stage == "hold" ? 0.05 : 1.0) << stages.back();
    const Volume it = run.iterate();
    EXPECT_EQ(it.geometry.size.x, r.stage == "hold" ? 32 : 16);
  }
  EXPECT_EQ(stages, (std::vector<std::string>{"fista16", "hold32", "fista16", "hold32", "fista16", "hold32"}));
  EXPECT_THROW(run.step(), InputError);
  const ReconstructionOutput stepped = rec.finish();
  EXPECT_EQ(stepped.part.data, whole.part.data);
  EXPECT_EQ(stepped.part.keys, whole.part.keys);
  EXPECT_EQ(stepped.part.level_sizes, (std::vector<int>{32, 16}));
  ASSERT_EQ(stepped.part.residuals.size(), 3u);
  EXPECT_EQ(stepped.part.residuals, whole.part.residuals);
  EXPECT_THROW(run.iterate(), InputError);
}

// --inclination 30 on the bipolar whose axis leans 30° toward the observer
// (issue #26's acceptance): its four novel views have at most half the
// error of the same run at inclination 0 (measured at 32³; since the start
// is the inversion swept about the inclined axis, 2026-12-21;
// bench/validate_inclination.py gives the 64³ figures: 0.12×).
TEST(Inclination, TheRightInclinationHalvesTheNovelViewError) {
  const int n = 32;
  const VolumeGeometry g{{n, n, n}, 1.0};
  const PhantomView pv = phantom_earth_view("bipolar-inclined", g);
  auto img = std::make_shared<Image>(n, n, 1);
  img->data = *pv.image;
  Volume truth;
  truth.geometry = g;
  truth.data = pv.truth;
  const Renderer truth_render(truth);
  const double directions[4][2] = {{90, 0}, {45, 30}, {0, 90}, {135, -30}};
  auto novel_error = [&](double inclination) {
    ReconstructionOptions o = small_run(std::to_string(n));
    o.views = 64;
    o.iterations = -1;  // the default
    o.crop = "none";
    o.no_background = true;
    o.linear = true;
    o.inclination = inclination;
    const Volume x = reconstruct(o, Comm::world(), PhotoInMemory{img, {}}).part.to_volume();
    EXPECT_EQ(x.geometry, g);
    const Renderer r(x);
    double sum = 0;
    for (const auto& d : directions) {
      RenderOptions ro;
      ro.camera.azimuth = d[0];
      ro.camera.elevation = d[1];
      const Image a = r.render(ro), b = truth_render.render(ro);
      double num = 0, den = 0;
      for (std::size_t p = 0; p < a.data.size(); ++p) {
        num += (a.data[p] - b.data[p]) * (a.data[p] - b.data[p]);
        den += double(b.data[p]) * b.data[p];
      }
      sum += std::sqrt(num / den) / 4;
    }
    return sum;
  };
  const double right = novel_error(30), flat = novel_error(0);
  EXPECT_LT(right, 0.5 * flat) << right << " against " << flat;
  EXPECT_LT(right, 0.3);
}

// --ensemble K (issue #26): the mean is the members' mean and the std the
// sample standard deviation of their luminance, member by member as
// ensemble_member describes them; the members keep member 0's grid and
// framing; K = 1 is the run itself with std 0.
TEST(Ensemble, MeanAndStdAreTheMembersAndKOneIsTheRun) {
  const auto img = blob_photo(7, 11, 0.4);
  ReconstructionOptions o = small_run("24");
  o.axis_angle = "auto";
  const PhotoInMemory photo{img, {}};
  o.ensemble = 1;
  const EnsembleOutput one = reconstruct_ensemble(o, Comm::world(), photo);
  const ReconstructionOutput plain = reconstruct(o, Comm::world(), photo);
  EXPECT_EQ(one.mean.part.data, plain.part.data);
  EXPECT_EQ(*std::max_element(one.std.data.begin(), one.std.data.end()), 0.0f);
  o.ensemble = 3;
  const EnsembleOutput three = reconstruct_ensemble(o, Comm::world(), photo);
  std::vector<std::vector<float>> members;
  for (int i = 0; i < 3; ++i) {
    const ReconstructionOptions m = ensemble_member(o, i, plain.part);
    if (i > 0) {
      EXPECT_NE(m.seed, o.seed);
      EXPECT_NE(m.axis_angle, "auto");
      EXPECT_NE(m.depth_tilt, 0.0);
      EXPECT_EQ(m.size, "24");
    }
    members.push_back(reconstruct(m, Comm::world(), photo).part.data);
  }
  ASSERT_EQ(three.mean.part.data.size(), members[0].size());
  ASSERT_EQ(three.std.data.size(), members[0].size() / 3);
  double worst_mean = 0, worst_std = 0, max_std = 0;
  for (std::size_t q = 0; q < three.std.data.size(); ++q) {
    double y[3], ybar = 0;
    for (int i = 0; i < 3; ++i) {
      const float* v = members[i].data() + 3 * q;
      y[i] = 0.2126 * v[0] + 0.7152 * v[1] + 0.0722 * v[2];
      ybar += y[i] / 3;
      for (int c = 0; c < 3; ++c) {
        const double mean = (members[0][3 * q + c] + members[1][3 * q + c] + members[2][3 * q + c]) / 3.0;
        worst_mean = std::max(worst_mean, std::abs(three.mean.part.data[3 * q + c] - mean));
      }
    }
    double ss = 0;
    for (double v : y) ss += (v - ybar) * (v - ybar);
    worst_std = std::max(worst_std, std::abs(three.std.data[q] - std::sqrt(ss / 2)));
    max_std = std::max(max_std, double(three.std.data[q]));
  }
  EXPECT_LT(worst_mean, 1e-5);
  EXPECT_LT(worst_std, 1e-5);
  EXPECT_GT(max_std, 1e-3);  // the members differ
  const auto key = [&](const char* k) {
    for (const auto& [name, value] : three.mean.part.keys)
      if (name == k) return value;
    return std::string();
  };
  EXPECT_EQ(key("nebula3d_ensemble"), "3");
  EXPECT_EQ(key("nebula3d_ensemble_varied"), three.varied);
  EXPECT_NE(three.varied.find("axis_angle"), std::string::npos);
  EXPECT_EQ(ensemble_std_path("out/v.nrrd"), "out/v_std.nrrd");
  o.views_file = "x.json";
  EXPECT_THROW(reconstruct_ensemble(o, Comm::world(), photo), InputError);
}

// Issue #23 item 4: a kept central star 3.6 px off its ring's centre (the
// whole image framed about its own centre, near enough to be kept) is held apart
// from the tomography and comes back as a ball. The Earth view is the
// prepared photograph, star included; from the side the star's light lies
// within 4 px of where its Earth-view ray meets the sky plane (the solver
// had laid most of it along that ray onto the ring's front and back, a line
// through the side view); and the saved views carry the ball.
TEST(Jobs, KeptCentralStarIsHeldApartAsABall) {
  const int n = 120;
  auto ring = [&](bool star) {
    Image img = ring_image(n, 30, 5.0, 0.4, 5);
    if (star) add_star(img, 63.0, 58.5, 0.8);
    return img;
  };
  const std::string dir = test::test_dir("pipeline_test_files");
  auto run = [&](bool star, const std::string& views_file) {
    write_fits_image(dir + "/ring.fits", ring(star));
    ReconstructionOptions o;
    o.symmetry = "spherical";
    o.views = 16;
    o.iterations = 2;
    o.final_inner = 2;
    o.tau = "0.01";
    o.size = "120";
    o.crop = "none";
    o.quiet = true;
    if (views_file.empty()) {
      o.image = dir + "/ring.fits";
      if (star) o.save_views = dir + "/ring_views.json";
    } else {
      o.views_file = views_file;
    }
    return reconstruct(o, Comm::world(), {}).part.to_volume();
  };
  const Volume a = run(true, ""), replay = run(true, dir + "/ring_views.json"), b = run(false, "");
  // The views file carries the ball, and its schedule (FISTA at the solve
  // size): the replay is the photograph's run.
  EXPECT_EQ(read_views_file(dir + "/ring_views.json").point_sources.size(), 1u);
  EXPECT_EQ(replay.data, a.data);
  write_fits_image(dir + "/ring.fits", ring(true));
  const PhotoJob with = uncropped_photo_job(dir + "/ring.fits", 120, Symmetry::spherical);
  ASSERT_EQ(with.job.point_sources.size(), 1u);
  const int m = with.job.geometry.size.x;
  ASSERT_EQ(a.geometry, with.job.geometry);
  ASSERT_EQ(b.geometry, with.job.geometry);
  auto at = [&](const Volume& v, int i, int j, int k) {
    return double(v.data[std::size_t(i) + std::size_t(m) * (std::size_t(j) + std::size_t(m) * std::size_t(k))]);
  };
  // The Earth view (column sums along z) against the prepared image with its star.
  const std::vector<double> earth = earth_column_sums(a);
  double d2 = 0, p2 = 0;
  for (std::size_t q = 0; q < earth.size(); ++q) {
    const double want = with.prepared.image.data[q] + with.prepared.kept_light.data[q];
    d2 += (earth[q] - want) * (earth[q] - want);
    p2 += want * want;
  }
  EXPECT_LT(std::sqrt(d2 / p2), 4e-3);
  // From the side (sums along x): the star's light is what the two runs differ by.
  const Vec3 star = with.job.point_sources[0].centre;
  EXPECT_NEAR(star.z, 0.0, 1e-12);
  const VolumeGeometry& g = with.job.geometry;
  double near = 0, all = 0;
  for (int k = 0; k < m; ++k)
    for (int j = 0; j < m; ++j) {
      double d = 0;
      for (int i = 0; i < m; ++i) d += at(a, i, j, k) - at(b, i, j, k);
      const Vec3 p = g.voxel_position(0, j, k);
      all += std::abs(d);
      if (std::hypot(p.y - star.y, p.z - star.z) <= 4) near += std::abs(d);
    }
  EXPECT_GT(near / all, 0.85);
}

TEST(Jobs, EarthViewHeldBeyondTheSupport) {
  // A photograph small enough that FISTA runs at N itself (48 < the solve
  // size 64: no hold level). The Earth view's constraint may fill empty
  // voxels only inside its support ball, and a spherical run keeps FISTA's x
  // inside its emission ball, so the light of the frame beyond it (the sky's
  // noise, σ 0.03 beside a ring of 0.4) had no voxel to go to: the Earth view
  // missed its prepared image by 0.083, measured with the fix taken out (a
  // noisy 96² shell at 64³ by 0.103, the star cluster NGC 6025 by 0.41). The
  // inversion beyond the support, held, gives the Earth view exactly, as the
  // hold level does for larger N. On axial lobes FISTA leaves some light
  // beyond the support and misses by 0.0011 alone; the held inversion came
  // to 0.0034 there (the constraint's steps on this uncropped frame are not
  // the exact projection), so FISTA's answer stays: the step never makes the
  // Earth view worse. (A noisy bipolar 64² PNG at the defaults: 0.029 → 1e-7.)
  const int n = 48;
  const std::string dir = test::test_dir("pipeline_test_files");
  for (const Symmetry symmetry : {Symmetry::spherical, Symmetry::axial}) {
    // A ring for the ball; for the axis, lobes along it, narrower across.
    Image img = ring_image(n, 12, 2.0, 0.4, 7);
    if (symmetry == Symmetry::axial)
      for (int r = 0; r < n; ++r)
        for (int c = 0; c < n; ++c) {
          const double x = c - 23.5, y = r - 23.5;
          img.at(c, r) = float(0.01 + 0.4 * std::exp(-(x * x / 18.0 + (std::abs(y) - 9) * (std::abs(y) - 9) / 30.0)) +
                               0.2 * std::exp(-(x * x / 120.0 + y * y / 3.0)));
        }
    std::mt19937 rng(11);
    std::normal_distribution<float> noise(0.0f, 0.03f);
    for (float& v : img.data) v += noise(rng);
    write_fits_image(dir + "/noisy_ring.fits", img);
    ReconstructionOptions o;
    o.image = dir + "/noisy_ring.fits";
    o.symmetry = symmetry == Symmetry::spherical ? "spherical" : "axial";
    o.views = 16;
    o.size = "48";
    o.crop = "none";
    o.quiet = true;
    const Volume a = reconstruct(o, Comm::world(), {}).part.to_volume();
    const PhotoJob pj = uncropped_photo_job(o.image, n, symmetry);
    ASSERT_EQ(a.geometry, pj.job.geometry);
    const double ball = pj.job.support_radius / pj.job.geometry.voxel_size;
    ASSERT_GT(ball, 0.0);
    const int m = pj.job.geometry.size.x;
    const std::vector<double> earth = earth_column_sums(a);
    double d2 = 0, p2 = 0, beyond = 0, all = 0;
    for (int r = 0; r < m; ++r)
      for (int c = 0; c < m; ++c) {
        const std::size_t q = std::size_t(r) * m + std::size_t(c);
        const double want = pj.prepared.image.data[q];
        d2 += (earth[q] - want) * (earth[q] - want);
        p2 += want * want;
        all += std::abs(want);
        if (std::hypot(c - 0.5 * (m - 1), r - 0.5 * (m - 1)) > ball) beyond += std::abs(want);
      }
    EXPECT_GT(beyond / all, 0.02) << o.symmetry;  // the case: light beyond the support ball
    EXPECT_LT(std::sqrt(d2 / p2), symmetry == Symmetry::spherical ? 1e-4 : 2e-3) << o.symmetry;
  }
}

// A star cluster's photograph with a planetary nebula off its centre, as
// stellarium's M46: a faint glow over a disc of sky (0.06, its brightest part
// above the centre), a ring of 0.5 below and left of it, and 300 stars.
Image cluster_with_ring_image(int n) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Image img(n, n, 1);
  const double c = 0.5 * (n - 1);
  for (int r = 0; r < n; ++r)
    for (int q = 0; q < n; ++q) {
      const double x = q - c, y = r - c, ring = std::hypot(x + 0.08 * n, y - 0.12 * n);
      double v = std::hypot(x, y) < 0.47 * n ? 0.06 * std::exp(-(x * x + (y + 0.1 * n) * (y + 0.1 * n)) / (2 * 0.1225 * n * n)) : 0.0;
      v += 0.5 * std::exp(-(ring - 0.035 * n) * (ring - 0.035 * n) / (2 * 0.000144 * n * n)) + (ring < 0.035 * n ? 0.25 : 0.0);
      img.at(q, r) = float(v);
    }
  const double sigma = 0.004 * n + 0.6;
  for (int k = 0; k < 300; ++k) {
    const double rad = 0.46 * n * std::sqrt(u(rng)), t = 2 * 3.14159265358979 * u(rng), a = std::pow(u(rng), 2);
    add_star(img, c + rad * std::cos(t), c + rad * std::sin(t), a, sigma);
  }
  // As an 8-bit photograph's values are read (sRGB decoded, CONTRACT §2).
  for (float& v : img.data) v = srgb_to_linear(std::min(v, 1.0f));
  return img;
}

TEST(Jobs, StreakGuardGivesTheHeldPreview) {
  // Where FISTA's answer streaks (ReconstructJob::streak_guard), the result
  // is the held preview, value for value. FISTA fits one photograph's 128
  // copies; a cluster's glow off the centre (the centre goes to the ring)
  // is inconsistent among them, and its few iterations draw it as spokes
  // about the ring (M46: 44× the Earth view's angular fine structure, 4.3 %
  // of a view's rings). Checked with a hold level (96 > the solve size 64)
  // and without one (64), and from the run's log.
  const std::string dir = test::test_dir("pipeline_test_files");
  write_fits_image(dir + "/cluster.fits", cluster_with_ring_image(128));
  write_fits_image(dir + "/guard_ring.fits", ring_image(48, 14, 2.0, 0.4, 5));
  const auto run = [&](const std::string& image, const std::string& size, double guard, int iterations) {
    ReconstructionOptions o;
    o.image = dir + "/" + image;
    o.symmetry = "spherical";
    o.views = 32;
    o.size = size;
    o.quiet = true;
    o.streak_guard = guard;
    o.iterations = iterations;
    o.log_json = dir + "/guard_log.json";
    const Volume v = reconstruct(o, Comm::world(), {}).part.to_volume();
    std::ifstream in(o.log_json);
    const nlohmann::json log = nlohmann::json::parse(in);
    double figure = -1;
    for (const auto& e : log["iterations"])
      if (e.contains("streak_guard")) figure = e["streak_guard"].get<double>();
    return std::pair{v, figure};
  };
  for (const std::string size : {"96", "64"}) {
    const auto [preview, none] = run("cluster.fits", size, -1, 0);
    const auto [guarded, figure] = run("cluster.fits", size, -1, -1);
    const auto [plain, unmeasured] = run("cluster.fits", size, 0, -1);
    EXPECT_EQ(none, -1.0);  // the preview runs no FISTA, and the guard measures nothing
    EXPECT_GT(figure, 4.0) << size;
    EXPECT_EQ(unmeasured, -1.0);
    EXPECT_EQ(guarded.data, preview.data) << size;
    EXPECT_NE(plain.data, preview.data) << size;  // FISTA's answer, the guard off
  }
  // A clean ring: FISTA's novel views have 3.2× the Earth view's angular
  // fine structure, but 0.1 % of their rings, under the 2 % that counts.
  const auto [ring, ring_figure] = run("guard_ring.fits", "48", -1, -1);
  const auto [ring_plain, none] = run("guard_ring.fits", "48", 0, -1);
  EXPECT_GT(ring_figure, 1.0);
  EXPECT_EQ(ring.data, ring_plain.data);
}

TEST(Jobs, SupportBallStaysInsideTheCube) {
  // A nebula framed tightly (its halo reaches the frame's edge). Its support
  // ball, 1.25 R + 4, would reach past the cube's faces (here 1.66 N/2),
  // which would then cut the ball's taper off: a flat-faced haze along the
  // rays in the novel views (issue #23 item 5). It is the cube's inscribed
  // ball instead, whose taper ends at 0 on the faces.
  const int n = 64;
  Image img(n, n, 1);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      const double x = c - 31.5, y = 31.5 - r;
      img.at(c, r) = float(0.3 * std::exp(-(x * x + 0.4 * y * y) / (2 * 12.0 * 12.0)) + 0.02 * (1 + x / 40));
    }
  const std::string dir = test::test_dir("pipeline_test_files");
  write_fits_image(dir + "/framed.fits", img);
  const PhotoJob pj = uncropped_photo_job(dir + "/framed.fits", 64, Symmetry::axial);
  EXPECT_GT(1.25 * pj.prepared.nebula_radius + 4, 0.5 * n * 1.2);  // the case: it would reach out
  EXPECT_DOUBLE_EQ(pj.job.support_radius, 0.5 * n * pj.job.geometry.voxel_size);
}

TEST(Jobs, CompareReplaysTheRecordedPreparation) {
  // reconstruct records its preparation in the volume's header; compare
  // prepares the photograph again from those keys. The two must see the very
  // same image, whatever the options (auto crop and centre, an auto axis,
  // kept stars, the sky kept), or compare scores against a misaligned input.
  Image photo = nebula_image(150, 0.05, 0.004, 7);
  add_star(photo, 30, 40, 0.5);
  add_star(photo, 110, 70, 0.3);
  add_star(photo, 76.3, 74.8, 0.4);  // near the centre: the central star
  const std::string path = test::test_dir("pipeline_test_files") + "/photo.fits";
  write_fits_image(path, photo);
  for (int variant = 0; variant < 3; ++variant) {
    PhotoSetup s;
    s.image = path;
    s.prepare.size = 40;
    s.prepare.auto_axis = variant == 0;
    s.prepare.keep_stars = variant == 1;
    s.prepare.background = variant != 2;
    s.cameras.views = 4;
    s.cameras.symmetry = variant == 2 ? Symmetry::spherical : Symmetry::axial;
    const PhotoJob job = photo_job(s, false, Comm::world());
    Volume v;
    v.geometry = job.job.geometry;
    v.keys = job.keys;
    const Replay r = replay_preparation(v, "volume", photo.width, photo.height);
    ASSERT_TRUE(r.recorded);
    const Image again = prepare_photograph(read_image(path), r.prepare).image;
    ASSERT_EQ(again.data.size(), job.prepared.image.data.size()) << "variant " << variant;
    // The job's image less a kept star's light (held apart as a ball), which compare sees.
    const std::vector<float>& light = job.prepared.kept_light.data;
    double diff = 0;
    for (std::size_t i = 0; i < again.data.size(); ++i)
      diff = std::max(diff, double(std::abs(again.data[i] - job.prepared.image.data[i] - (light.empty() ? 0 : light[i]))));
    EXPECT_LT(diff, 1e-6) << "variant " << variant;
    EXPECT_EQ(r.prepare.keep_stars, s.prepare.keep_stars);
    EXPECT_EQ(r.prepare.background, s.prepare.background);
  }
  // --saturation is recorded exactly, so that compare masks the same pixels;
  // a malformed level is refused by name.
  PhotoSetup s;
  s.image = path;
  s.prepare.size = 40;
  s.cameras.views = 4;
  s.saturation = 0.1234567890123;
  Volume v;
  v.keys = photo_job(s, false, Comm::world()).keys;
  EXPECT_EQ(replay_preparation(v, "volume", photo.width, photo.height).saturation, s.saturation);
  for (const char* bad : {"", "-1", "0.5x", "nan"}) {
    v.keys = {{"nebula3d_background", "1"}, {"nebula3d_centre", "75 75"}, {"nebula3d_saturation", bad}};
    if (*bad == '\0') {
      EXPECT_EQ(replay_preparation(v, "volume", 150, 150).saturation, 0.0);
      continue;
    }
    try {
      replay_preparation(v, "volume", 150, 150);
      ADD_FAILURE() << "nebula3d_saturation '" << bad << "' accepted";
    } catch (const std::exception& e) {
      EXPECT_NE(std::string(e.what()).find("malformed nebula3d_saturation"), std::string::npos) << e.what();
    }
  }
  // A volume without a recipe: the box alone, the defaults.
  Volume bare;
  bare.geometry = {{40, 40, 40}, 1.0};
  EXPECT_FALSE(replay_preparation(bare, "bare", 150, 150).recorded);
}

TEST(Jobs, ReplayedBoxIsTheRecordedOne) {
  // compare recentres a replayed box on the recorded centre. NGC 6781's
  // (275.9988, 269.1238), recorded to 0.01 px, read back as 276.00, across
  // the half pixel where an even side's box steps: its box moved a pixel.
  PreparedImage p;
  p.centre_x = 275.9988;
  p.centre_y = 269.1238;
  p.input_box = square_box_of_side(p.centre_x, p.centre_y, 288);
  Volume v;
  v.geometry = {{288, 288, 288}, 1.0};
  v.keys = preparation_keys({}, p);
  const Replay r = replay_preparation(v, "volume", 512, 512);
  ASSERT_TRUE(r.prepare.centre);
  const CropBox again = square_box_of_side(r.prepare.centre->first, r.prepare.centre->second, 288);
  EXPECT_EQ(again.x0, p.input_box.x0);
  EXPECT_EQ(again.y0, p.input_box.y0);
  EXPECT_EQ(r.prepare.centre->first, p.centre_x);
}

}  // namespace
}  // namespace neb

namespace neb {
namespace {

// --size auto (CONTRACT §8): the region's pixel size rounded up to 16, capped.
TEST(Prepare, AutomaticSizeFollowsTheRegion) {
  EXPECT_EQ(automatic_size(107, 512), 112);
  EXPECT_EQ(automatic_size(112, 512), 112);
  EXPECT_EQ(automatic_size(363, 512), 368);
  EXPECT_EQ(automatic_size(602, 512), 512);
  EXPECT_EQ(automatic_size(602, 500), 496);
  EXPECT_EQ(automatic_size(3, 512), 16);
}

// The detail measure: a photograph scores 1 against itself, a blurred copy
// less, and the excluded pixels do not count.
TEST(PhotoMetrics, DetailRatioFallsWithBlur) {
  Image photo(64, 64, 1);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0, 1);
  for (float& v : photo.data) v = u(rng);
  EXPECT_NEAR(detail_ratio(photo, photo, {}), 1.0, 1e-9);
  Image scaled = photo;
  for (float& v : scaled.data) v *= 3;  // the exposure is fitted
  EXPECT_NEAR(detail_ratio(scaled, photo, {}), 1.0, 1e-6);
  Image blurred = photo;
  for (int r = 0; r < 64; ++r)
    for (int c = 0; c < 64; ++c) {
      double s = 0;
      int k = 0;
      for (int dr = -1; dr <= 1; ++dr)
        for (int dc = -1; dc <= 1; ++dc)
          if (r + dr >= 0 && r + dr < 64 && c + dc >= 0 && c + dc < 64) {
            s += photo.at(c + dc, r + dr);
            ++k;
          }
      blurred.at(c, r) = float(s / k);
    }
  const double d = detail_ratio(blurred, photo, {});
  EXPECT_LT(d, 0.5);
  EXPECT_GT(d, 0.01);
  std::vector<std::uint8_t> all(64 * 64, 1);
  EXPECT_EQ(detail_ratio(blurred, photo, all), 0.0);
}

// Line artefacts (issue #23 item 6): against a textured disc as its Earth
// view, horizontal stripes and radial hair score high, the same texture
// elsewhere and a sprinkling of stars do not, and the view itself scores 0.
TEST(PhotoMetrics, LineArtefactsSeeStripesAndHairNotTextureOrStars) {
  constexpr int kSide = 256;
  constexpr double kPi = 3.14159265358979323846, kRadius = 100;
  auto textured = [&](unsigned seed) {
    Image img(kSide, kSide, 1);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0, 1);
    std::vector<std::array<double, 3>> blobs(400);
    for (auto& b : blobs) b = {u(rng) * kSide, u(rng) * kSide, u(rng) < 0.5 ? -1.0 : 1.0};
    for (int y = 0; y < kSide; ++y)
      for (int x = 0; x < kSide; ++x) {
        const double r = std::hypot(x - 127.5, y - 127.5);
        if (r > kRadius) continue;
        double t = 0;
        for (const auto& b : blobs) t += b[2] * std::exp(-(std::pow(x - b[0], 2) + std::pow(y - b[1], 2)) / 18.0);
        img.at(x, y) = float(0.4 + 0.05 * t);
      }
    return img;
  };
  auto energy = [&](const Image& img) { return line_energy(img, 0.95 * kRadius, 0.7 * kRadius); };
  const Image earth = textured(1);
  const LineEnergy e = energy(earth);
  Image stripes = earth, hair = earth, stars = earth;
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<std::array<double, 2>> points(25);
  for (auto& p : points) p = {28 + 200 * u(rng), 28 + 200 * u(rng)};
  for (int y = 0; y < kSide; ++y)
    for (int x = 0; x < kSide; ++x) {
      const double r = std::hypot(x - 127.5, y - 127.5);
      if (r > kRadius) continue;
      stripes.at(x, y) += float(0.06 * std::cos(2 * kPi * y / 8.0));
      const double phi = std::atan2(y - 127.5, x - 127.5) * 180 / kPi + 180;
      if (r > 30 && std::abs(std::remainder(phi, 10.0)) < 0.3 * 180 / kPi / r) hair.at(x, y) += 0.15f;
      for (const auto& p : points)
        stars.at(x, y) += float(0.3 * std::exp(-(std::pow(x - p[0], 2) + std::pow(y - p[1], 2)) / 2.0));
    }
  EXPECT_EQ(line_artefacts(e, e), 0.0);
  const double s = line_artefacts(energy(stripes), e), h = line_artefacts(energy(hair), e);
  const double other = line_artefacts(energy(textured(7)), e), points_only = line_artefacts(energy(stars), e);
  std::printf("lines: stripes %.3f, hair %.3f, other texture %.3f, stars %.3f\n", s, h, other, points_only);
  EXPECT_GT(energy(stripes).bands, 5 * e.bands);
  EXPECT_GT(energy(hair).radial, e.radial + 0.5 * e.all);
  EXPECT_GT(s, 2.0);
  EXPECT_GT(h, 0.5);
  EXPECT_LT(other, 0.25);
  EXPECT_LT(points_only, 0.25);
}

}  // namespace
}  // namespace neb
