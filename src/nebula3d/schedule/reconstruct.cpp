#include "nebula3d/schedule/reconstruct.h"
#include "nebula3d/symmetry/abel.h"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <fstream>
#include <numeric>
#include <sstream>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "nebula3d/core/error.h"
#include "nebula3d/core/memory.h"
#include "nebula3d/core/progress.h"
#include "nebula3d/io/atomic_file.h"
#include "nebula3d/io/image.h"
#include "nebula3d/photo/compare.h"
#include "nebula3d/photo/photo_metrics.h"
#include "nebula3d/projectors/projector.h"
#include "nebula3d/render/render.h"
#include "nebula3d/schedule/jobs.h"
#include "nebula3d/schedule/multilevel.h"

namespace neb {

Volume BrickResult::to_volume() && {
  require(box.count() == geometry.voxel_count(), "the volume is distributed over several processes");
  Volume v;
  v.geometry = geometry;
  v.channels = channels;
  v.data = std::move(data);
  v.keys = keys;
  return v;
}

bool has_hold_level(const ReconstructJob& job) {
  return job.solve_size > 0 && job.solve_size < job.geometry.size.x && job.options.iterations > 0;
}

VolumeGeometry solve_geometry(const ReconstructJob& job) {
  return has_hold_level(job) ? scaled(job.geometry, job.solve_size) : job.geometry;
}

std::vector<View> solve_views(const ReconstructJob& job) {
  if (!has_hold_level(job)) return job.views;
  const VolumeGeometry c = solve_geometry(job);
  std::vector<View> out;
  for (const View& v : job.views) out.push_back(scaled(v, job.geometry, c));
  return out;
}

std::uint64_t job_memory_bytes(const ReconstructJob& job, const Comm& comm) {
  const auto& s = job.geometry.size;
  const Box3 brick = brick_of(job.geometry, comm.rank(), comm.size());
  const std::int64_t domain = std::int64_t(s.x + 2) * (s.y + 2) * (brick.extent().z + 2);
  // Distinct data buffers, all channels, at the job's grid.
  std::int64_t data = 0;
  for (const auto& ch : job.channel_images) {
    std::vector<const void*> seen;
    for (const auto& img : ch)
      if (std::find(seen.begin(), seen.end(), img.get()) == seen.end()) {
        seen.push_back(img.get());
        data += std::int64_t(img->size());
      }
  }
  // FISTA's grid (the job's, or the solve size's) and its range.
  const VolumeGeometry fg = solve_geometry(job);
  const std::vector<View> fviews = solve_views(job);
  std::int64_t range = 0, constraint = 0;
  for (const View& v : fviews) {
    range += v.pixel_count();
    if (v.constraint) constraint += v.pixel_count();
  }
  const bool hold = has_hold_level(job);
  const double pixels = double(fg.size.x) / job.geometry.size.x;  // the solve images' side over the job's
  const std::int64_t fista_domain =
      hold ? std::int64_t(fg.size.x + 2) * (fg.size.y + 2) * (fg.size.z + 2) : domain;
  const std::int64_t fista_data = hold ? std::int64_t(data * pixels * pixels) + 1 : data;
  // + this process's part of the output, all channels, and the compositing
  // buffers of a distributed run (one partial stack and one chunk).
  const std::int64_t out = brick.count() * std::int64_t(job.channel_images.size());
  const std::int64_t compositing = comm.distributed() && !hold ? range + range / comm.size() + 1 : 0;
  // Coarse to fine: every process holds the whole start once, and the coarser
  // levels (each an eighth of the one above in volume, a quarter in images).
  const std::int64_t whole = std::int64_t(s.x + 2) * (s.y + 2) * (s.z + 2);
  const std::int64_t coarse = job.levels > 1 && job.options.iterations > 0
                                  ? (hold ? 0 : whole) + (fista_memory_bytes(fista_domain, range, fista_data, constraint) / 4) / 6
                                  : 0;
  // The support masks: one byte a voxel of the brick each, the constraint's
  // and FISTA's.
  const std::uint64_t mask = (job.support_radius > 0 && job.options.inner > 0 ? std::uint64_t(domain) : 0) +
                             (job.options.emission_radius > 0 ? std::uint64_t(fista_domain) : 0);
  // FISTA itself; the preview holds x and one work volume; the hold level x,
  // its start and one work volume (its images are the job's data), plus
  // FISTA's two starts at the solve size.
  const std::uint64_t solve = job.options.iterations == 0
                                  ? 4ull * (2ull * domain + data + 4ull * constraint)
                                  : fista_memory_bytes(fista_domain, range, fista_data, constraint) +
                                        (hold ? 4ull * (3ull * domain + data + 2ull * fista_domain) : 0);
  // An ensemble's accumulators, held while each member runs.
  const std::int64_t ensemble = job.ensemble_members > 1 ? brick.count() * (std::int64_t(job.channel_images.size()) + 2) : 0;
  return solve + 4ull * (out + compositing + coarse + ensemble) + mask;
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
  if (!job.support_outline.empty()) {
    mix(&job.support_outline.axis, sizeof(Vec3));
    mix(&job.support_outline.step, sizeof(double));
    mix(job.support_outline.radius.data(), job.support_outline.radius.size() * sizeof(double));
  }
  if (job.depth_tilt != 0) mix(&job.depth_tilt, sizeof(double));
  if (job.constraint_power != 1) mix(&job.constraint_power, sizeof(int));
  if (job.constraint_fine_sigma != 0) mix(&job.constraint_fine_sigma, sizeof(double));
  mix(&job.options.emission_radius, sizeof(double));
  mix(&channel, sizeof(int));
  return h;
}

namespace {

using clock = std::chrono::steady_clock;
double seconds_since(clock::time_point t) { return std::chrono::duration<double>(clock::now() - t).count(); }

// One level of the coarse-to-fine solve: the problem at one resolution.
// Coarser levels hold whole volumes on every process (they cost 1/8 or less
// of the fine level, so ranks repeat them rather than talk); the finest
// level is the job's own, over this process's brick. The hold level (a
// photograph above its solve size) has only its Earth-view operator.
struct Level {
  VolumeGeometry geometry;
  std::vector<View> views;
  std::vector<std::vector<std::shared_ptr<const std::vector<float>>>> channel_images;
  std::vector<std::shared_ptr<const std::vector<float>>> weights;  // per view; empty: none
  TauField tau;
  std::unique_ptr<LinearOperator> a, bop;
  std::vector<int> constrained;  // indices of the constrained views
  double lipschitz = 0;          // shared by the channels
  Field eigenvector;             // the power iteration's vector, to start the next level's
  double seconds = 0, power_seconds = 0, constraint_seconds = 0;
  int iterations = 0;            // FISTA iterations per channel
  Box3 box;                      // the part this process holds: whole, or the job's brick
  // The constraint's support taper, made by the first channel's projection
  // and shared by the others (EqualityConstraint::taper).
  std::shared_ptr<std::vector<std::uint8_t>> taper = std::make_shared<std::vector<std::uint8_t>>();
  Field domain() const { return Field(geometry, box); }
};

const Comm& local_comm() {
  static const Comm one;  // a single process: every reduction is local
  return one;
}

// The images of `fine` resampled for the views of `c` (shared buffers once).
// With pixel weights, by normalised averaging (Knutsson & Westin 1993): a
// coarse pixel is the mean of its valid fine pixels, W b scaled over W
// scaled, and counts when at least half of it is valid.
void scale_images(const Level& fine, Level& c) {
  if (fine.weights.empty()) {
    for (const auto& images : fine.channel_images) c.channel_images.push_back(scaled_images(images, fine.views, c.views));
    return;
  }
  // Views that share a buffer share its result; a cache per buffer set (the
  // keys are addresses, valid while that set lives).
  using Cache = std::vector<std::pair<const void*, std::shared_ptr<const std::vector<float>>>>;
  auto once = [](Cache& made, const void* key, auto make) {
    for (const auto& [k, v] : made)
      if (k == key) return v;
    made.emplace_back(key, std::make_shared<const std::vector<float>>(make()));
    return made.back().second;
  };
  const auto cover = scaled_images(fine.weights, fine.views, c.views);
  Cache made_weights;
  for (const auto& w : cover)
    c.weights.push_back(once(made_weights, w.get(), [&] {
      std::vector<float> t(w->size());
      for (std::size_t i = 0; i < t.size(); ++i) t[i] = (*w)[i] >= 0.5f ? 1.0f : 0.0f;
      return t;
    }));
  for (const auto& images : fine.channel_images) {
    const auto scaled = scaled_images(images, fine.views, c.views);
    std::vector<std::shared_ptr<const std::vector<float>>> out;
    Cache made;
    for (std::size_t k = 0; k < scaled.size(); ++k)
      out.push_back(once(made, scaled[k].get(), [&] {
        std::vector<float> b(*scaled[k]);
        for (std::size_t i = 0; i < b.size(); ++i) b[i] = (*cover[k])[i] >= 0.5f ? b[i] / (*cover[k])[i] : 0.0f;
        return b;
      }));
    c.channel_images.push_back(std::move(out));
  }
}

Level coarser_level(const Level& fine) {
  Level c;
  c.geometry = coarser(fine.geometry);
  c.box = Box3::whole(c.geometry);
  for (const View& v : fine.views) c.views.push_back(coarser(v));
  c.tau = coarser_tau(fine.tau, fine.geometry);
  scale_images(fine, c);
  return c;
}

// The Earth-view constraint Bx = c of a level for one channel: c is the
// constrained views' images in order (empty without a constraint operator).
EqualityConstraint level_constraint(const Level& l, int ch, const ReconstructJob& job) {
  EqualityConstraint con;
  con.support_radius = job.support_radius;
  con.support_outline = job.support_outline;
  con.depth_tilt = job.depth_tilt;
  con.weight_power = job.constraint_power;
  con.fine_sigma = job.constraint_fine_sigma;
  con.taper = l.taper;
  if (l.bop) {
    con.op = l.bop.get();
    for (int k : l.constrained)
      con.data.insert(con.data.end(), l.channel_images[ch][k]->begin(), l.channel_images[ch][k]->end());
  }
  return con;
}

// W A for the views `ks` of a level with pixel weights; A itself without.
std::unique_ptr<LinearOperator> masked(std::unique_ptr<LinearOperator> a, const Level& l, const std::vector<int>& ks) {
  if (l.weights.empty()) return a;
  std::vector<std::shared_ptr<const std::vector<float>>> w;
  std::vector<std::int64_t> offsets{0};
  for (int k : ks) {
    w.push_back(l.weights[k]);
    offsets.push_back(offsets.back() + l.views[k].pixel_count());
  }
  return std::make_unique<MaskedOperator>(std::move(a), std::move(w), std::move(offsets));
}

void make_operators(Level& l, const Comm& comm, const ReconstructJob& job, bool projector = true) {
  std::vector<int> all(l.views.size());
  std::iota(all.begin(), all.end(), 0);
  if (projector) l.a = masked(make_operator(l.geometry, l.views, job.backend, comm), l, all);
  std::vector<View> constrained;
  for (std::size_t k = 0; k < l.views.size(); ++k)
    if (l.views[k].constraint) {
      constrained.push_back(l.views[k]);
      l.constrained.push_back(int(k));
    }
  if (!constrained.empty() && job.options.inner > 0)
    l.bop = masked(job.exact_earth ? make_constraint_operator(l.geometry, constrained, job.backend, comm)
                                   : make_operator(l.geometry, constrained, job.backend, comm),
                   l, l.constrained);
}

// The levels of a job: FISTA's, finest first (the job's grid over this
// process's brick, or the solve size's whole grid), and the hold level at
// the job's grid when the solve size is below it.
struct Schedule {
  std::vector<Level> levels;
  std::optional<Level> hold;
  int fista_iterations() const {
    int n = 0;
    for (const Level& l : levels) n += l.iterations;
    return n;
  }
};

Schedule make_schedule(const ReconstructJob& job, const Comm& comm) {
  Schedule s;
  const int n_levels = job.options.iterations > 0 ? std::max(1, job.levels) : 1;
  Level fine;
  fine.geometry = job.geometry;
  fine.views = job.views;
  fine.channel_images = job.channel_images;
  fine.weights = job.pixel_weights;
  fine.tau = job.tau;
  fine.lipschitz = job.options.lipschitz;
  fine.iterations = job.options.iterations;
  fine.box = brick_of(job.geometry, comm.rank(), comm.size());
  if (has_hold_level(job)) {
    Level top;
    top.geometry = solve_geometry(job);
    top.box = Box3::whole(top.geometry);
    top.views = solve_views(job);
    top.tau = scaled_tau(job.tau, job.geometry, top.geometry);
    top.lipschitz = job.options.lipschitz;
    top.iterations = job.options.iterations;
    scale_images(fine, top);
    make_operators(top, local_comm(), job);
    make_operators(fine, comm, job, false);
    fine.iterations = 0;
    s.hold = std::move(fine);
    s.levels.push_back(std::move(top));
  } else {
    // The preview (no iteration) needs the Earth view's operator alone.
    make_operators(fine, comm, job, job.options.iterations > 0);
    s.levels.push_back(std::move(fine));
  }
  for (int l = 1; l < n_levels; ++l) {
    s.levels.push_back(coarser_level(s.levels.back()));
    s.levels.back().iterations = std::max(0, job.coarse_iterations);
    make_operators(s.levels.back(), local_comm(), job);
  }
  return s;
}

// The coarsest level's power iteration would start from a random vector
// (about 20 projection pairs); on a grid half as fine the same costs 1/8,
// and its eigenvector, prolonged, ends the coarsest level's in one or two
// quotients, as each finer level's is ended (at 64³: 3.0 s → 0.7 s on M27).
double probe_eigenvector(const ReconstructJob& job, Level& coarsest, Field& vector) {
  if (!(job.levels > 1 || job.probe_power || has_hold_level(job)) || job.options.iterations <= 0 ||
      job.options.lipschitz > 0 || possible_levels(coarsest.geometry, coarsest.views, 2, 16) != 2)
    return 0;
  const auto t = clock::now();
  Level probe = coarser_level(coarsest);
  probe.a = make_operator(probe.geometry, probe.views, job.backend, local_comm());
  vector = probe.a->make_domain();
  const double lambda = largest_eigenvalue(*probe.a, job.options.power_iterations, 1e-4, 0.003, &vector);
  coarsest.power_seconds += seconds_since(t);
  return lambda;
}

// The start of every FISTA level for one channel: the job's (e.g. the
// symmetric inversion) at the finest FISTA level, restricted (whole) to the
// coarser grids; starts[l] for l ≤ first. Empty without a start.
std::vector<Field> level_starts(const ReconstructJob& job, const Schedule& s, int ch, int first, const Comm& comm) {
  std::vector<Field> starts;
  if (!job.initial) return starts;
  starts.resize(std::size_t(first) + 1);
  starts[0] = s.levels[0].domain();
  job.initial(ch, starts[0]);
  starts[0].zero_halo();
  if (first == 0) return starts;
  // The coarse grids need the whole start: one process's brick is it (or the
  // solve level is whole), a rank of an MPI run makes its own.
  Field whole;
  const bool brick = !s.hold && comm.distributed();
  if (brick) {
    whole = Field(job.geometry, Box3::whole(job.geometry));
    job.initial(ch, whole);
  }
  for (int l = 1; l <= first; ++l) {
    starts[std::size_t(l)] = Field(s.levels[l].geometry, Box3::whole(s.levels[l].geometry));
    const Field& finer = l > 1 ? starts[std::size_t(l) - 1] : brick ? whole : starts[0];
    restrict_field(finer, starts[std::size_t(l)]);
  }
  return starts;
}

// FISTA's options at one level, its power iteration started from the
// coarser level's eigenvector (or the probe's).
FistaOptions level_options(const ReconstructJob& job, Schedule& s, int l, const FistaOptions& fine_options,
                           const Field& probe_vector, double probe_lambda) {
  Level& lv = s.levels[l];
  const int n_levels = int(s.levels.size());
  FistaOptions o = l == 0 ? fine_options : job.options;
  o.iterations = lv.iterations;
  if (l > 0 || s.hold) {
    o.final_inner = 0;  // the hold (or the finest level) meets the Earth view last
    if (l > 0) {
      o.checkpoint.clear();
      o.resume = false;
    }
  }
  o.lipschitz = lv.lipschitz;
  o.evaluate_last = false;
  const Field* coarser_vector = l + 1 < n_levels ? &s.levels[l + 1].eigenvector : &probe_vector;
  if (lv.lipschitz <= 0 && coarser_vector->storage_size() > 0) {
    lv.eigenvector = lv.domain();
    prolong_field(*coarser_vector, lv.eigenvector);
  }
  o.eigenvector = n_levels > 1 || probe_lambda > 0 ? &lv.eigenvector : nullptr;
  // λmax(AᵀA) halves with each finer level (a smooth vector's ‖Ax‖² gains
  // 4× the pixels, its ‖x‖² 8× the voxels).
  if (l + 1 < n_levels && s.levels[l + 1].lipschitz > 0)
    o.expected_eigenvalue = s.levels[l + 1].lipschitz / (2 * job.options.lipschitz_margin) / 2;
  else if (l + 1 == n_levels && probe_lambda > 0)
    o.expected_eigenvalue = probe_lambda / 2;
  return o;
}

// The stack b of one channel at one level.
ImageStack level_data(const Level& lv, int ch) {
  ImageStack b;
  b.offsets.push_back(0);
  for (std::size_t k = 0; k < lv.views.size(); ++k) {
    b.images.push_back(lv.channel_images[ch][k]);
    b.offsets.push_back(b.offsets.back() + lv.views[k].pixel_count());
  }
  return b;
}

// Carries a level's solution x up to the next finer grid `finer` (a zero
// field there): the finer start plus this level's correction x − s, or x
// alone without a start. With the constraint's supports of both grids
// (`sides`: nonzero inside), the correction is carried side by side
// (prolong_by_side), so that the support's edge is the finer grid's.
void carry_up(Field& x, const Field* start_here, const Field* start_finer, Field& finer,
              std::pair<const std::vector<std::uint8_t>*, const std::vector<std::uint8_t>*> sides = {}) {
  if (start_here) {
    for (std::size_t i = 0; i < x.storage_size(); ++i) x.data()[i] -= start_here->data()[i];
    if (start_finer != &finer) std::copy(start_finer->data(), start_finer->data() + finer.storage_size(), finer.data());
    if (sides.first && sides.second)
      prolong_by_side(x, *sides.first, finer, *sides.second);
    else
      prolong_field(x, finer, true);
    finer.zero_halo();
  } else {
    prolong_field(x, finer);
  }
  x = std::move(finer);
}

nlohmann::json timers_json(const ReconstructJob& job, const Schedule& s, BrickResult& out, const Comm& comm,
                           Progress& progress) {
  for (const Level& l : s.levels) {
    if (l.a) out.times += l.a->times();
    if (l.bop) out.times += l.bop->times();
  }
  if (s.hold && s.hold->bop) out.times += s.hold->bop->times();
  // Phase timers (paper Fig. 15): the mean over ranks, and the bytes moved by all.
  double t[6] = {out.times.projection, out.times.gather, out.times.spread, out.times.backprojection,
                 out.solver_seconds, out.times.bytes_moved};
  comm.sum_in_place(t, 6);
  for (int i = 0; i < 5; ++i) t[i] /= comm.size();
  const double vector_ops = std::max(0.0, t[4] - t[0] - t[1] - t[2] - t[3]);
  const std::uint64_t brick_bytes = 4ull * std::uint64_t(Field(job.geometry, out.box).storage_size());
  progress.message(fmt::format("phases ({}): projection {:.2f} s, compositing gather {:.2f} s, compositing spread "
                               "{:.2f} s, back projection {:.2f} s, vector ops and rest {:.2f} s; {:.1f} MiB moved; "
                               "{:.1f} MiB per volume array per rank",
                               comm.distributed() ? fmt::format("mean of {} ranks", comm.size()) : "one process",
                               t[0], t[1], t[2], t[3], vector_ops, t[5] / 1048576.0, brick_bytes / 1048576.0));
  return {{"ranks", comm.size()},
          {"projection_s", t[0]},
          {"compositing_gather_s", t[1]},
          {"compositing_spread_s", t[2]},
          {"back_projection_s", t[3]},
          {"vector_ops_and_rest_s", vector_ops},
          {"total_s", t[4]},
          {"bytes_moved_all_ranks", t[5]},
          {"volume_bytes_per_rank", brick_bytes}};
}

void write_log(const ReconstructJob& job, const Schedule& s, nlohmann::json log, nlohmann::json timers,
               double start_seconds) {
  nlohmann::json doc = job.log_extra.is_object() ? job.log_extra : nlohmann::json::object();
  doc["size"] = job.geometry.size.x;
  doc["iterations"] = std::move(log);
  doc["timers"] = std::move(timers);
  nlohmann::json lv = nlohmann::json::array();
  for (std::size_t l = s.levels.size(); l-- > 0;)
    lv.push_back({{"size", s.levels[l].geometry.size.x},
                  {"iterations", s.levels[l].iterations},
                  {"lipschitz", s.levels[l].lipschitz},
                  {"seconds_all_channels", s.levels[l].seconds},
                  {"power_iteration_s", s.levels[l].power_seconds},
                  {"constraint_s", s.levels[l].constraint_seconds}});
  if (s.hold)
    lv.push_back({{"size", s.hold->geometry.size.x},
                  {"iterations", 0},
                  {"hold", true},
                  {"seconds_all_channels", s.hold->seconds},
                  {"constraint_s", s.hold->constraint_seconds}});
  doc["levels"] = lv;
  doc["start_s"] = start_seconds;
  const std::string text = doc.dump(1) + "\n";
  write_file_atomically(job.log_json, text.data(), text.size());
}

std::string level_sizes(const Schedule& s) {
  std::string t;
  for (std::size_t l = s.levels.size(); l-- > 0;)
    t += fmt::format("{}{}³ {:.2f} s", l + 1 == s.levels.size() ? "" : ", ", s.levels[l].geometry.size.x,
                     s.levels[l].seconds);
  if (s.hold) t += fmt::format(", {}³ (held) {:.2f} s", s.hold->geometry.size.x, s.hold->seconds);
  return t;
}

}  // namespace

namespace {

// What the run will do, before it starts: sizes, memory and the levels.
void announce(const ReconstructJob& job, const Comm& comm, const Schedule& s, Progress& progress, std::uint64_t need,
              std::uint64_t have) {
  const int n_levels = int(s.levels.size());
  progress.message(fmt::format("volume {}x{}x{}, {} views, {} channel(s), {}; estimated memory {:.1f} MiB{} "
                               "(available {:.1f} MiB)",
                               job.geometry.size.x, job.geometry.size.y, job.geometry.size.z, job.views.size(),
                               job.channel_images.size(), job.tau.describe(), need / 1048576.0,
                               comm.distributed() ? fmt::format(" per rank, {} ranks of z-slabs", comm.size()) : "",
                               have / 1048576.0));
  if (n_levels > 1 || s.hold) {
    std::string t;
    for (int l = n_levels - 1; l >= 0; --l)
      t += fmt::format("{}{} at {}³", l == n_levels - 1 ? "" : ", then ", s.levels[l].iterations,
                       s.levels[l].geometry.size.x);
    if (s.hold) t += fmt::format(", then held to the Earth view at {}³", s.hold->geometry.size.x);
    progress.message("coarse to fine: FISTA iterations " + t);
  }
}

// The schedule run channel by channel, one step at a time: each channel's
// start, its levels coarse to fine (a step each), the hold at N (a step),
// and its place in the brick.
class ScheduleRun {
 public:
  ScheduleRun(const ReconstructJob& job, const Comm& comm, Schedule& s, Progress& progress)
      : job_(job), comm_(comm), s_(s), progress_(progress), n_levels_(int(s.levels.size())) {
    probe_lambda_ = probe_eigenvector(job, s.levels.back(), probe_vector_);
    out_.geometry = job.geometry;
    out_.box = brick_of(job.geometry, comm.rank(), comm.size());
    out_.channels = int(job.channel_images.size());
    out_.data.assign(std::size_t(out_.box.count()) * out_.channels, 0.0f);
    out_.residuals.assign(std::size_t(out_.channels), -1.0);
    for (const Level& l : s.levels) out_.level_sizes.push_back(l.geometry.size.x);
    if (s.hold) out_.level_sizes.insert(out_.level_sizes.begin(), s.hold->geometry.size.x);
  }

