#include "nebula3d/render/render.h"

#include <algorithm>
#include <cmath>

#include "nebula3d/core/error.h"
#include "nebula3d/core/parallel.h"
#include "nebula3d/projectors/projector.h"

namespace neb {

namespace {
constexpr double kDeg = 3.14159265358979323846 / 180.0;

// The camera frame: position direction p (unit, from the centre toward the
// camera), viewing direction d = −p, up w.
void camera_frame(const Camera& c, Vec3& d, Vec3& w) {
  // Elevation: toward +y about the x axis; azimuth: about +y toward +x; roll
  // turns the image counter-clockwise about the viewing direction.
  Vec3 p{0, 0, 1}, up{0, 1, 0};
  p = rotate(p, {-1, 0, 0}, c.elevation * kDeg);
  up = rotate(up, {-1, 0, 0}, c.elevation * kDeg);
  p = rotate(p, {0, 1, 0}, c.azimuth * kDeg);
  up = rotate(up, {0, 1, 0}, c.azimuth * kDeg);
  d = -p;
  w = rotate(up, p, c.roll * kDeg);
}
}  // namespace

View camera_view(const VolumeGeometry& g, const Camera& c) {
  const int n = std::max(g.size.x, g.size.y);
  View v;
  v.width = c.width > 0 ? c.width : g.size.x;
  v.height = c.height > 0 ? c.height : g.size.y;
  require(c.zoom > 0, "--zoom must be positive");
  // Cover the volume's extent across the shorter image side.
  v.pixel_size = g.voxel_size * n / std::min(v.width, v.height) / c.zoom;
  if (c.width <= 0 && c.height <= 0) v.pixel_size = g.voxel_size / c.zoom;
  camera_frame(c, v.direction, v.up);
  validate_view(v, "camera");
  return v;
}

Image render(const Volume& vol, const RenderOptions& o) {
  const VolumeGeometry& g = vol.geometry;
  const View view = camera_view(g, o.camera);
  Image out(view.width, view.height, vol.channels);
  Field x(g, Box3::whole(g));
  const RayGrid grid = ray_grid(x);
  for (int ch = 0; ch < vol.channels; ++ch) {
    x.from_dense(vol.channel(ch).data());
    if (!o.camera.perspective && o.absorption == 0) {
      // Emission only, orthographic: exactly the forward projection.
      Projector p(g, Box3::whole(g), {view});
      std::vector<float> img(std::size_t(view.pixel_count()));
      p.forward(x, img.data());
      for (std::size_t i = 0; i < img.size(); ++i) out.data[i * vol.channels + ch] = img[i];
      continue;
    }
    // Per-pixel rays in grid coordinates.
    const double radius = 0.5 * std::sqrt(double(g.size.x) * g.size.x + double(g.size.y) * g.size.y +
                                          double(g.size.z) * g.size.z);
    const Vec3 centre = g.to_grid({0, 0, 0});
    const Vec3 right = view.right();
    const double tan_half = std::tan(0.5 * o.camera.fov_deg * kDeg);
    const float kappa = float(o.absorption);
    const float h = float(g.voxel_size);
    parallel_for(view.height, [&](std::int64_t r) {
      for (int c = 0; c < view.width; ++c) {
        Vec3 origin, dir;
        if (o.camera.perspective) {
          origin = centre - (o.camera.distance * radius) * view.direction;
          const double sx = (2.0 * (c + 0.5) / view.width - 1.0) * tan_half * view.width / view.height;
          const double sy = (1.0 - 2.0 * (r + 0.5) / view.height) * tan_half;
          dir = normalized(view.direction + sx * right + sy * view.up);
        } else {
          origin = g.to_grid(view.ray_origin(c, double(r)));
          dir = view.direction;
        }
        const float of[3] = {float(origin.x), float(origin.y), float(origin.z)};
        const float df[3] = {float(dir.x), float(dir.y), float(dir.z)};
        float sum = 0, transmittance = 1;
        const float* data = x.data();
        const std::int64_t sy = grid.stride[1], sz = grid.stride[2];
        // Front to back: each cell segment's exact emission integral, dimmed by
        // the transmittance accumulated in front of it (absorption ∝ density).
        walk_ray(grid, of, df, [&](std::int64_t base, const float w[8]) {
          GatherCorners gc{data, sy, sz};
          gc(base, w);
          const float e = gc.sum * h;
          sum += transmittance * e;
          if (kappa > 0) transmittance *= std::exp(-kappa * e);
        });
        out.at(c, int(r), ch) = sum;
      }
    });
  }
  return out;
}

Image tone_map(const Image& raw, const ToneMap& t) {
  std::vector<float> lum(std::size_t(raw.width) * raw.height);
  for (std::size_t i = 0; i < lum.size(); ++i) {
    float s = 0;
    for (int c = 0; c < raw.channels; ++c) s += std::max(0.0f, raw.data[i * raw.channels + c]);
    lum[i] = s / raw.channels;
  }
  std::vector<float> sorted = lum;
  const std::size_t k = std::min(sorted.size() - 1, std::size_t(t.percentile / 100.0 * (sorted.size() - 1)));
  std::nth_element(sorted.begin(), sorted.begin() + k, sorted.end());
  float white = sorted[k];
  if (!(white > 0)) white = *std::max_element(lum.begin(), lum.end());
  if (!(white > 0)) white = 1;
  const float scale = float(std::pow(2.0, t.exposure)) / white;
  Image out(raw.width, raw.height, raw.channels);
  for (std::size_t i = 0; i < raw.data.size(); ++i) {
    const float v = std::max(0.0f, raw.data[i] * scale);
    out.data[i] = t.log ? std::log1p(100.0f * v) / std::log1p(100.0f) : std::pow(std::min(v, 1.0f), float(1.0 / t.gamma));
    out.data[i] = std::min(out.data[i], 1.0f);
  }
  return out;
}

}  // namespace neb
