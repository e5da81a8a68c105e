#include "nebula3d/render/render.h"

#include <algorithm>
#include <cstdlib>
#include <cfloat>
#include <cmath>

#include "nebula3d/core/error.h"
#include "nebula3d/core/memory.h"
#include "nebula3d/core/parallel.h"
#include "nebula3d/gpu/cuda.h"
#include "nebula3d/projectors/projector.h"
#include "nebula3d/projectors/render_kernel.h"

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

namespace {
// The camera's rays for render_kernel.h, in grid coordinates.
RenderRays render_rays(const VolumeGeometry& g, const View& view, const RenderOptions& o) {
  RenderRays r{};
  r.projection = int(o.camera.projection);
  r.width = view.width;
  r.height = view.height;
  const Vec3 o0 = g.to_grid(view.ray_origin(0, 0)), du = g.to_grid(view.ray_origin(1, 0)) - o0,
             dv = g.to_grid(view.ray_origin(0, 1)) - o0;
  // The eye `distance` radii from the centre, against the view direction.
  const double radius = 0.5 * std::sqrt(double(g.size.x) * g.size.x + double(g.size.y) * g.size.y +
                                        double(g.size.z) * g.size.z);
  const Vec3 eye = g.to_grid({0, 0, 0}) - (o.camera.distance * radius) * view.direction;
  const Vec3 right = view.right();
  for (int a = 0; a < 3; ++a) {
    r.origin[a] = float(o0[a]);
    r.du[a] = float(du[a]);
    r.dv[a] = float(dv[a]);
    r.dir[a] = float(view.direction[a]);
    r.right[a] = float(right[a]);
    r.up[a] = float(view.up[a]);
    r.eye[a] = float(eye[a]);
  }
  r.tan_half = float(std::tan(0.5 * o.camera.fov_deg * kDeg));
  r.h = float(g.voxel_size);
  r.kappa = float(o.absorption);
  return r;
}
}  // namespace

Renderer::Renderer(const Volume& v, Backend backend) : geometry_(v.geometry), backend_(resolve_backend(backend)) {
  // The fields (with their borders) and one channel's copy on the way in.
  const auto& e = geometry_.size;
  const double n = double(e.x + 2) * (e.y + 2) * (e.z + 2);
  require_memory(std::uint64_t(4 * n * (v.channels + 1)), "rendering", "downsample the volume with a smaller --size first");
  for (int ch = 0; ch < v.channels; ++ch) {
    fields_.emplace_back(geometry_, Box3::whole(geometry_));
    fields_.back().from_dense(v.channel(ch).data());
  }
}

Image Renderer::render(const View& view, const RenderOptions& o) const {
  const VolumeGeometry& g = geometry_;
  const int channels = int(fields_.size());
  // The image, a channel's buffer and the rays' per-pixel set-up (about 64 bytes).
  require_memory(std::uint64_t(view.pixel_count()) * (4 * (channels + 1) + 64), "an image of " +
                 std::to_string(view.width) + "x" + std::to_string(view.height), "use a smaller --size");
  Image out(view.width, view.height, channels);
  const RenderRays rays = render_rays(g, view, o);
  std::vector<float> img(std::size_t(view.pixel_count()));
  // Emission only, orthographic: exactly the forward projection (one
  // operator for all channels).
  const auto projection = o.camera.projection == Projection::orthographic && o.absorption == 0
                              ? make_brick_operator(g, Box3::whole(g), {view}, backend_)
                              : nullptr;
  for (int ch = 0; ch < channels; ++ch) {
    const Field& x = fields_[ch];
    const RayGrid grid = ray_grid(x);
    if (projection) {
      projection->apply(x, img.data());
    } else if (backend_ == Backend::cuda) {
      gpu::render(rays, grid, x.data(), std::int64_t(x.storage_size()), img.data());
    } else {
      using L = CpuLanes;
      constexpr int W = Lanes<L>::width;
      parallel_for(view.height, [&](std::int64_t r) {
        for (int c0 = 0; c0 < view.width; c0 += W) {
          L o[3], d[3], t_min;
          typename Lanes<L>::Mask start;
          for (int l = 0; l < W; ++l) {
            float origin[3] = {0, 0, 0}, dir[3] = {0, 0, 1}, t = 0;
            const bool ok = c0 + l < view.width && camera_ray(rays, c0 + l, int(r), origin, dir, t);
            for (int a = 0; a < 3; ++a) {
              lane_set(o[a], l, origin[a]);
              lane_set(d[a], l, dir[a]);
            }
            lane_set(t_min, l, t);
            lane_set(start, l, ok);
          }
          const L sum = emission_absorption(grid, x.data(), o, d, t_min, start, rays.h, rays.kappa);
          for (int l = 0; l < W && c0 + l < view.width; ++l) img[std::size_t(r) * view.width + c0 + l] = lane_get(sum, l);
        }
      });
    }
    for (std::size_t i = 0; i < img.size(); ++i) out.data[i * channels + ch] = img[i];
  }
  return out;
}