  // Steps per channel: a FISTA level each (levels above a resumed
  // checkpoint's are skipped), the hold, and at least one (the start alone).
  int channel_steps() const {
    return std::max(1, (job_.options.iterations > 0 ? n_levels_ : 0) + (s_.hold ? 1 : 0));
  }
  int steps() const { return channel_steps() * out_.channels; }
  int steps_done() const { return steps_done_; }
  bool done() const { return ch_ == out_.channels; }

  StepReport step() {
    require(!done(), "the reconstruction has no step left");
    if (!begun_) begin_channel();
    StepReport r;
    if (next_level_ >= 0) {
      r = solve_level(next_level_--);
    } else if (s_.hold && !held_) {
      r = hold();
      held_ = true;
    } else {
      r.stage = "start";
      r.level_size = s_.levels[first_].geometry.size.x;
      r.constraint_residual = residual_;
    }
    r.channel = ch_;
    ++steps_done_;
    if (next_level_ < 0 && (!s_.hold || held_)) {
      progress_.finish();
      out_.residuals[std::size_t(ch_)] = residual_;
      store(ch_, x_);
      ++ch_;
      begun_ = false;
    }
    return r;
  }

  // The iterate of the channel in progress on its current grid, or the last
  // channel finished (one process).
  Volume iterate() const {
    require(!comm_.distributed(), "the iterate of an MPI run is spread over its ranks");
    Volume v;
    v.channels = 1;
    if (begun_ && x_.storage_size() > 0) {
      v.geometry = x_.geometry();
      v.data = x_.to_dense();
      return v;
    }
    v.geometry = job_.geometry;
    const int ch = std::max(0, ch_ - 1);
    v.data.resize(std::size_t(out_.box.count()));
    for (std::size_t q = 0; q < v.data.size(); ++q) v.data[q] = out_.data[q * std::size_t(out_.channels) + std::size_t(ch)];
    return v;
  }

