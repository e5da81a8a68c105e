// Proves the renderer: the emission-only orthographic Earth render equals the
// forward projection; the per-pixel ray path (used for perspective and
// absorption) agrees with it for an orthographic camera; a perspective ball
// has the silhouette that its geometry predicts; colour channels stay apart;
// absorption only darkens; the automatic white does not clip a red nebula.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "nebula3d/core/error.h"
#include "nebula3d/phantoms/phantom.h"
#include "nebula3d/projectors/projector.h"
#include "nebula3d/render/render.h"
#include "reference.h"

namespace neb {
namespace {

Volume phantom_volume(const std::string& name, int n, int channels = 1, int only = -1) {
  Volume v;
  v.geometry = {{n, n, n}, 1.0};
  v.channels = channels;
  const auto d = make_phantom(name, v.geometry);
  v.data.assign(d.size() * channels, 0.0f);
  for (int c = 0; c < channels; ++c)
    if (only < 0 || c == only) v.set_channel(c, d);
  return v;
}

// render --view axis looks along the recorded axis, inclination included
// (the viewer's button computes the same, viewer_test); the other names are
// fixed cameras; a bad name is one line.
TEST(NamedViews, AxisFollowsTheRecordedInclination) {
  Volume v;
  v.keys = {{"nebula3d_axis_angle", "30.000"}, {"nebula3d_inclination_deg", "25.000"}};
  const Camera c = named_view("axis", v);
  EXPECT_NEAR(c.elevation, 51.710096, 1e-5);
  EXPECT_NEAR(c.azimuth, -46.996928, 1e-5);
  v.keys = {{"nebula3d_axis_angle", "30.000"}};
  EXPECT_NEAR(named_view("axis", v).elevation, 60.0, 1e-9);
  EXPECT_NEAR(named_view("axis", v).azimuth, -90.0, 1e-9);
  EXPECT_EQ(named_view("side", v).azimuth, 90.0);
  EXPECT_EQ(named_view("top", v).elevation, 90.0);
  EXPECT_EQ(named_view("earth", v).azimuth, 0.0);
  EXPECT_THROW(named_view("front", v), InputError);
}

// render --uncertainty's tint: no tint where the std is 0, the shown colour
// kept; full magenta at the pixel's own brightness from a relative std of
// 50 %; halfway at 25 %; nothing where there is no emission.
TEST(UncertaintyTint, ExactCases) {
  Image shown(4, 1, 3), mean(4, 1, 3), sd(4, 1, 1);
  for (int p = 0; p < 4; ++p)
    for (int c = 0; c < 3; ++c) {
      shown.at(p, 0, c) = 0.2f + 0.2f * c;  // luminance 0.2 + 0.2·(0.7152 + 2·0.0722)
      mean.at(p, 0, c) = p == 3 ? 0.0f : 2.0f;
    }
  sd.data = {0.0f, 1.0f, 0.5f, 1.0f};  // relative 0, 50 %, 25 %; no emission
  const Image out = uncertainty_tint(shown, mean, sd);
  const float l = 0.2126f * 0.2f + 0.7152f * 0.4f + 0.0722f * 0.6f;
  const float magenta[3] = {1.0f, 0.25f, 1.0f};
  for (int c = 0; c < 3; ++c) {
    EXPECT_FLOAT_EQ(out.at(0, 0, c), shown.at(0, 0, c));
    EXPECT_NEAR(out.at(1, 0, c), l * magenta[c], 1e-6);
    EXPECT_NEAR(out.at(2, 0, c), 0.5f * shown.at(2, 0, c) + 0.5f * l * magenta[c], 1e-6);
    EXPECT_FLOAT_EQ(out.at(3, 0, c), shown.at(3, 0, c));
  }
  EXPECT_THROW(uncertainty_tint(shown, mean, Image(3, 1, 1)), InputError);
}

TEST(Render, OrthographicEarthViewEqualsForwardProjection) {
  const Volume v = phantom_volume("marschner-lobb", 24);
  RenderOptions o;
  const Image img = render(v, o);
  Field x(v.geometry, Box3::whole(v.geometry));
  x.from_dense(v.data.data());
  Projector p(v.geometry, Box3::whole(v.geometry), {earth_view(24, 24, 1.0)});
  std::vector<float> ref(24 * 24);
  p.forward(x, ref.data());
  for (std::size_t i = 0; i < ref.size(); ++i) EXPECT_NEAR(img.data[i], ref[i], 1e-5 * std::abs(ref[i]) + 1e-6);
  // The per-pixel ray path (negligible absorption) gives the same numbers.
  o.absorption = 1e-9;
  const Image walk = render(v, o);
  for (std::size_t i = 0; i < ref.size(); ++i) EXPECT_NEAR(walk.data[i], ref[i], 1e-4 * std::abs(ref[i]) + 1e-5);
  // Absorption only darkens.
  o.absorption = 0.5;
  const Image dark = render(v, o);
  for (std::size_t i = 0; i < ref.size(); ++i) EXPECT_LE(dark.data[i], ref[i] * (1 + 1e-5) + 1e-6);
}

TEST(Render, PerspectiveBallSilhouette) {
  // Ball of radius R = 0.6·(N−1)/2 voxels, camera at distance D from its
  // centre: the silhouette's half-angle is asin(R/D), i.e. a disc of radius
  // tan(asin(R/D))/tan(fov/2)·H/2 pixels.
  const int n = 48;
  const Volume v = phantom_volume("ball", n);
  RenderOptions o;
  o.camera.projection = Projection::perspective;
  o.camera.width = o.camera.height = 200;
  o.camera.fov_deg = 40;
  o.camera.distance = 2.0;
  const Image img = render(v, o);
  const double radius_vol = 0.5 * std::sqrt(3.0 * n * n);
  const double D = 2.0 * radius_vol, R = 0.6 * (n - 1) / 2.0 + 0.5;  // +½: the tent's ramp at the surface
  const double expected = std::tan(std::asin(R / D)) / std::tan(20.0 * M_PI / 180) * 100.0;
  int width = 0;  // lit pixels on the middle row
  for (int c = 0; c < 200; ++c) width += img.at(c, 100) > 1e-3f;
  EXPECT_NEAR(width / 2.0, expected, 2.0);
}

TEST(Render, DomeMasterFromInsideTheVolume) {
  // From the centre, pixel (c, r) of the azimuthal-equidistant dome sees the
  // half-line at angle θ = 90°·ρ from the view direction (ρ: distance from the
  // image centre, 1 at the rim); its value must be the integral along that
  // half-line (reference: Simpson quadrature of the tent-sum field). Pixels
  // outside the disc stay black.
  const int n = 20;
  const Volume v = phantom_volume("marschner-lobb", n);
  RenderOptions o;
  o.camera.projection = Projection::fisheye;
  o.camera.distance = 0;
  o.camera.width = o.camera.height = 32;
  const Image img = render(v, o);
  for (int r = 0; r < 32; ++r)
    for (int c = 0; c < 32; ++c) {
      const double u = (c + 0.5) / 16.0 - 1, w = 1 - (r + 0.5) / 16.0, rho = std::sqrt(u * u + w * w);
      if (rho > 1) {
        EXPECT_EQ(img.at(c, r), 0.0f);
        continue;
      }
      if ((r * 32 + c) % 37) continue;  // a sample of the pixels
      const double theta = rho * M_PI / 2, phi = std::atan2(w, u);
      const Vec3 d{std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), -std::cos(theta)};
      double ref = 0;
      const int steps = 4000;
      const double len = n, hstep = len / steps;
      for (int i = 0; i <= steps; ++i)
        ref += (i == 0 || i == steps ? 1 : (i % 2 ? 4 : 2)) * test::field_at(v.geometry, v.data, (i * hstep) * d);
      ref *= hstep / 3;
      EXPECT_NEAR(img.at(c, r), ref, 1e-3 * ref + 1e-4) << c << "," << r;
    }
}

TEST(Render, AnimationViewsCircleTheAxis) {
  const VolumeGeometry g{{8, 8, 8}, 1.0};
  const auto views = animation_views(g, Camera{}, Path::turntable, {0, 1, 0}, 8);
  ASSERT_EQ(views.size(), 8u);
  EXPECT_NEAR(views[2].direction.x, -1.0, 1e-12);  // a quarter turn about +y
  for (const View& v : views) EXPECT_NEAR(v.direction.y, 0.0, 1e-12);
  std::vector<double> d;
  const auto fly = animation_views(g, Camera{}, Path::flyby, {0, 1, 0}, 5, &d);
  EXPECT_NEAR(fly[2].direction.z, -1.0, 1e-12);  // passing in front of the centre
  EXPECT_GT(d[0], d[2]);
}

TEST(Render, ColourChannelsStayIndependent) {
  const Volume v = phantom_volume("ball", 16, 3, 1);
  const Image img = render(v, {});
  double r = 0, g = 0, b = 0;
  for (int i = 0; i < 16 * 16; ++i) {
    r += img.data[3 * i];
    g += img.data[3 * i + 1];
    b += img.data[3 * i + 2];
  }
  EXPECT_EQ(r, 0.0);
  EXPECT_EQ(b, 0.0);
  EXPECT_GT(g, 0.0);
  const Image t = tone_map(img, {});
  for (int i = 0; i < 16 * 16; ++i) EXPECT_EQ(t.data[3 * i], 0.0f);
}

// A red nebula's brightest pixel is displayed at white in its red channel,
// not clipped: the automatic white is the brightest channel's percentile.
// With the mean of the channels (0.5 here) red would be doubled and clip,
// and a ramp of red would show as a flat 1 over its upper half.
TEST(Render, AutomaticWhiteDoesNotClipARedNebula) {
  Image img(100, 1, 3);
  for (int x = 0; x < 100; ++x) {
    const float red = 0.01f * float(x + 1);
    img.data[3 * x] = red;
    img.data[3 * x + 1] = img.data[3 * x + 2] = 0.25f * red;
  }
  // The nearest rank of the 99.99th percentile of 100 values is the 99th.
  EXPECT_NEAR(auto_white(img, 99.99), 0.99, 1e-6);
  EXPECT_NEAR(luminance_level(img, 99.99), 0.495, 1e-6);
  const Image t = tone_map(img, {});
  for (int x = 0; x < 100; ++x)
    EXPECT_NEAR(t.data[3 * x], linear_to_srgb(std::min(1.0f, 0.01f * float(x + 1) / 0.99f)), 1e-5) << x;
}

}  // namespace
}  // namespace neb