namespace {

// The p-th percentile of one value per pixel, reduce(pixel's channels ≥ 0).
template <class Reduce>
double pixel_percentile(const Image& raw, double percentile, Reduce reduce) {
  std::vector<float> value(std::size_t(raw.width) * raw.height);
  for (std::size_t i = 0; i < value.size(); ++i) value[i] = reduce(raw.data.data() + i * raw.channels, raw.channels);
  const std::size_t k = std::min(value.size() - 1, std::size_t(percentile / 100.0 * (value.size() - 1)));
  std::vector<float> sorted = value;
  std::nth_element(sorted.begin(), sorted.begin() + k, sorted.end());
  double level = sorted[k];
  if (!(level > 0)) level = *std::max_element(value.begin(), value.end());
  return level > 0 ? level : 1.0;
}

}  // namespace

double auto_white(const Image& raw, double percentile) {
  return pixel_percentile(raw, percentile, [](const float* p, int channels) {
    float m = 0;
    for (int c = 0; c < channels; ++c) m = std::max(m, p[c]);
    return m;
  });
}

double luminance_level(const Image& raw, double percentile) {
  return pixel_percentile(raw, percentile, [](const float* p, int channels) {
    float s = 0;
    for (int c = 0; c < channels; ++c) s += std::max(0.0f, p[c]);
    return s / channels;
  });
}

Image tone_map(const Image& raw, const ToneMap& t) {
  const double white = t.white > 0 ? t.white : auto_white(raw, t.percentile);
  const float scale = float(std::pow(2.0, t.exposure) / white);
  Image out(raw.width, raw.height, raw.channels);
  for (std::size_t i = 0; i < raw.data.size(); ++i) {
    const float v = std::max(0.0f, raw.data[i] * scale);
    out.data[i] = t.log         ? std::log1p(100.0f * v) / std::log1p(100.0f)
                  : t.gamma > 0 ? std::pow(std::min(v, 1.0f), float(1.0 / t.gamma))
                                : linear_to_srgb(v);
    out.data[i] = std::min(out.data[i], 1.0f);
  }
  return out;
}

std::vector<View> animation_views(const VolumeGeometry& g, const Camera& start, Path path, Vec3 axis, int frames,
                                  std::vector<double>* distances) {
  require(frames >= 1, "--frames must be at least 1");
  const View v0 = camera_view(g, start);
  std::vector<View> views;
  if (distances) distances->clear();
  if (path == Path::turntable) {
    require(norm(axis) > 0, "the turntable axis must not be zero");
    const Vec3 a = normalized(axis);
    for (int i = 0; i < frames; ++i) {
      View v = v0;
      const double ang = 2 * 3.14159265358979323846 * i / frames;
      v.direction = rotate(v0.direction, a, ang);
      v.up = rotate(v0.up, a, ang);
      validate_view(v, "animation");
      views.push_back(v);
      if (distances) distances->push_back(start.distance);
    }
  } else {
    // Fly-by: the eye moves from −2 to +2 radii along the camera's right
    // vector, `distance` radii in front of the centre, looking at the centre.
    const Vec3 right = v0.right(), back = -v0.direction;
    for (int i = 0; i < frames; ++i) {
      const double s = frames == 1 ? 0.0 : -2.0 + 4.0 * i / (frames - 1);
      const Vec3 eye = s * right + start.distance * back;  // in radii
      View v = v0;
      v.direction = normalized(-eye);
      v.up = v0.up;
      validate_view(v, "animation");
      views.push_back(v);
      if (distances) distances->push_back(norm(eye));
    }
  }
  return views;
}

namespace {
double reference_max(const Image& ref) {
  double m = 0;
  for (float v : ref.data) m = std::max(m, double(v));
  return m > 0 ? m : 1.0;
}
}  // namespace

double psnr(const Image& reference, const Image& test) {
  require(reference.width == test.width && reference.height == test.height, "PSNR needs images of the same size");
  const Image a = channel_mean(reference), b = channel_mean(test);
  const double m = reference_max(a);
  double mse = 0;
  for (std::size_t i = 0; i < a.data.size(); ++i) mse += std::pow((a.data[i] - b.data[i]) / m, 2);
  mse /= double(a.data.size());
  return mse > 0 ? 10.0 * std::log10(1.0 / mse) : INFINITY;
}