  BrickResult take_result() { return std::move(out_); }
  nlohmann::json take_log() { return std::move(log_); }
  double start_seconds() const { return start_seconds_; }

 private:
  // A channel's options and start: each level starts from its own start
  // plus the coarser level's correction, s_l + P(x_{l+1} − s_{l+1}): the
  // coarse solves supply what converges slowly at the fine level's cost (the
  // low frequencies), and the fine start keeps its detail (a coarse solution
  // prolonged alone is blurred by the grid).
  void begin_channel() {
    const int ch = ch_;
    label_ = out_.channels > 1 ? fmt::format("channel {}/{}: ", ch + 1, out_.channels) : "";
    fine_options_ = job_.options;
    fine_options_.problem_id = problem_fingerprint(job_, ch);
    if (!fine_options_.checkpoint.empty())
      fine_options_.checkpoint = checkpoint_path(fine_options_.checkpoint, ch, out_.channels, comm_);
    // A checkpoint to resume from makes the coarse levels moot.
    const bool resuming = fine_options_.resume && !fine_options_.checkpoint.empty() &&
                          std::filesystem::exists(fine_options_.checkpoint);
    first_ = resuming ? 0 : n_levels_ - 1;
    const auto t_start = clock::now();
    starts_ = level_starts(job_, s_, ch, first_, comm_);
    x_ = starts_.empty() ? s_.levels[first_].domain() : starts_[std::size_t(first_)];
    residual_ = -1;
    if (!starts_.empty()) {
      start_seconds_ += seconds_since(t_start);
      x_.zero_halo();
      measure_start(ch, x_);
    }
    done_ = 0;
    next_level_ = job_.options.iterations > 0 ? n_levels_ - 1 : -1;
    held_ = false;
    begun_ = true;
  }

