#include "nebula3d/schedule/ensemble.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include <fmt/core.h>

#include "nebula3d/core/error.h"
#include "nebula3d/core/image.h"
#include "nebula3d/schedule/jobs.h"

namespace neb {

namespace {

// Uniform [0, 1) and standard normal draws that are the same on every
// platform (std::normal_distribution is not specified bit for bit).
struct Draws {
  explicit Draws(std::uint64_t seed) : engine(seed) {}
  double uniform() { return double(engine() >> 11) * 0x1p-53; }
  double normal() {
    const double u = 1.0 - uniform(), v = uniform();
    return std::sqrt(-2.0 * std::log(u)) * std::cos(2.0 * 3.14159265358979323846 * v);
  }
  std::mt19937_64 engine;
};

std::string key_of(const BrickResult& r, const std::string& name) {
  for (const auto& [k, v] : r.keys)
    if (k == name) return v;
  return "";
}

}  // namespace

ReconstructionOptions ensemble_member(const ReconstructionOptions& o, int i, const BrickResult& first) {
  ReconstructionOptions m = o;
  if (i == 0) return m;
  Draws d(o.seed * 0x9E3779B97F4A7C15ull + std::uint64_t(i));
  m.seed = o.seed + std::uint64_t(i) * 1000003ull;
  const bool axial = o.symmetry != "spherical";
  const double jitter = o.jitter >= 0 ? o.jitter : axial ? 4.0 : 0.0;
  m.jitter = jitter > 0 ? jitter * (0.5 + d.uniform()) : d.uniform();
  if (axial) {
    const double angle = std::atof(key_of(first, "nebula3d_axis_angle").c_str());
    m.axis_angle = fmt::format("{:.4f}", angle + 2.0 * d.normal());
  }
  if (o.tau == "auto" || o.tau == "r*auto") m.tau_scale = o.tau_scale * std::exp(0.25 * d.normal());
  m.depth_tilt = 1.5 * d.normal();
  m.constraint_power = d.uniform() < 0.5 ? 1 : 2;
  // Member 0's framing and N, so that the volumes share their grid.
  const std::string box = key_of(first, "nebula3d_input_box");
  if (!box.empty()) {
    int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
    require(std::sscanf(box.c_str(), "%d %d %d %d", &x0, &y0, &x1, &y1) == 4, "malformed input box '" + box + "'");
    m.crop = fmt::format("{},{},{},{}", x0, y0, x1, y1);
    m.centre.clear();
  }
  m.size = std::to_string(first.geometry.size.x);
  // Each member its own checkpoints (a signal stops the member in progress).
  if (!o.checkpoint.empty()) m.checkpoint = o.checkpoint + ".m" + std::to_string(i);
  if (!o.out.empty()) m.out = o.out + ".m" + std::to_string(i);
  m.log_json.clear();
  m.save_views.clear();
  return m;
}

EnsembleOutput reconstruct_ensemble(const ReconstructionOptions& o, const Comm& comm, const PhotoInMemory& photo) {
  const int k = o.ensemble;
  require(k >= 1 && k <= 1000, "--ensemble must be between 1 and 1000");
  require(o.views_file.empty(), "--ensemble needs an IMAGE (a views file fixes its views)");
  const bool talk = !o.quiet && comm.rank() == 0;
  EnsembleOutput out;
  out.varied = o.symmetry != "spherical" ? "seed,jitter,axis_angle,depth,placement" : "seed,jitter,depth,placement";
  if (o.tau == "auto" || o.tau == "r*auto") out.varied += ",tau_scale";
  std::vector<float> lmean, lm2;  // Welford's running mean and sum of squares, per voxel
  for (int i = 0; i < k; ++i) {
    const ReconstructionOptions m = ensemble_member(o, i, out.mean.part);
    if (talk) std::fprintf(stderr, "ensemble member %d/%d\n", i + 1, k);
    ReconstructionOutput r = reconstruct(m, comm, photo);
    const BrickResult& p = r.part;
    // Its checkpoints are spent (a later --resume runs a finished member
    // again: the same volume, deterministically).
    if (i > 0) remove_checkpoints(checkpoint_base(m), p.channels, comm);
    const std::size_t n = std::size_t(p.box.count());
    if (i == 0) {
      out.mean = std::move(r);
      lmean.assign(n, 0.0f);
      lm2.assign(n, 0.0f);
    } else {
      require(p.data.size() == out.mean.part.data.size(), "ensemble member " + std::to_string(i) + " has another grid");
      for (std::size_t q = 0; q < p.data.size(); ++q)
        out.mean.part.data[q] += (p.data[q] - out.mean.part.data[q]) / float(i + 1);
      out.mean.prepare_seconds += r.prepare_seconds;
      out.mean.part.solver_seconds += p.solver_seconds;
    }
    const BrickResult& src = i == 0 ? out.mean.part : p;
    for (std::size_t q = 0; q < n; ++q) {
      const double y = luminance_of(src.data.data() + q * std::size_t(src.channels), src.channels);
      const double delta = y - lmean[q];
      lmean[q] += float(delta / (i + 1));
      lm2[q] += float(delta * (y - lmean[q]));
    }
  }
  BrickResult& mean = out.mean.part;
  mean.keys.emplace_back("nebula3d_ensemble", std::to_string(k));
  mean.keys.emplace_back("nebula3d_ensemble_varied", out.varied);
  out.std.geometry = mean.geometry;
  out.std.box = mean.box;
  out.std.channels = 1;
  out.std.data.resize(lm2.size());
  for (std::size_t q = 0; q < lm2.size(); ++q) out.std.data[q] = k > 1 ? std::sqrt(std::max(0.0f, lm2[q]) / float(k - 1)) : 0.0f;
  out.std.keys = mean.keys;
  out.std.keys.emplace_back("nebula3d_ensemble_std", "luminance");
  return out;
}

}  // namespace neb
