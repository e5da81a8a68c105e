#include "nebula3d/pipeline/reconstruct.h"

#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "nebula3d/core/error.h"
#include "nebula3d/core/progress.h"
#include "nebula3d/io/atomic_file.h"
#include "nebula3d/io/image.h"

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

Volume BrickResult::to_volume() const {
  require(box.count() == geometry.voxel_count(), "the volume is distributed over several processes");
  Volume v;
  v.geometry = geometry;
  v.channels = channels;
  v.data = data;
  v.keys = keys;
  return v;
}

std::uint64_t job_memory_bytes(const ReconstructJob& job, const Comm& comm) {
  const auto& s = job.geometry.size;
  const Box3 brick = brick_of(job.geometry, comm.rank(), comm.size());
  const std::int64_t domain = std::int64_t(s.x + 2) * (s.y + 2) * (brick.extent().z + 2);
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
  // + this process's part of the output, all channels, and the compositing
  // buffers of a distributed run (one partial stack and one chunk).
  const std::int64_t out = brick.count() * std::int64_t(job.channel_images.size());
  const std::int64_t compositing = comm.distributed() ? range + range / comm.size() + 1 : 0;
  return fista_memory_bytes(domain, range, data, constraint) + 4ull * (out + compositing);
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

BrickResult run_reconstruction(const ReconstructJob& job, const Comm& comm) {
  using clock = std::chrono::steady_clock;
  const std::uint64_t need = job_memory_bytes(job, comm), have = available_memory_bytes();
  const bool talk = !job.quiet && comm.rank() == 0;
  Progress progress("reconstruct", std::max(1, job.options.iterations), !talk);
  const Box3 brick = brick_of(job.geometry, comm.rank(), comm.size());
  progress.message(fmt::format("volume {}x{}x{}, {} views, {} channel(s), {}; estimated memory {:.1f} MiB{} "
                               "(available {:.1f} MiB)",
                               job.geometry.size.x, job.geometry.size.y, job.geometry.size.z, job.views.size(),
                               job.channel_images.size(), job.tau.describe(), need / 1048576.0,
                               comm.distributed() ? fmt::format(" per rank, {} ranks of z-slabs", comm.size()) : "",
                               have / 1048576.0));
  require(need < have, fmt::format("not enough memory: the reconstruction needs about {:.0f} MiB but only {:.0f} MiB "
                                   "are available (use a smaller --size or fewer --views)",
                                   need / 1048576.0, have / 1048576.0));
  DistributedOperator a(job.geometry, job.views, comm);
  std::vector<View> constrained;
  std::vector<int> constrained_index;
  for (std::size_t k = 0; k < job.views.size(); ++k)
    if (job.views[k].constraint) {
      constrained.push_back(job.views[k]);
      constrained_index.push_back(int(k));
    }
  std::unique_ptr<DistributedOperator> bop;
  if (!constrained.empty() && job.options.inner > 0)
    bop = std::make_unique<DistributedOperator>(job.geometry, constrained, comm);

  BrickResult out;
  out.geometry = job.geometry;
  out.box = brick;
  out.channels = int(job.channel_images.size());
  out.data.assign(std::size_t(brick.count()) * out.channels, 0.0f);
  nlohmann::json log = nlohmann::json::array();
  const auto start = clock::now();
  // The channels share the operator A, so the power iteration for its
  // Lipschitz constant runs once, for the first channel.
  double lipschitz = job.options.lipschitz;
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
    o.lipschitz = lipschitz;
    o.problem_id = problem_fingerprint(job, ch);
    if (!o.checkpoint.empty() && out.channels > 1) o.checkpoint += ".c" + std::to_string(ch);
    if (!o.checkpoint.empty() && comm.distributed()) o.checkpoint += ".rank" + std::to_string(comm.rank());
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
    if (job.initial) {
      x = a.make_domain();
      job.initial(ch, x);
      x.zero_halo();
      o.warm_start = true;
      if (bop) {
        // How far the start is from the Earth view, before any iteration.
        std::vector<float> bx(std::size_t(bop->range_size()));
        bop->apply(x, bx.data());
        double num = 0, den = 0;
        for (std::size_t i = 0; i < bx.size(); ++i) {
          num += double(bx[i] - con.data[i]) * (bx[i] - con.data[i]);
          den += double(con.data[i]) * con.data[i];
        }
        const double residual = den > 0 ? std::sqrt(num / den) : 0.0;
        progress.message(fmt::format("{}start: the symmetric inversion, |Bx-c|/|c| = {:.3g}", label, residual));
        log.push_back({{"channel", ch}, {"iteration", 0}, {"constraint_residual", residual}, {"start", "abel"}});
      }
    }
    if (o.iterations > 0) lipschitz = fista(a, b, job.tau, bop ? &con : nullptr, x, o).lipschitz;
    progress.finish();
    if (x.storage_size() == 0) x = a.make_domain();
    const std::vector<float> dense = x.to_dense();
    for (std::size_t i = 0; i < dense.size(); ++i) out.data[i * out.channels + ch] = dense[i];
  }
  out.solver_seconds = std::chrono::duration<double>(clock::now() - start).count();
  out.times = a.times();
  if (bop) out.times += bop->times();
  // Phase timers (paper Fig. 15): the mean over ranks, and the bytes moved by all.
  double t[6] = {out.times.projection, out.times.gather, out.times.spread, out.times.backprojection,
                 out.solver_seconds, out.times.bytes_moved};
  comm.sum_in_place(t, 6);
  for (int i = 0; i < 5; ++i) t[i] /= comm.size();
  const double vector_ops = std::max(0.0, t[4] - t[0] - t[1] - t[2] - t[3]);
  const std::uint64_t brick_bytes = 4ull * std::uint64_t(Field(job.geometry, brick).storage_size());
  const nlohmann::json timers = {{"ranks", comm.size()},
                                 {"projection_s", t[0]},
                                 {"compositing_gather_s", t[1]},
                                 {"compositing_spread_s", t[2]},
                                 {"back_projection_s", t[3]},
                                 {"vector_ops_and_rest_s", vector_ops},
                                 {"total_s", t[4]},
                                 {"bytes_moved_all_ranks", t[5]},
                                 {"volume_bytes_per_rank", brick_bytes}};
  progress.message(fmt::format("phases ({}): projection {:.2f} s, compositing gather {:.2f} s, compositing spread "
                               "{:.2f} s, back projection {:.2f} s, vector ops and rest {:.2f} s; {:.1f} MiB moved; "
                               "{:.1f} MiB per volume array per rank",
                               comm.distributed() ? fmt::format("mean of {} ranks", comm.size()) : "one process",
                               t[0], t[1], t[2], t[3], vector_ops, t[5] / 1048576.0, brick_bytes / 1048576.0));
  if (!job.log_json.empty() && comm.rank() == 0) {
    nlohmann::json doc = job.log_extra.is_object() ? job.log_extra : nlohmann::json::object();
    doc["iterations"] = log;
    doc["timers"] = timers;
    const std::string text = doc.dump(1) + "\n";
    write_file_atomically(job.log_json, text.data(), text.size());
  }
  return out;
}