  // x held to the Earth view by a last iteration's constraint steps (inner +
  // final_inner) at a level without a hold level after it (the preview, the
  // beyond-support hold, the streak guard's preview); `work` is scratch.
  double held_to_earth(const EqualityConstraint& con, Field& x, Field& work) {
    const auto t_hold = clock::now();
    const double held =
        enforce_constraint(con, x, work, job_.options.inner + job_.options.final_inner, job_.options.cg_steps);
    s_.levels[0].constraint_seconds += seconds_since(t_hold);
    return held;
  }

  // How far the start is from the Earth view, before any iteration (the
  // constraint with no steps only measures ‖Bx − c‖/‖c‖); the preview (no
  // FISTA iteration) is held to it here.
  void measure_start(int ch, Field& x) {
    const Level& top = s_.levels[first_];
    if (!top.bop) return;
    const EqualityConstraint con = level_constraint(top, ch, job_);
    Field work = top.domain();
    const double residual = enforce_constraint(con, x, work, 0, 0);
    residual_ = residual;
    nlohmann::json entry = {{"channel", ch}, {"iteration", 0}, {"constraint_residual", residual}, {"start", "abel"}};
    // A photograph that its symmetry barely explains, said after the last
    // channel: the colour image's ‖Bx − c‖/‖c‖ over all channels (a faint
    // channel's own figure is mostly its noise and stars: IC 1295's red one
    // is 0.87, its green nebula 0.23), in the log as `symmetry_fit`. Over
    // 0.8 are several objects in one frame (NGC 5363's five galaxies), an
    // interacting pair (NGC 3808), one filament of a shell (NGC 6960,
    // spherical), a reflection nebula's field (ρ Oph), a cluster whose stars
    // were its light (M11); the gallery's 13 are at 0.14–0.73 (docs/guide.md
    // "When the symmetry does not fit").
    double c2 = 0;
    for (float v : con.data) c2 += double(v) * v;
    fit_c2_ += c2;
    fit_r2_ += residual * residual * c2;
    const bool last = ch + 1 == int(job_.channel_images.size());
    const double fit = fit_c2_ > 0 ? std::sqrt(fit_r2_ / fit_c2_) : 0.0;
    const bool poor_fit = last && fit > kPoorFit;
    if (last) entry["symmetry_fit"] = fit;
    if (job_.options.iterations == 0) {
      // The preview is held to the Earth view by the constraint's steps of
      // a last iteration (inner + final_inner), as every run's result is:
      // the asymmetric rest of the photograph goes along the lines of sight,
      // weighted by the inversion, so the novel views barely change while
      // the Earth view becomes the photograph (M27 at 128³: Earth-view error
      // 0.188 → 0.017 for 0.55 s; the symmetric phantoms' errors fall too,
      // docs/validation.md). A FISTA run starts from the inversion itself:
      // holding that start gained nothing after the first iteration and
      // brought back a line through Abell 39's central star.
      const double held = held_to_earth(con, x, work);
      progress_.message(fmt::format("{}the symmetric inversion, |Bx-c|/|c| = {:.3g}; held to the Earth view: {:.3g}",
                                    label_, residual, held));
      entry["inversion_residual"] = residual;
      entry["constraint_residual"] = held;
      residual_ = held;
    } else {
      progress_.message(fmt::format("{}start: the symmetric inversion, |Bx-c|/|c| = {:.3g}", label_, residual));
    }
    if (poor_fit)
      progress_.message(fmt::format(
          "warning: the symmetry explains little of this photograph (|Bx-c|/|c| = {:.2f} over its channels after "
          "the symmetric inversion; nebulae that suit it are under {}): it may hold several objects, or one far "
          "from this symmetry, and the novel views are guesses; the other --symmetry, or --crop X0,Y0,X1,Y1 about "
          "one object, may fit better",
          fit, kPoorFit));
    log_.push_back(entry);
  }

