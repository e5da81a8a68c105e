#include "nebula3d/pipeline/reconstruct.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "nebula3d/core/error.h"
#include "nebula3d/core/progress.h"
#include "nebula3d/io/atomic_file.h"
#include "nebula3d/io/image.h"
#include "nebula3d/pipeline/jobs.h"
#include "nebula3d/pipeline/multilevel.h"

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
  // Coarse to fine: every process holds the whole start once, and the coarser
  // levels (each an eighth of the one above in volume, a quarter in images).
  const std::int64_t whole = std::int64_t(s.x + 2) * (s.y + 2) * (s.z + 2);
  const std::int64_t coarse = job.levels > 1 && job.options.iterations > 0
                                  ? whole + (fista_memory_bytes(whole, range, data, constraint) / 4) / 6
                                  : 0;
  // The support masks: one byte a voxel of the brick each, the constraint's
  // and FISTA's.
  const std::uint64_t mask = (job.support_radius > 0 && job.options.inner > 0 ? std::uint64_t(domain) : 0) +
                             (job.options.emission_radius > 0 ? std::uint64_t(domain) : 0);
  return fista_memory_bytes(domain, range, data, constraint) + 4ull * (out + compositing + coarse) + mask;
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
  mix(&job.options.final_inner, sizeof(int));
  mix(&job.support_radius, sizeof(double));
  mix(&job.options.emission_radius, sizeof(double));
  mix(&channel, sizeof(int));
  return h;
}

namespace {

// One level of the coarse-to-fine solve: the problem at one resolution.
// Coarser levels hold whole volumes on every process (they cost 1/8 or less
// of the fine level, so ranks repeat them rather than talk); the finest
// level is the job's own, over this process's brick.
struct Level {
  VolumeGeometry geometry;
  std::vector<View> views;
  std::vector<std::vector<std::shared_ptr<const std::vector<float>>>> channel_images;
  TauField tau;
  std::unique_ptr<LinearOperator> a, bop;
  std::vector<int> constrained;  // indices of the constrained views
  double lipschitz = 0;          // shared by the channels
  Field eigenvector;             // the power iteration's vector, to start the next level's
  double seconds = 0, power_seconds = 0, constraint_seconds = 0;
};

const Comm& local_comm() {
  static const Comm one;  // a single process: every reduction is local
  return one;
}

Level coarser_level(const Level& fine) {
  Level c;
  c.geometry = coarser(fine.geometry);
  for (const View& v : fine.views) c.views.push_back(coarser(v));
  c.tau = coarser_tau(fine.tau, fine.geometry);
  for (const auto& images : fine.channel_images) {
    std::vector<std::pair<const void*, std::shared_ptr<const std::vector<float>>>> done;  // shared buffers once
    auto& out = c.channel_images.emplace_back();
    for (std::size_t k = 0; k < images.size(); ++k) {
      auto it = std::find_if(done.begin(), done.end(), [&](const auto& d) { return d.first == images[k].get(); });
      if (it == done.end()) {
        done.emplace_back(images[k].get(), std::make_shared<const std::vector<float>>(coarser_image(
                                               *images[k], fine.views[k].width, fine.views[k].height)));
        it = done.end() - 1;
      }
      out.push_back(it->second);
    }
  }
  return c;
}

// The Earth-view constraint Bx = c of a level for one channel: c is the
// constrained views' images in order (empty without a constraint operator).
EqualityConstraint level_constraint(const Level& l, int ch, double support_radius) {
  EqualityConstraint con;
  con.support_radius = support_radius;
  if (l.bop) {
    con.op = l.bop.get();
    for (int k : l.constrained)
      con.data.insert(con.data.end(), l.channel_images[ch][k]->begin(), l.channel_images[ch][k]->end());
  }
  return con;
}

void make_operators(Level& l, const Comm& comm, int inner, Backend backend) {
  l.a = make_operator(l.geometry, l.views, backend, comm);
  std::vector<View> constrained;
  for (std::size_t k = 0; k < l.views.size(); ++k)
    if (l.views[k].constraint) {
      constrained.push_back(l.views[k]);
      l.constrained.push_back(int(k));
    }
  if (!constrained.empty() && inner > 0) l.bop = make_operator(l.geometry, constrained, backend, comm);
}

}  // namespace

