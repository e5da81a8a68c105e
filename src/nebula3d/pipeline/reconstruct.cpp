#include "nebula3d/pipeline/reconstruct.h"

#include <cstdio>
#include <fstream>
#include <sstream>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "nebula3d/core/error.h"
#include "nebula3d/core/progress.h"
#include "nebula3d/io/atomic_file.h"

namespace neb {

std::uint64_t available_memory_bytes() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  std::uint64_t kb = 0;
  std::string unit;
  while (in >> key >> kb >> unit)
    if (key == "MemAvailable:") return kb * 1024;
  return ~0ull;
}

std::uint64_t job_memory_bytes(const ReconstructJob& job) {
  const auto& s = job.geometry.size;
  const std::int64_t domain = std::int64_t(s.x + 2) * (s.y + 2) * (s.z + 2);
  std::int64_t range = 0, constraint = 0;
  for (const View& v : job.views) {
    range += v.pixel_count();
    if (v.constraint) constraint += v.pixel_count();
  }
  // Distinct data buffers, all channels.
  std::int64_t data = 0;
  for (const auto& ch : job.channel_images) {
    std::vector<const void*> seen;
    for (const auto& img : ch)
      if (std::find(seen.begin(), seen.end(), img.get()) == seen.end()) {
        seen.push_back(img.get());
        data += std::int64_t(img->size());
      }
  }
  // + the output volume of all channels.
  const std::int64_t out = job.geometry.voxel_count() * std::int64_t(job.channel_images.size());
  return fista_memory_bytes(domain, range, data, constraint) + 4ull * out;
}

std::uint64_t problem_fingerprint(const ReconstructJob& job, int channel) {
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&](const void* p, std::size_t n) {
    const auto* b = static_cast<const unsigned char*>(p);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  };
  mix(&job.geometry.size, sizeof job.geometry.size);
  mix(&job.geometry.voxel_size, sizeof(double));
  for (const View& v : job.views) {
    mix(&v.direction, sizeof(Vec3));
    mix(&v.up, sizeof(Vec3));
    mix(&v.offset, sizeof(Vec3));
    mix(&v.pixel_size, sizeof(double));
    mix(&v.width, sizeof(int));
    mix(&v.height, sizeof(int));
    mix(&v.constraint, sizeof(bool));
  }
  for (const auto& img : job.channel_images[channel]) mix(img->data(), img->size() * sizeof(float));
  const std::string t = job.tau.describe();
  mix(t.data(), t.size());
  mix(&job.options.inner, sizeof(int));
  mix(&job.options.cg_steps, sizeof(int));
  mix(&channel, sizeof(int));
  return h;
}

Volume run_reconstruction(const ReconstructJob& job) {
  const std::uint64_t need = job_memory_bytes(job), have = available_memory_bytes();
  Progress progress("reconstruct", job.options.iterations, job.quiet);
  progress.message(fmt::format("volume {}x{}x{}, {} views, {} channel(s), {}; estimated memory {:.1f} MiB (available {:.1f} MiB)",
                               job.geometry.size.x, job.geometry.size.y, job.geometry.size.z, job.views.size(),
                               job.channel_images.size(), job.tau.describe(), need / 1048576.0, have / 1048576.0));
  require(need < have, fmt::format("not enough memory: the reconstruction needs about {:.0f} MiB but only {:.0f} MiB "
                                   "are available (use a smaller --size or fewer --views)",
                                   need / 1048576.0, have / 1048576.0));
  const Box3 whole = Box3::whole(job.geometry);
  ProjectionOperator a(Projector(job.geometry, whole, job.views));
  std::vector<View> constrained;
  std::vector<int> constrained_index;
  for (std::size_t k = 0; k < job.views.size(); ++k)
    if (job.views[k].constraint) {
      constrained.push_back(job.views[k]);
      constrained_index.push_back(int(k));
    }
  std::unique_ptr<ProjectionOperator> bop;
  if (!constrained.empty() && job.options.inner > 0)
    bop = std::make_unique<ProjectionOperator>(Projector(job.geometry, whole, constrained));

  Volume out;
  out.geometry = job.geometry;
  out.channels = int(job.channel_images.size());
  nlohmann::json log = nlohmann::json::array();
  for (int ch = 0; ch < out.channels; ++ch) {
    ImageStack b;
    b.offsets.push_back(0);
    for (std::size_t k = 0; k < job.views.size(); ++k) {
      b.images.push_back(job.channel_images[ch][k]);
      b.offsets.push_back(b.offsets.back() + job.views[k].pixel_count());
    }
    EqualityConstraint con;
    if (bop) {
      con.op = bop.get();
      for (int k : constrained_index) con.data.insert(con.data.end(), b.images[k]->begin(), b.images[k]->end());
    }
    FistaOptions o = job.options;
    o.problem_id = problem_fingerprint(job, ch);
    if (!o.checkpoint.empty() && out.channels > 1) o.checkpoint += ".c" + std::to_string(ch);
    const std::string label = out.channels > 1 ? fmt::format("channel {}/{}: ", ch + 1, out.channels) : "";
    o.on_message = [&](const std::string& s) { progress.message(label + s); };
    o.on_iteration = [&](const IterationRecord& r, const Field&) {
      std::string status = fmt::format("{}F={:.5g} data={:.5g} dx={:.3g}", label, r.objective, r.data_term,
                                       r.relative_change);
      if (r.constraint_residual >= 0) status += fmt::format(" |Bx-c|/|c|={:.3g}", r.constraint_residual);
      progress.update(r.iteration, status);
      log.push_back({{"channel", ch},
                     {"iteration", r.iteration},
                     {"objective", r.objective},
                     {"data_term", r.data_term},
                     {"penalty", r.penalty},
                     {"relative_change", r.relative_change},
                     {"constraint_residual", r.constraint_residual},
                     {"restarted", r.restarted},
                     {"seconds", r.seconds}});
    };
    Field x;
    const FistaResult res = fista(a, b, job.tau, bop ? &con : nullptr, x, o);
    progress.finish();
    out.set_channel(ch, x.to_dense());
    (void)res;
  }
  if (!job.log_json.empty()) {
    const std::string text = nlohmann::json{{"iterations", log}}.dump(1) + "\n";
    write_file_atomically(job.log_json, text.data(), text.size());
  }
  return out;
}

}  // namespace neb