  // FISTA at level l of the channel, then its correction carried up to the
  // next finer level.
  StepReport solve_level(int l) {
    Level& lv = s_.levels[l];
    StepReport report;
    report.stage = l > first_ ? "skipped" : "fista";
    report.level_size = lv.geometry.size.x;
    if (l > first_) return report;  // resuming: the checkpoint is at the finest level
    const int ch = ch_;
    const auto t_level = clock::now();
    const ImageStack b = level_data(lv, ch);
    const EqualityConstraint con = level_constraint(lv, ch, job_);
    FistaOptions o = level_options(job_, s_, l, fine_options_, probe_vector_, probe_lambda_);
    o.warm_start = x_.storage_size() > 0 && (job_.initial || l < first_);
    const std::string where = n_levels_ > 1 || s_.hold ? fmt::format("{}³: ", lv.geometry.size.x) : "";
    o.on_message = [&](const std::string& m) { progress_.message(label_ + where + m); };
    o.on_iteration = [&](const IterationRecord& r, const Field&) {
      record(ch, lv, label_ + where, done_, r);
      if (r.constraint_residual >= 0) residual_ = r.constraint_residual;
    };
    // The first channel's FISTA answer gave way to the preview: so do the others'.
    const bool dropped = guarded_ && ch_ > 0;
    if (dropped) o.iterations = 0;
    if (o.iterations > 0) {
      const FistaResult r = fista(*lv.a, b, lv.tau, lv.bop ? &con : nullptr, x_, o);
      lv.lipschitz = r.lipschitz;
      lv.power_seconds += r.power_seconds;
      lv.constraint_seconds += r.constraint_seconds;
    }
    done_ += o.iterations;
    if (l == 0 && !starts_.empty() && (dropped || (o.iterations > 0 && streaks_guarded(lv)))) {
      // The preview instead: the start at N (its correction 0), or here, held.
      x_ = starts_[0];
      if (!s_.hold && lv.bop) {
        Field work = lv.domain();
        residual_ = held_to_earth(con, x_, work);
      }
    } else if (l == 0 && !s_.hold && o.iterations > 0 && lv.bop && job_.support_radius > 0 && !starts_.empty()) {
      hold_beyond_support(con, starts_[0]);
    }
    report.iterations = o.iterations;
    report.constraint_residual = residual_;
    if (l > 0) {
      // Warm start of the next finer level: its own start plus this
      // level's correction, or this level's solution alone.
      Field finer = s_.levels[l - 1].domain();
      carry_up(x_, starts_.empty() ? nullptr : &starts_[std::size_t(l)],
               starts_.empty() ? nullptr : &starts_[std::size_t(l) - 1], finer,
               {support_of(lv, x_), support_of(s_.levels[l - 1], finer)});
    }
    const double seconds = seconds_since(t_level);
    lv.seconds += seconds;
    report.seconds = seconds;
    return report;
  }

