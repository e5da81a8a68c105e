// Proves the renderer: the emission-only orthographic Earth render equals the
// forward projection; the per-pixel ray path (used for perspective and
// absorption) agrees with it for an orthographic camera; a perspective ball
// has the silhouette that its geometry predicts; colour channels stay apart;
// absorption only darkens.
#include <gtest/gtest.h>

#include <cmath>

#include "nebula3d/phantoms/phantom.h"
#include "nebula3d/projectors/projector.h"
#include "nebula3d/render/render.h"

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

}  // namespace
}  // namespace neb
