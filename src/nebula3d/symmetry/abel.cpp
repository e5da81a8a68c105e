#include "nebula3d/symmetry/abel.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <utility>

#include "nebula3d/core/error.h"
#include "nebula3d/core/parallel.h"
#include "nebula3d/projectors/earth_columns.h"

namespace neb {

namespace {

// ∫ from a to b of (α + βr)·r/√(r² − x²) dr for x ≤ a ≤ b (see abel.h).
double segment(double alpha, double beta, double a, double b, double x) {
  const double x2 = x * x;
  auto prim = [&](double r) {
    const double u = std::sqrt(std::max(0.0, r * r - x2));
    const double log_term = x2 > 0 ? x2 * std::log(r + u) : 0.0;
    return alpha * u + 0.5 * beta * (r * u + log_term);
  };
  return prim(b) - prim(a);
}

// The projection at x ≥ r_0 of the hat function of node k (nodes
// r_k = (k + o)·Δ; with o = 0 node 0's hat is the half hat on [0, Δ], with
// o > 0 the profile is flat on [0, r_0], which no x ≥ r_0 sees).
double hat_projection(int k, double spacing, double x, double offset) {
  const double rk = (k + offset) * spacing, lo = std::max(0.0, rk - spacing), hi = rk + spacing;
  if (x >= hi) return 0;
  double s = 0;
  // Rising part on [r_{k−1}, r_k]: (r − r_{k−1})/Δ; falling on [r_k, r_{k+1}]: (r_{k+1} − r)/Δ.
  if (k > 0 && x < rk) s += segment(-lo / spacing, 1 / spacing, std::max(lo, x), rk, x);
  s += segment(hi / spacing, -1 / spacing, std::max(rk, x), hi, x);
  return 2 * s;
}

// Bilinear sample of a one-channel image at pixel coordinates (c, r), zero
// outside. (Bicubic samples were tried, 2026-12-22: the bipolar phantom's
// bare inversion about an axis at 30° missed its Earth view by 2.4 % instead
// of 3.8 %, but the blur of bilinear samples keeps a photograph's noise out
// of the symmetric model, and without it the streaks of the 18 photographs'
// novel views rose by 5 %: docs/validation.md.)
double sample(const Image& img, double c, double r) {
  const int c0 = int(std::floor(c)), r0 = int(std::floor(r));
  const double fc = c - c0, fr = r - r0;
  auto at = [&](int cc, int rr) {
    return cc < 0 || rr < 0 || cc >= img.width || rr >= img.height ? 0.0 : double(img.at(cc, rr));
  };
  return (1 - fr) * ((1 - fc) * at(c0, r0) + fc * at(c0 + 1, r0)) + fr * ((1 - fc) * at(c0, r0 + 1) + fc * at(c0 + 1, r0 + 1));
}

// Catmull–Rom weights of the four taps about t ∈ [0, 1) (interpolating,
// exact for quadratics).
void catmull_rom(double t, double w[4]) {
  const double t2 = t * t, t3 = t2 * t;
  w[0] = 0.5 * (-t3 + 2 * t2 - t);
  w[1] = 0.5 * (3 * t3 - 5 * t2 + 2);
  w[2] = 0.5 * (-3 * t3 + 4 * t2 + t);
  w[3] = 0.5 * (t3 - t2);
}

// Linear interpolation of a profile on nodes (k + o)·Δ (zero beyond the
// last, flat within the first).
double profile_at(const std::vector<double>& f, double rho, double spacing, double offset = 0) {
  const double u = std::max(0.0, rho / spacing - offset);
  const int k = int(u);
  if (k + 1 >= int(f.size())) return k < int(f.size()) ? f[k] * (1 - (u - k)) : 0.0;
  return f[k] + (u - k) * (f[k + 1] - f[k]);
}

}  // namespace

std::vector<double> abel_matrix(int nodes, double spacing, double offset) {
  std::vector<double> m(std::size_t(nodes) * nodes, 0.0);
  for (int i = 0; i < nodes; ++i)
    for (int k = i; k < nodes; ++k)
      m[std::size_t(i) * nodes + k] = hat_projection(k, spacing, (i + offset) * spacing, offset);
  return m;
}

std::vector<double> abel_project(const std::vector<double>& f, double spacing) {
  const int n = int(f.size());
  const std::vector<double> m = abel_matrix(n, spacing);
  std::vector<double> p(n, 0.0);
  for (int i = 0; i < n; ++i)
    for (int k = i; k < n; ++k) p[i] += m[std::size_t(i) * n + k] * f[k];
  return p;
}

std::vector<double> abel_invert(const std::vector<double>& p, double spacing) {
  return abel_invert(p, abel_matrix(int(p.size()), spacing));
}

std::vector<double> abel_invert(const std::vector<double>& p, const std::vector<double>& m) {
  const int n = int(p.size());
  std::vector<double> f(n, 0.0);
  for (int i = n - 1; i >= 0; --i) {
    double rest = p[i];
    for (int k = i + 1; k < n; ++k) rest -= m[std::size_t(i) * n + k] * f[k];
    f[i] = std::max(0.0, rest / m[std::size_t(i) * n + i]);
  }
  return f;
}

std::vector<std::vector<double>> tilt_averaged(const std::vector<std::vector<double>>& profiles, int reach,
                                               double jitter_deg, double along_offset, double node_offset) {
  const int lines = int(profiles.size()), nodes = profiles.empty() ? 0 : int(profiles.front().size());
  const double J = jitter_deg * 3.14159265358979323846 / 180;
  if (!(J > 0) || nodes < 2) return profiles;
  // α = θ sin ω, θ uniform on [0, J], ω uniform: its density is
  // arccosh(J/|α|)/(πJ) on |α| < J, whose integral from 0 to a is
  // G(a) = (a·arccosh(J/a) + J·arcsin(a/J))/(πJ) (G(J) = ½).
  const auto G = [J](double a) {
    const double m = std::min(std::abs(a), J);
    const double v = m > 0 ? (m * std::acosh(J / m) + J * std::asin(m / J)) / (3.14159265358979323846 * J) : 0.0;
    return a < 0 ? -v : v;
  };
  // The table's value at s along the axis and ρ from it (node units), by
  // Catmull–Rom in both (bilinear interpolation would add a blur of its own,
  // variance up to ⅙ node² a direction); beyond the table the profile is 0,
  // and ρ < 0 is the meridional plane's other half (the field is axisymmetric).
  // Node j < 0 lies at ρ = j + o < 0, the mirror of node −j (o = 0) or
  // −j − 1 (o = ½).
  const auto mirrored = [node_offset](int j) { return j >= 0 ? j : node_offset > 0 ? -j - 1 : -j; };
  const auto at = [&](double s, double rho) {
    const double u = s - along_offset + reach, v = std::abs(rho) - node_offset;
    const int l = int(std::floor(u)), k = int(std::floor(v));
    if (l < -1 || l >= lines || k >= nodes) return 0.0;  // every tap beyond the table
    double wu[4], wv[4];
    catmull_rom(u - l, wu);
    catmull_rom(v - k, wv);
    double sum = 0;
    for (int a = 0; a < 4; ++a) {
      const int li = l - 1 + a;
      if (li < 0 || li >= lines) continue;
      const std::vector<double>& line = profiles[std::size_t(li)];
      for (int b = 0; b < 4; ++b) {
        const int ki = mirrored(k - 1 + b);
        if (ki < nodes) sum += wu[a] * wv[b] * line[std::size_t(ki)];
      }
    }
    return sum;
  };
  // The turn keeps each point's distance from the centre, so a node farther
  // out than every non-zero one (and the interpolation's reach) stays 0: most
  // of a framed table, whose lines reach the image's corners.
  double outermost = -1;
  for (int l = 0; l < lines; ++l)
    for (int k = 0; k < nodes; ++k)
      if (profiles[std::size_t(l)][std::size_t(k)] != 0)
        outermost = std::max(outermost, std::hypot(l - reach + along_offset, k + node_offset));
  std::vector<std::vector<double>> out(std::size_t(lines), std::vector<double>(std::size_t(nodes), 0.0));
  parallel_for(lines, [&](std::int64_t l) {
    const double s = double(l - reach) + along_offset;
    for (int k = 0; k < nodes; ++k) {
      const double radius = std::hypot(s, k + node_offset), beta = std::atan2(k + node_offset, s);
      if (radius > outermost + 3) continue;
      // Bins of α at most one node of arc wide (Catmull–Rom between them),
      // each weighted by its exact mass.
      const int half = int(std::ceil(J * radius));
      if (half == 0) {
        out[std::size_t(l)][std::size_t(k)] = profiles[std::size_t(l)][std::size_t(k)];
        continue;
      }
      const double step = J / (half + 0.5);
      double sum = 0;
      for (int q = -half; q <= half; ++q) {
        const double a = q * step, w = G(a + 0.5 * step) - G(a - 0.5 * step);
        sum += w * at(radius * std::cos(beta + a), radius * std::sin(beta + a));
      }
      out[std::size_t(l)][std::size_t(k)] = std::max(0.0, sum);  // the masses sum to 1
    }
  });
  return out;
}

void axial_inversion(const Image& image, double axis_angle_deg, Field& x, double jitter_deg, double inclination_deg) {
  require(image.channels == 1, "axial_inversion takes one channel");
  const VolumeGeometry& g = x.geometry();
  const double h = g.voxel_size, t = axis_angle_deg * 3.14159265358979323846 / 180;
  const double ax = -std::sin(t), ay = std::cos(t);  // the axis in the sky plane (x right, y up)
  const double ex = std::cos(t), ey = std::sin(t);   // across it
  const double cc = 0.5 * (image.width - 1), cr = 0.5 * (image.height - 1);
  // Lines across the axis at every voxel step along it, reaching the image's
  // corners. Where the axis runs along the pixel grid the lines and their
  // nodes sit on the pixels' centres (½ off the centre of an even-sized
  // image), so that no sample is interpolated and the voxels' rows and
  // columns fall on lines: interpolating at half a pixel, along and across,
  // blurred the bipolar phantom's shell walls, and its bare inversion missed
  // its own Earth view by 5.6 % (test: symmetry_test Abel.AxialInversion*).
  const bool grid_axis = inclination_deg == 0 && (std::abs(ax) < 1e-12 || std::abs(ay) < 1e-12);
  const auto half = [](double centre) { return centre - std::floor(centre); };
  const double os = grid_axis ? half(std::abs(ay) > 0.5 ? cr : cc) : 0.0;  // along the axis
  const double ok = grid_axis ? half(std::abs(ay) > 0.5 ? cc : cr) : 0.0;  // across it
  const int reach = int(std::ceil(0.5 * std::hypot(image.width, image.height))) + 1;
  const int lines = 2 * reach + 1, nodes = reach + 1;
  std::vector<std::vector<double>> profiles(lines);
  // Every line has the same nodes: one matrix serves them all (building it
  // per line cost O(N³) logarithms, 40 s of a 512³ colour preview).
  const std::vector<double> m = abel_matrix(nodes, h, ok);
  parallel_for(lines, [&](std::int64_t l) {
    const double s = double(l - reach) + os;
    std::vector<double> p(nodes);
    for (int k = 0; k < nodes; ++k) {
      double sum = 0;
      for (int side : {-1, 1}) {
        const double wx = s * ax + side * (k + ok) * ex, wy = s * ay + side * (k + ok) * ey;  // pixel units
        sum += sample(image, cc + wx, cr - wy);
      }
      p[k] = 0.5 * sum;
    }
    // Pixel values are line integrals in world units: the profile in the
    // volume's units follows with Δ = h.
    profiles[l] = abel_invert(p, m);
  }, 1);
  profiles = tilt_averaged(profiles, reach, jitter_deg, os, ok);
  const Box3 b = x.box();
  const Index3 e = b.extent();
  // The field at ρ from the axis, between lines `line` and `line` + 1.
  const auto between = [&](int line, double frac, double rho) {
    return (1 - frac) * profile_at(profiles[std::size_t(line)], rho, h, ok) +
           frac * profile_at(profiles[std::size_t(line) + 1], rho, h, ok);
  };
  if (inclination_deg != 0) {
    // The axis leans out of the sky plane (cameras.h axial_axis): a voxel
    // lies at s = p·a along it and ρ = √(|p|² − s²) from it, and takes the
    // profile of the line across the projected axis at s·cos i, where its
    // cross-section projects. The nebula is stretched along its axis by
    // 1/cos i, so that its projected length is the photograph's; each
    // cross-section keeps its width across the axis, which the tilt does
    // not foreshorten. The chord of a line across the projected axis then
    // meets neighbouring cross-sections too, so this is an approximate
    // start (the hold fixes the Earth view).
    const double ci = std::cos(inclination_deg * 3.14159265358979323846 / 180);
    const double si = std::sin(inclination_deg * 3.14159265358979323846 / 180);
    const double a[3] = {ax * ci, ay * ci, si};
    parallel_for(std::int64_t(e.z) * e.y, [&](std::int64_t r) {
      const int k = b.lo.z + int(r / e.y), j = b.lo.y + int(r % e.y);
      float* out = x.data() + x.index(b.lo.x, j, k);
      for (int ii = 0; ii < e.x; ++ii) {
        const Vec3 p = g.voxel_position(b.lo.x + ii, j, k);
        const double along = p.x * a[0] + p.y * a[1] + p.z * a[2];
        const double rho = std::sqrt(std::max(0.0, p.x * p.x + p.y * p.y + p.z * p.z - along * along));
        const double u = along * ci / h + reach;
        const int l = int(std::floor(u));
        out[ii] = l >= 0 && l + 1 < lines ? float(between(l, u - l, rho)) : 0.0f;
      }
    }, 16);
    return;
  }
  // The sweep: voxel (i, j, k) lies at s along the axis and at ρ = √(d² + z²)
  // from it, where s and the in-plane distance d depend on (i, j) alone
  // (the axis lies in the sky plane): both come from a table per (i, j), so
  // that each voxel costs one square root and two profile look-ups.
  struct Column {
    int line;     // profiles[line], profiles[line + 1]; −1: outside
    float frac;   // weight of profiles[line + 1]
    double d2;    // squared in-plane distance from the axis, world units
  };
  std::vector<Column> columns(std::size_t(e.x) * e.y);
  for (int j = b.lo.y; j < b.hi.y; ++j)
    for (int i = b.lo.x; i < b.hi.x; ++i) {
      const Vec3 p = g.voxel_position(i, j, 0);
      const double px = p.x, py = p.y;
      const double along = px * ax + py * ay, across = px * ex + py * ey;
      const double u = along / h - os + reach;
      const int l = int(std::floor(u));
      Column& c = columns[std::size_t(j - b.lo.y) * e.x + (i - b.lo.x)];
      c = {l >= 0 && l + 1 < lines ? l : -1, float(u - l), across * across};
    }
  parallel_for(std::int64_t(e.z) * e.y, [&](std::int64_t r) {
    const int k = b.lo.z + int(r / e.y), j = b.lo.y + int(r % e.y);
    const double z = g.voxel_position(0, 0, k).z, z2 = z * z;
    float* out = x.data() + x.index(b.lo.x, j, k);
    const Column* col = columns.data() + std::size_t(j - b.lo.y) * e.x;
    for (int ii = 0; ii < e.x; ++ii) {
      const Column& c = col[ii];
      double v = 0;
      if (c.line >= 0) {
        const double rho = std::sqrt(c.d2 + z2);
        v = between(c.line, c.frac, rho);
      }
      out[ii] = float(v);
    }
  }, 16);
}

namespace {

// The azimuthal mean of channel `ch` of `image` about pixel (cc, cr) at radii
// k·step pixels, k < nodes (bilinear samples, one a pixel of arc).
std::vector<double> azimuthal_mean(const Image& image, int ch, double cc, double cr, int nodes, double step) {
  const Image plane = image.channels == 1 ? image : image.channel(ch);
  std::vector<double> p(nodes, 0.0);
  for (int k = 0; k < nodes; ++k) {
    const int m = std::max(8, int(std::ceil(2 * 3.14159265358979323846 * k * step)));
    double sum = 0;
    for (int q = 0; q < m; ++q) {
      const double phi = 2 * 3.14159265358979323846 * (q + 0.5) / m;
      sum += sample(plane, cc + k * step * std::cos(phi), cr - k * step * std::sin(phi));
    }
    p[k] = sum / m;
  }
  return p;
}

}  // namespace

void spherical_inversion(const Image& image, Field& x) {
  require(image.channels == 1, "spherical_inversion takes one channel");
  const VolumeGeometry& g = x.geometry();
  const double h = g.voxel_size;
  const int nodes = int(std::ceil(0.5 * std::hypot(image.width, image.height))) + 2;
  const std::vector<double> f =
      abel_invert(azimuthal_mean(image, 0, 0.5 * (image.width - 1), 0.5 * (image.height - 1), nodes, 1.0), h);
  for_each_row(x, [&](int i0, int i1, int j, int k, std::int64_t row) {
    float* out = x.data() + row;
    for (int i = i0; i < i1; ++i) out[i - i0] = float(profile_at(f, norm(g.voxel_position(i, j, k)), h));
  });
}

namespace {

// The sum along z of the ball's profile over voxel column (i, j) of the
// whole grid, times the voxel edge (the grid-aligned projector's line
// integral of the trilinear field, a trapezoid sum).
double ball_column(const std::vector<double>& f, double spacing, Vec3 centre, const VolumeGeometry& g, int i, int j) {
  double sum = 0;
  for (int k = 0; k < g.size.z; ++k) sum += profile_at(f, norm(g.voxel_position(i, j, k) - centre), spacing);
  return sum * g.voxel_size;
}

// Where the Earth view is the grid-aligned one (projectors/earth_columns.h
// is_grid_earth_view: its pixel (c, r) on voxel column (i0 + c, j0 − r) of
// `g`, i0 = 0, j0 = Ny − 1): (i0, j0).
std::optional<std::pair<int, int>> aligned_origin(const View& earth, const VolumeGeometry& g) {
  if (!is_grid_earth_view(g, earth)) return std::nullopt;
  return std::pair{0, g.size.y - 1};
}

}  // namespace

PointSource point_source_ball(const Image& light, double u, double v, double radius, const View& earth,
                              const VolumeGeometry& g) {
  require(radius > 0, "a point source needs a positive radius");
  // Half-pixel nodes: a star is a few pixels wide, and the ball is sampled
  // at the voxels' centres, whose Earth-view column sums are then the mean
  // profile at each pixel's distance from (u, v) (a trapezoid sum along the
  // column, exact to ~1e-9 for a Gaussian of σ ≥ 1 voxel).
  const double step = 0.5;
  const int nodes = int(std::ceil(radius / step)) + 2;
  PointSource s;
  s.centre = earth.ray_origin(u, v);
  s.spacing = step * earth.pixel_size;
  for (int ch = 0; ch < light.channels; ++ch) {
    std::vector<double> p = azimuthal_mean(light, ch, u, v, nodes, step);
    p.back() = 0;  // the ball ends within its nodes
    const std::vector<double> f = abel_invert(p, s.spacing);
    s.profile.emplace_back(f.begin(), f.end());
  }
  if (const auto o = aligned_origin(earth, g)) {
    const int c0 = std::max(0, int(std::floor(u - radius))), c1 = std::min(light.width - 1, int(std::ceil(u + radius)));
    const int r0 = std::max(0, int(std::floor(v - radius))), r1 = std::min(light.height - 1, int(std::ceil(v + radius)));
    const int size = std::max(c1 - c0, r1 - r0) + 1;
    s.x0 = o->first + c0;
    s.y0 = o->second - (r0 + size - 1);
    s.size = size;
    for (int ch = 0; ch < light.channels; ++ch) {
      std::vector<float> sums(std::size_t(size) * size, 0.0f);
      for (int r = r0; r < std::min(light.height, r0 + size); ++r)
        for (int c = c0; c < std::min(light.width, c0 + size); ++c) {
          const int i = o->first + c, j = o->second - r;
          sums[std::size_t(j - s.y0) * size + std::size_t(i - s.x0)] = light.at(c, r, ch);
        }
      s.columns.push_back(std::move(sums));
    }
  }
  return s;
}

std::vector<float> point_source_light(const std::vector<PointSource>& sources, int channel, const View& earth,
                                      const VolumeGeometry& g) {
  std::vector<float> light(std::size_t(earth.pixel_count()), 0.0f);
  const auto o = aligned_origin(earth, g);
  if (!o) return light;
  for (const PointSource& s : sources) {
    if (channel >= int(s.columns.size())) continue;
    for (int b = 0; b < s.size; ++b)
      for (int a = 0; a < s.size; ++a) {
        const int c = s.x0 + a - o->first, r = o->second - (s.y0 + b);
        if (c >= 0 && r >= 0 && c < earth.width && r < earth.height)
          light[std::size_t(r) * earth.width + c] += s.columns[std::size_t(channel)][std::size_t(b) * s.size + a];
      }
  }
  return light;
}

void add_point_source(const PointSource& source, int channel, Field& x) {
  if (channel < 0 || channel >= int(source.profile.size())) return;
  const std::vector<double> f(source.profile[std::size_t(channel)].begin(), source.profile[std::size_t(channel)].end());
  const double reach = source.spacing * double(f.size());
  const VolumeGeometry& g = x.geometry();
  // Each column's scale: its wanted sum over the ball's own (1 outside the
  // square; 0 where the ball's sum is below 1e-4 of its peak, which only its
  // outermost wing reaches).
  std::vector<double> scale;
  if (source.size > 0 && channel < int(source.columns.size())) {
    const std::vector<float>& want = source.columns[std::size_t(channel)];
    scale.assign(want.size(), 0.0);
    std::vector<double> have(want.size(), 0.0);
    double peak = 0;
    for (int b = 0; b < source.size; ++b)
      for (int a = 0; a < source.size; ++a) {
        const int i = source.x0 + a, j = source.y0 + b;
        if (i < 0 || j < 0 || i >= g.size.x || j >= g.size.y) continue;
        have[std::size_t(b) * source.size + a] = ball_column(f, source.spacing, source.centre, g, i, j);
        peak = std::max(peak, have[std::size_t(b) * source.size + a]);
      }
    for (std::size_t q = 0; q < want.size(); ++q)
      scale[q] = have[q] > 1e-4 * peak ? want[q] / have[q] : 0.0;
  }
  for_each_row(x, [&](int i0, int i1, int j, int k, std::int64_t row) {
    const Vec3 d = g.voxel_position(i0, j, k) - source.centre;
    if (d.y * d.y + d.z * d.z >= reach * reach) return;  // the row misses the ball
    float* out = x.data() + row;
    for (int i = i0; i < i1; ++i) {
      const double r = norm(g.voxel_position(i, j, k) - source.centre);
      if (r >= reach) continue;
      double value = profile_at(f, r, source.spacing);
      const int a = i - source.x0, b = j - source.y0;
      if (!scale.empty() && a >= 0 && b >= 0 && a < source.size && b < source.size)
        value *= scale[std::size_t(b) * source.size + a];
      out[i - i0] += float(value);
    }
  });
}

}  // namespace neb