  // Without a hold level, FISTA's answer at N is the result. The Earth
  // view's constraint may put light into empty voxels only inside its
  // support (the ball, and an axial nebula's outline), and FISTA leaves the
  // box's corners beyond it empty (a spherical run keeps x inside its
  // emission ball; an axial one's τ = K·r is largest there). The light
  // that the Earth view has there (sky noise, a faint field, a cluster's
  // glow) then had no voxel to go to, and the Earth view missed it: a noisy
  // 96² shell at 64³ by 0.103 from its input as reconstructed, a noisy
  // bipolar 64² image by 0.029, the star cluster NGC 6025 at 48³ by 0.41,
  // where every run with a hold level was within 0.001. The hold level
  // keeps the inversion beyond the support and holds it; so does this:
  // beyond the support x becomes the larger of itself and the inversion,
  // and a last iteration's constraint steps hold the whole to the Earth view.
  // Where FISTA's answer was the closer (a few 10⁻⁴ either way where
  // nothing lay beyond the support: the constraint's steps there are not an
  // exact projection), it stays.
  // Test: pipeline_test Jobs.EarthViewHeldBeyondTheSupport.
  void hold_beyond_support(const EqualityConstraint& con, const Field& start) {
    // The level's shared taper (made by FISTA's constraint steps); its own
    // where those steps had none (--inner 0).
    std::vector<std::uint8_t> own;
    const std::vector<std::uint8_t>* shared = support_of(s_.levels[0], x_);
    const std::vector<std::uint8_t>& reach =
        shared ? *shared : (own = ball_taper(x_, job_.support_radius, job_.support_outline));
    Field held = x_;
    float* x = held.data();
    const float* s = start.data();
    for (std::size_t i = 0; i < reach.size(); ++i)
      if (!reach[i]) x[i] = std::max(x[i], s[i]);
    held.zero_halo();
    Field work = s_.levels[0].domain();  // scratch, as measure_start's
    const double residual = held_to_earth(con, held, work);
    const bool taken = residual_ < 0 || residual < residual_;
    progress_.message(fmt::format("{}beyond the constraint's support, the inversion held to the Earth view: "
                                  "|Bx-c|/|c| = {:.3g}{}", label_, residual, taken ? "" : " (FISTA's answer kept)"));
    log_.push_back({{"channel", ch_}, {"level_size", x_.geometry().size.x}, {"beyond_support", true},
                    {"constraint_residual", residual}, {"taken", taken}});
    if (taken) {
      x_ = std::move(held);
      residual_ = residual;
    }
  }