void write_bricks(const std::string& path, const BrickResult& part, const Comm& comm, const VolumeWriteOptions& options) {
  if (!comm.distributed()) return write_volume(path, part.to_volume(), options);
  require(lower_extension(path) == ".nrrd", "an MPI run writes NRRD volumes (convert afterwards): '" + path + "'");
  // Rank 0 writes the header and streams each rank's slab in z order; a slab
  // is contiguous in the file because z is the slowest axis.
  if (comm.rank() != 0) {
    comm.send(part.data.data(), part.data.size(), 0);
    comm.barrier();
    return;
  }
  Volume header;
  header.geometry = part.geometry;
  header.channels = part.channels;
  header.keys = part.keys;
  write_atomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    require(bool(out), "cannot write '" + path + "'");
    const std::string head = nrrd_header(header);
    out.write(head.data(), std::streamsize(head.size()));
    out.write(reinterpret_cast<const char*>(part.data.data()), std::streamsize(part.data.size() * sizeof(float)));
    std::vector<float> buf;
    for (int r = 1; r < comm.size(); ++r) {
      const Box3 b = brick_of(part.geometry, r, comm.size());
      buf.resize(std::size_t(b.count()) * part.channels);
      comm.receive(buf.data(), buf.size(), r);
      out.write(reinterpret_cast<const char*>(buf.data()), std::streamsize(buf.size() * sizeof(float)));
    }
    out.close();
    require(bool(out), "cannot write '" + path + "' (disk full?)");
  });
  comm.barrier();
}

}  // namespace neb