double ssim(const Image& reference, const Image& test) {
  require(reference.width == test.width && reference.height == test.height, "SSIM needs images of the same size");
  const Image a = channel_mean(reference), b = channel_mean(test);
  const double m = reference_max(a);
  const int w = a.width, h = a.height, rad = 5;
  double kernel[11], ks = 0;
  for (int i = -rad; i <= rad; ++i) ks += kernel[i + rad] = std::exp(-i * i / (2 * 1.5 * 1.5));
  for (double& k : kernel) k /= ks;
  const double c1 = 0.01 * 0.01, c2 = 0.03 * 0.03;
  double total = 0;
  int count = 0;
  for (int r = rad; r < h - rad; ++r)
    for (int c = rad; c < w - rad; ++c) {
      double mx = 0, my = 0, sxx = 0, syy = 0, sxy = 0;
      for (int dr = -rad; dr <= rad; ++dr)
        for (int dc = -rad; dc <= rad; ++dc) {
          const double k = kernel[dr + rad] * kernel[dc + rad];
          const double x = a.at(c + dc, r + dr) / m, y = b.at(c + dc, r + dr) / m;
          mx += k * x;
          my += k * y;
          sxx += k * x * x;
          syy += k * y * y;
          sxy += k * x * y;
        }
      const double vx = sxx - mx * mx, vy = syy - my * my, cxy = sxy - mx * my;
      total += ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2));
      ++count;
    }
  return count ? total / count : 1.0;
}

Camera named_view(const std::string& name, const Volume& v) {
  Camera c;
  if (name == "earth") return c;
  if (name == "side") {
    c.azimuth = 90;
    return c;
  }
  if (name == "top") {
    c.elevation = 90;
    return c;
  }
  require(name == "axis", "--view must be earth, axis, side or top, not '" + name + "'");
  constexpr double deg = 3.14159265358979323846 / 180;
  const double t = std::atof(v.key("nebula3d_axis_angle").c_str()) * deg;
  const double i = std::atof(v.key("nebula3d_inclination_deg").c_str()) * deg;
  const double ax = -std::sin(t) * std::cos(i), ay = std::cos(t) * std::cos(i), az = std::sin(i);
  c.elevation = std::asin(std::clamp(ay, -1.0, 1.0)) / deg;
  c.azimuth = std::abs(ay) > 0.999999 ? 0.0 : std::atan2(ax, az) / deg;
  return c;
}

Image uncertainty_tint(const Image& shown, const Image& mean_raw, const Image& std_raw) {
  require(shown.width == mean_raw.width && shown.height == mean_raw.height && std_raw.width == shown.width &&
              std_raw.height == shown.height && std_raw.channels == 1,
          "the uncertainty render must match the render's size");
  const Image lum = luminance(mean_raw), shown_lum = luminance(shown);
  const float peak = *std::max_element(lum.data.begin(), lum.data.end());
  Image out(shown.width, shown.height, 3);
  const float magenta[3] = {1.0f, 0.25f, 1.0f};
  for (std::size_t p = 0; p < lum.data.size(); ++p) {
    const float l = lum.data[p];
    const float u = l > 1e-3f * peak && peak > 0 ? std::clamp(2.0f * std_raw.data[p] / l, 0.0f, 1.0f) : 0.0f;
    for (int c = 0; c < 3; ++c) {
      const float base = shown.data[p * std::size_t(shown.channels) + std::size_t(shown.channels == 3 ? c : 0)];
      out.data[p * 3 + std::size_t(c)] = (1.0f - u) * base + u * shown_lum.data[p] * magenta[c];
    }
  }
  return out;
}

Image side_by_side(const std::vector<Image>& tiles) {
  int w = 0, h = 0, ch = 1;
  for (const Image& t : tiles) {
    w += t.width;
    h = std::max(h, t.height);
    ch = std::max(ch, t.channels);
  }
  Image out(w, h, ch);
  int x0 = 0;
  for (const Image& t : tiles) {
    for (int r = 0; r < t.height; ++r)
      for (int c = 0; c < t.width; ++c)
        for (int k = 0; k < ch; ++k) out.at(x0 + c, r, k) = t.at(c, r, std::min(k, t.channels - 1));
    x0 += t.width;
  }
  return out;
}

}  // namespace neb