  // The streak guard (ReconstructJob::streak_guard): true where FISTA's
  // answer at the solve level is to be dropped for the held preview. FISTA
  // fits 128 copies of one photograph; light off the symmetry's centre (M46's
  // glow about the planetary nebula in front of the cluster) is
  // inconsistent among them, and a few iterations leave its back-projections
  // as lines, which novel views show as spokes: M46's at 36–44× the angular
  // fine structure of its Earth view at 64³ and 4.3 % of a view's rings,
  // where the gallery's thirteen are at most 1.8× and 1.0 % (docs/gallery.md
  // "Spokes of an off-centre knot"). The figure is `compare`'s streak
  // figure on its three novel directions, projected at the solve level.
  // Test: pipeline_test Jobs.StreakGuardGivesTheHeldPreview.
  bool streaks_guarded(const Level& lv) {
    if (job_.streak_guard <= 0) return false;
    if (ch_ > 0) return guarded_;
    std::vector<View> views = {camera_view(lv.geometry, Camera{})};  // the Earth view, then compare's
    for (const auto& d : kCompareNovelViews) {
      Camera c;
      c.azimuth = d[0];
      c.elevation = d[1];
      views.push_back(camera_view(lv.geometry, c));
    }
    const Projector p(lv.geometry, x_.box(), views);
    std::vector<float> images(std::size_t(p.range_size()));
    p.forward(x_, images.data());
    if (x_.box().count() != lv.geometry.voxel_count()) {  // a brick: the ranks' parts summed
      std::vector<double> sum(images.begin(), images.end());
      comm_.sum_in_place(sum.data(), int(sum.size()));
      std::copy(sum.begin(), sum.end(), images.begin());
    }
    // A views file without a photograph's radius: 0.9 of the half cube.
    const double radius = job_.guard_radius > 0 ? job_.guard_radius / lv.geometry.voxel_size : 0.45 * lv.geometry.size.x;
    double earth = 0, worst = 0, worst_share = 0;
    for (std::size_t k = 0; k < views.size(); ++k) {
      Image img(views[k].width, views[k].height, 1);
      std::copy_n(images.begin() + p.image_offset(int(k)), img.data.size(), img.data.begin());
      const double fine = angular_fine_structure(img, radius);
      if (k == 0)
        earth = fine;
      else {
        worst = std::max(worst, fine / std::max(1e-12, earth));
        worst_share = std::max(worst_share, fine);
      }
    }
    // And the streaks must be a visible share of the view: on a clean ring the
    // Earth view has almost no angular fine structure, and FISTA's 0.1 %
    // share was 3.2× it.
    constexpr double kVisible = 0.02;
    guarded_ = comm_.max(worst > job_.streak_guard && worst_share > kVisible ? 1.0 : 0.0) > 0;
    progress_.message(fmt::format("{}novel views of FISTA's answer: streaks {:.2f}× the Earth view's ({:.1f} % of a "
                                  "view's rings){}",
                                  label_, worst, 100 * worst_share,
                                  guarded_ ? fmt::format(": over {:g}×, the held preview is the result", job_.streak_guard)
                                           : ""));
    log_.push_back({{"channel", ch_},
                    {"level_size", lv.geometry.size.x},
                    {"streak_guard", worst},
                    {"streak_share", worst_share},
                    {"preview", guarded_}});
    return guarded_;
  }

  // The constraint's support on a level's grid (its shared taper, made here
  // if the constraint has not made it yet), laid out as `like`; null where
  // the constraint has no support.
  const std::vector<std::uint8_t>* support_of(Level& lv, const Field& like) const {
    if (!lv.bop || !lv.taper || job_.support_radius <= 0 || job_.options.inner <= 0) return nullptr;
    if (lv.taper->size() != like.storage_size()) *lv.taper = ball_taper(like, job_.support_radius, job_.support_outline);
    return lv.taper.get();
  }

  // One FISTA iteration's progress line and log entry.
  void record(int ch, const Level& lv, const std::string& prefix, int done, const IterationRecord& r) {
    std::string status = std::isfinite(r.objective)
                             ? fmt::format("{}F={:.5g} data={:.5g} dx={:.3g}", prefix, r.objective, r.data_term,
                                           r.relative_change)
                             : fmt::format("{}dx={:.3g}", prefix, r.relative_change);
    if (r.constraint_residual >= 0) status += fmt::format(" |Bx-c|/|c|={:.3g}", r.constraint_residual);
    progress_.update(done + r.iteration, status);
    log_.push_back({{"channel", ch},
                    {"level_size", lv.geometry.size.x},
                    {"iteration", r.iteration},
                    {"objective", r.objective},
                    {"data_term", r.data_term},
                    {"penalty", r.penalty},
                    {"relative_change", r.relative_change},
                    {"constraint_residual", r.constraint_residual},
                    {"restarted", r.restarted},
                    {"seconds", r.seconds}});
  }