BrickResult run_reconstruction(const ReconstructJob& job, const Comm& comm) {
  using clock = std::chrono::steady_clock;
  const std::uint64_t need = job_memory_bytes(job, comm), have = available_memory_bytes();
  const bool talk = !job.quiet && comm.rank() == 0;
  const int n_levels = job.options.iterations > 0 ? std::max(1, job.levels) : 1;
  const int coarse_its = std::max(0, job.coarse_iterations);
  Progress progress("reconstruct", std::max(1, job.options.iterations + (n_levels - 1) * coarse_its), !talk);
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
  // levels[0] is the finest (the job's), levels.back() the coarsest.
  std::vector<Level> levels(1);
  levels[0].geometry = job.geometry;
  levels[0].views = job.views;
  levels[0].channel_images = job.channel_images;
  levels[0].tau = job.tau;
  levels[0].lipschitz = job.options.lipschitz;
  make_operators(levels[0], comm, job.options.inner, job.backend);
  for (int l = 1; l < n_levels; ++l) {
    levels.push_back(coarser_level(levels.back()));
    make_operators(levels.back(), local_comm(), job.options.inner, job.backend);
  }
  if (n_levels > 1)
    progress.message(fmt::format("coarse to fine: {} iterations at each of {}, then {} at {}³", coarse_its,
                                 [&] {
                                   std::string t;
                                   for (int l = n_levels - 1; l >= 1; --l)
                                     t += fmt::format("{}{}³", l == n_levels - 1 ? "" : ", ", levels[l].geometry.size.x);
                                   return t;
                                 }(),
                                 job.options.iterations, job.geometry.size.x));

  // The coarsest level's power iteration would start from a random vector
  // (about 20 projection pairs); on a grid half as fine the same costs 1/8,
  // and its eigenvector, prolonged, ends the coarsest level's in one or two
  // quotients, as each finer level's is ended (at 64³: 3.0 s → 0.7 s on M27).
  Field probe_vector;
  double probe_lambda = 0;
  if ((n_levels > 1 || job.probe_power) && job.options.iterations > 0 && job.options.lipschitz <= 0 &&
      possible_levels(levels.back().geometry, levels.back().views, 2, 16) == 2) {
    const auto t_probe = clock::now();
    Level probe = coarser_level(levels.back());
    make_operators(probe, local_comm(), 0, job.backend);
    probe_vector = probe.a->make_domain();
    probe_lambda = largest_eigenvalue(*probe.a, job.options.power_iterations, 1e-4, 0.003, &probe_vector);
    levels.back().power_seconds += std::chrono::duration<double>(clock::now() - t_probe).count();
  }

  BrickResult out;
  out.geometry = job.geometry;
  out.box = brick;
  out.channels = int(job.channel_images.size());
  out.data.assign(std::size_t(brick.count()) * out.channels, 0.0f);
  nlohmann::json log = nlohmann::json::array();
  const auto start = clock::now();
  double start_seconds = 0;  // the start volumes (e.g. the symmetric inversion), all channels
  for (int ch = 0; ch < out.channels; ++ch) {
    const std::string label = out.channels > 1 ? fmt::format("channel {}/{}: ", ch + 1, out.channels) : "";
    FistaOptions fine_options = job.options;
    fine_options.problem_id = problem_fingerprint(job, ch);
    if (!fine_options.checkpoint.empty())
      fine_options.checkpoint = checkpoint_path(fine_options.checkpoint, ch, out.channels, comm);
    // A checkpoint to resume from makes the coarse levels moot.
    const bool resuming = fine_options.resume && !fine_options.checkpoint.empty() &&
                          std::filesystem::exists(fine_options.checkpoint);
    const int first = resuming ? 0 : n_levels - 1;

    // The start at every level: the job's (e.g. the symmetric inversion) on
    // this process's brick, restricted (whole) to the coarser grids; or zero.
    // Each level then starts from its own start plus the coarser level's
    // correction, s_l + P(x_{l+1} − s_{l+1}): the coarse solves supply what
    // converges slowly at the fine level's cost (the low frequencies), and
    // the fine start keeps its detail (a coarse solution prolonged alone is
    // blurred by the grid).
    std::vector<Field> starts(std::size_t(first) + 1);
    const auto t_start = clock::now();
    const Level& top = levels[first];
    Field x = top.a->make_domain();
    if (job.initial) {
      starts[0] = levels[0].a->make_domain();
      job.initial(ch, starts[0]);
      starts[0].zero_halo();
      if (first > 0) {
        // The coarse grids need the whole start: one process's brick is it,
        // a rank of an MPI run makes its own.
        Field whole;
        if (comm.distributed()) {
          whole = Field(job.geometry, Box3::whole(job.geometry));
          job.initial(ch, whole);
        }
        for (int l = 1; l <= first; ++l) {
          starts[std::size_t(l)] = Field(levels[l].geometry, Box3::whole(levels[l].geometry));
          const Field& finer = l > 1 ? starts[std::size_t(l) - 1] : comm.distributed() ? whole : starts[0];
          restrict_field(finer, starts[std::size_t(l)]);
        }
      }
      x = starts[std::size_t(first)];
      start_seconds += std::chrono::duration<double>(clock::now() - t_start).count();
      x.zero_halo();
      if (top.bop) {
        // How far the start is from the Earth view, before any iteration
        // (the constraint with no steps only measures ‖Bx − c‖/‖c‖).
        const EqualityConstraint con = level_constraint(top, ch, job.support_radius);
        Field work = top.a->make_domain();
        const double residual = enforce_constraint(con, x, work, 0, 0);
        nlohmann::json entry = {{"channel", ch}, {"iteration", 0}, {"constraint_residual", residual}, {"start", "abel"}};
        if (job.options.iterations == 0) {
          // The preview (no FISTA iteration) is held to the Earth view by the
          // constraint's steps of a last iteration (inner + final_inner), as
          // every run's result is: the asymmetric rest of the photograph goes
          // along the lines of sight, weighted by the inversion, so the novel
          // views barely change while the Earth view becomes the photograph
          // (M27 at 128³: Earth-view error 0.188 → 0.017 for 0.55 s; the
          // symmetric phantoms' errors fall too, docs/validation.md). A FISTA
          // run starts from the inversion itself: holding that start gained
          // nothing after the first iteration and brought back a line through
          // Abell 39's central star.
          const auto t_hold = clock::now();
          const double held =
              enforce_constraint(con, x, work, job.options.inner + job.options.final_inner, job.options.cg_steps);
          levels[0].constraint_seconds += std::chrono::duration<double>(clock::now() - t_hold).count();
          progress.message(fmt::format("{}the symmetric inversion, |Bx-c|/|c| = {:.3g}; held to the Earth view: {:.3g}",
                                       label, residual, held));
          entry["inversion_residual"] = residual;
          entry["constraint_residual"] = held;
        } else {
          progress.message(fmt::format("{}start: the symmetric inversion, |Bx-c|/|c| = {:.3g}", label, residual));
        }
        log.push_back(entry);
      }
    }
    int done = 0;  // iterations of this channel so far, over all levels
    for (int l = first; l >= 0 && job.options.iterations > 0; --l) {
      Level& lv = levels[l];
      const auto t_level = clock::now();
      ImageStack b;
      b.offsets.push_back(0);
      for (std::size_t k = 0; k < lv.views.size(); ++k) {
        b.images.push_back(lv.channel_images[ch][k]);
        b.offsets.push_back(b.offsets.back() + lv.views[k].pixel_count());
      }
      const EqualityConstraint con = level_constraint(lv, ch, job.support_radius);
      FistaOptions o = l == 0 ? fine_options : job.options;
      if (l > 0) {
        o.iterations = coarse_its;
        o.final_inner = 0;
        o.checkpoint.clear();
        o.resume = false;
      }
      o.lipschitz = lv.lipschitz;
      o.evaluate_last = false;
      // The power iteration starts from the coarser level's eigenvector.
      const Field* coarser_vector = l + 1 < n_levels ? &levels[l + 1].eigenvector : &probe_vector;
      if (lv.lipschitz <= 0 && coarser_vector->storage_size() > 0) {
        lv.eigenvector = lv.a->make_domain();
        prolong_field(*coarser_vector, lv.eigenvector);
      }
      o.eigenvector = n_levels > 1 || probe_lambda > 0 ? &lv.eigenvector : nullptr;
      // λmax(AᵀA) halves with each finer level (a smooth vector's ‖Ax‖² gains
      // 4× the pixels, its ‖x‖² 8× the voxels).
      if (l + 1 < n_levels && levels[l + 1].lipschitz > 0)
        o.expected_eigenvalue = levels[l + 1].lipschitz / (2 * job.options.lipschitz_margin) / 2;
      else if (l + 1 == n_levels && probe_lambda > 0)
        o.expected_eigenvalue = probe_lambda / 2;
      o.warm_start = x.storage_size() > 0 && (job.initial || l < first);
      const std::string where = n_levels > 1 ? fmt::format("{}³: ", lv.geometry.size.x) : "";
      o.on_message = [&](const std::string& s) { progress.message(label + where + s); };
      o.on_iteration = [&](const IterationRecord& r, const Field&) {
        std::string status = std::isfinite(r.objective)
                                 ? fmt::format("{}{}F={:.5g} data={:.5g} dx={:.3g}", label, where, r.objective,
                                               r.data_term, r.relative_change)
                                 : fmt::format("{}{}dx={:.3g}", label, where, r.relative_change);
        if (r.constraint_residual >= 0) status += fmt::format(" |Bx-c|/|c|={:.3g}", r.constraint_residual);
        progress.update(done + r.iteration, status);
        log.push_back({{"channel", ch},
                       {"level_size", lv.geometry.size.x},
                       {"iteration", r.iteration},
                       {"objective", r.objective},
                       {"data_term", r.data_term},
                       {"penalty", r.penalty},
                       {"relative_change", r.relative_change},
                       {"constraint_residual", r.constraint_residual},
                       {"restarted", r.restarted},
                       {"seconds", r.seconds}});
      };
      if (o.iterations > 0) {
        const FistaResult r = fista(*lv.a, b, lv.tau, lv.bop ? &con : nullptr, x, o);
        lv.lipschitz = r.lipschitz;
        lv.power_seconds += r.power_seconds;
        lv.constraint_seconds += r.constraint_seconds;
      }
      done += o.iterations;
      if (l > 0) {
        // Warm start of the next finer level (the finest: this process's
        // brick): its own start plus this level's correction, or this
        // level's solution alone when there is no start.
        Field finer = l == 1 ? levels[0].a->make_domain() : Field(levels[l - 1].geometry, Box3::whole(levels[l - 1].geometry));
        if (job.initial) {
          const Field& s_here = starts[std::size_t(l)];
          for (std::size_t i = 0; i < x.storage_size(); ++i) x.data()[i] -= s_here.data()[i];
          prolong_field(x, finer);
          const Field& s_finer = starts[std::size_t(l) - 1];
          for (std::size_t i = 0; i < finer.storage_size(); ++i)
            finer.data()[i] = std::max(0.0f, finer.data()[i] + s_finer.data()[i]);
          finer.zero_halo();
        } else {
          prolong_field(x, finer);
        }
        x = std::move(finer);
      }
      lv.seconds += std::chrono::duration<double>(clock::now() - t_level).count();
    }
    progress.finish();
    if (x.storage_size() == 0) x = levels[0].a->make_domain();
    const std::vector<float> dense = x.to_dense();
    for (std::size_t i = 0; i < dense.size(); ++i) out.data[i * out.channels + ch] = dense[i];
  }
  out.solver_seconds = std::chrono::duration<double>(clock::now() - start).count();
  for (std::size_t l = 0; l < levels.size(); ++l) {
    out.times += levels[l].a->times();
    if (levels[l].bop) out.times += levels[l].bop->times();
  }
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
  if (n_levels > 1) {
    std::string t;
    for (std::size_t l = levels.size(); l-- > 0;)
      t += fmt::format("{}{}³ {:.2f} s", l + 1 == levels.size() ? "" : ", ", levels[l].geometry.size.x, levels[l].seconds);
    progress.message("levels (all channels, power iterations included): " + t);
  }
  progress.message(fmt::format("phases ({}): projection {:.2f} s, compositing gather {:.2f} s, compositing spread "
                               "{:.2f} s, back projection {:.2f} s, vector ops and rest {:.2f} s; {:.1f} MiB moved; "
                               "{:.1f} MiB per volume array per rank",
                               comm.distributed() ? fmt::format("mean of {} ranks", comm.size()) : "one process",
                               t[0], t[1], t[2], t[3], vector_ops, t[5] / 1048576.0, brick_bytes / 1048576.0));
  if (!job.log_json.empty() && comm.rank() == 0) {
    nlohmann::json doc = job.log_extra.is_object() ? job.log_extra : nlohmann::json::object();
    doc["iterations"] = log;
    doc["timers"] = timers;
    nlohmann::json lv = nlohmann::json::array();
    for (std::size_t l = levels.size(); l-- > 0;)
      lv.push_back({{"size", levels[l].geometry.size.x},
                    {"iterations", l == 0 ? job.options.iterations : coarse_its},
                    {"lipschitz", levels[l].lipschitz},
                    {"seconds_all_channels", levels[l].seconds},
                    {"power_iteration_s", levels[l].power_seconds},
                    {"constraint_s", levels[l].constraint_seconds}});
    doc["levels"] = lv;
    doc["start_s"] = start_seconds;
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