  // The job's grid: its own start (the symmetric inversion at N) plus the
  // solve level's correction, held to the Earth view.
  StepReport hold() {
    const int ch = ch_;
    Level& hv = *s_.hold;
    const auto t_hold = clock::now();
    StepReport report;
    report.stage = "hold";
    report.level_size = hv.geometry.size.x;
    // The N³ arrays are reused from channel to channel (first touches of
    // fresh pages cost as much as the arithmetic here).
    Field fine = hold_spare_.storage_size() > 0 ? std::move(hold_spare_) : hv.domain();
    if (job_.initial) {
      job_.initial(ch, fine);
      fine.zero_halo();
    }
    carry_up(x_, starts_.empty() ? nullptr : &starts_[0], job_.initial ? &fine : nullptr, fine,
             {support_of(s_.levels[0], x_), support_of(hv, fine)});
    if (hv.bop) {
      const EqualityConstraint con = level_constraint(hv, ch, job_);
      if (hold_work_.storage_size() == 0) hold_work_ = hv.domain();
      const auto tc = clock::now();
      const double held =
          enforce_constraint(con, x_, hold_work_, job_.options.inner + job_.options.final_inner, job_.options.cg_steps);
      hv.constraint_seconds += seconds_since(tc);
      // The last channel's taper is freed before the result is assembled
      // (job_memory_bytes counts one mask).
      if (ch + 1 == int(job_.channel_images.size())) std::vector<std::uint8_t>().swap(*hv.taper);
      progress_.update(done_ + 1, fmt::format("{}{}³: held to the Earth view, |Bx-c|/|c|={:.3g}", label_,
                                              hv.geometry.size.x, held));
      log_.push_back({{"channel", ch}, {"level_size", hv.geometry.size.x}, {"hold", true}, {"constraint_residual", held}});
      residual_ = held;
    }
    report.constraint_residual = residual_;
    report.seconds = seconds_since(t_hold);
    hv.seconds += report.seconds;
    return report;
  }

  // Channel ch of the result: x's interior, interleaved into the brick.
  void store(int ch, Field& x) {
    const Box3& brick = out_.box;
    if (x.storage_size() == 0) x = Field(job_.geometry, brick);
    for (const PointSource& ps : job_.point_sources) add_point_source(ps, ch, x);
    for_each_row(x, [&](int i0, int i1, int j, int k, std::int64_t row) {
      const Index3 e = brick.extent();
      float* dst = out_.data.data() +
                   (std::size_t(i0 - brick.lo.x) + std::size_t(e.x) * (std::size_t(j - brick.lo.y) + std::size_t(e.y) * std::size_t(k - brick.lo.z))) * out_.channels + ch;
      const float* src = x.data() + row;
      for (int i = 0; i < i1 - i0; ++i) dst[std::size_t(i) * out_.channels] = src[i];
    });
    if (s_.hold) hold_spare_ = std::move(x);
  }

  const ReconstructJob& job_;
  const Comm& comm_;
  Schedule& s_;
  Progress& progress_;
  const int n_levels_;
  Field probe_vector_;
  double probe_lambda_ = 0;
  BrickResult out_;
  nlohmann::json log_ = nlohmann::json::array();
  double start_seconds_ = 0;  // the start volumes (e.g. the symmetric inversion), all channels
  Field hold_spare_, hold_work_;
  // The channel in progress.
  int ch_ = 0, steps_done_ = 0;
  bool begun_ = false, held_ = false;
  bool guarded_ = false;  // the streak guard's decision, made on the first channel
  std::string label_;
  FistaOptions fine_options_;
  int first_ = 0, next_level_ = -1, done_ = 0;  // done_: its FISTA iterations so far, over all levels
  std::vector<Field> starts_;
  Field x_;
  double residual_ = -1;  // ‖Bx − c‖/‖c‖ of its iterate, when measured
  double fit_c2_ = 0, fit_r2_ = 0;  // ‖c‖² and ‖Bx − c‖² of the inversion, over the channels so far
  static constexpr double kPoorFit = 0.8;  // measure_start's warning
};

}  // namespace

// The run's state: the schedule and the progress line outlive the run that
// refers to them.
struct ScheduledRun::State {
  State(const ReconstructJob& job, const Comm& comm)
      : job(job),
        comm(comm),
        need(job_memory_bytes(job, comm)),
        have(available_memory_bytes()),
        checked((require_memory(need, "the reconstruction", "use a smaller --size or fewer --views"), true)),
        schedule(make_schedule(job, comm)),
        progress("reconstruct", std::max(1, schedule.fista_iterations() + (schedule.hold ? 1 : 0)),
                 job.quiet || comm.rank() != 0),
        announced((announce(job, comm, schedule, progress, need, have), true)),
        run(job, comm, schedule, progress),
        start(clock::now()) {}
  const ReconstructJob& job;
  const Comm& comm;
  std::uint64_t need, have;
  bool checked;
  Schedule schedule;
  Progress progress;
  bool announced;
  ScheduleRun run;
  clock::time_point start;
  bool finished = false;
};

ScheduledRun::ScheduledRun(const ReconstructJob& job, const Comm& comm) : state_(std::make_unique<State>(job, comm)) {}
ScheduledRun::~ScheduledRun() = default;
int ScheduledRun::steps() const { return state_->run.steps(); }
int ScheduledRun::steps_done() const { return state_->run.steps_done(); }
bool ScheduledRun::done() const { return state_->run.done(); }
StepReport ScheduledRun::step() { return state_->run.step(); }
Volume ScheduledRun::iterate() const {
  require(!state_->finished, "the run is finished: finish() returned its result");
  return state_->run.iterate();
}

BrickResult ScheduledRun::finish() {
  State& st = *state_;
  require(!st.finished, "the reconstruction's result was taken already");
  while (!st.run.done()) st.run.step();
  st.finished = true;
  BrickResult out = st.run.take_result();
  out.solver_seconds = seconds_since(st.start);
  const Schedule& s = st.schedule;
  if (s.levels.size() > 1 || s.hold)
    st.progress.message("levels (all channels, power iterations included): " + level_sizes(s));
  nlohmann::json timers = timers_json(st.job, s, out, st.comm, st.progress);
  if (!st.job.log_json.empty() && st.comm.rank() == 0)
    write_log(st.job, s, st.run.take_log(), std::move(timers), st.run.start_seconds());
  return out;
}

BrickResult run_reconstruction(const ReconstructJob& job, const Comm& comm) { return ScheduledRun(job, comm).finish(); }

void write_bricks(const std::string& path, BrickResult&& part, const Comm& comm, const VolumeWriteOptions& options) {
  if (!comm.distributed()) return write_volume(path, std::move(part).to_volume(), options);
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
