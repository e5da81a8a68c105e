#include "nebula3d/schedule/reconstruction.h"

#include <cmath>
#include <cstdlib>
#include <optional>
#include <sstream>

#include <fmt/core.h>

#include "nebula3d/core/error.h"
#include "nebula3d/schedule/jobs.h"
#include "nebula3d/schedule/multilevel.h"
#include "nebula3d/photo/prepare.h"
#include "nebula3d/symmetry/cameras.h"

namespace neb {

std::string checkpoint_base(const ReconstructionOptions& o) {
  if (!o.checkpoint.empty()) return o.checkpoint;
  return o.out.empty() ? "" : o.out + ".checkpoint";
}

namespace {

// --size: "auto" (0) or N.
int parse_size(const std::string& text) {
  if (text == "auto") return 0;
  char* end = nullptr;
  const long n = std::strtol(text.c_str(), &end, 10);
  require(end && *end == '\0' && !text.empty() && n >= 1 && n <= 2048, "--size must be auto or between 1 and 2048, not '" + text + "'");
  return int(n);
}


// --init auto: the symmetric inversion, swept about the inclined axis when
// there is one (symmetry/abel.h). On the 30°-inclined bipolar its novel-view
// error is 0.088, against 0.19 from zero and 0.31 from the inversion about
// an axis in the sky plane (bench/validate_inclination.py, 2026-12-21).
std::string resolved_init(const ReconstructionOptions& o) { return o.init != "auto" ? o.init : "abel"; }

// The photograph's preparation and virtual cameras from the options (the
// strings of --crop, --centre and --axis-angle parsed here, the work done by
// schedule/jobs.h).
PhotoSetup photo_setup(const ReconstructionOptions& o) {
  PhotoSetup s;
  s.image = o.image;
  s.linear = o.linear;
  require(o.saturation >= 0 && std::isfinite(o.saturation), "--saturation must be a non-negative level");
  s.saturation = o.saturation;
  s.mask = parse_mask_discs(o.mask, "--mask");
  s.luma = o.channels == "luma";
  s.abel_start = resolved_init(o) == "abel";
  s.save_views = o.save_views;
  PrepareOptions& p = s.prepare;
  p.size = parse_size(o.size);
  p.max_size = o.max_size;
  p.background = !o.no_background;
  p.keep_stars = o.keep_stars;
  if (o.crop == "auto") {
    p.crop = CropMode::automatic;
  } else if (o.crop == "none") {
    p.crop = CropMode::none;
  } else {
    p.crop = CropMode::box;
    s.crop_box = o.crop;
  }
  if (!o.centre.empty()) {
    double cx, cy;
    char comma;
    std::istringstream in(o.centre);
    require(bool(in >> cx >> comma >> cy) && comma == ',', "--centre must be X,Y in pixels");
    require(p.crop != CropMode::box, "give --centre or --crop X0,Y0,X1,Y1, not both (the box's centre is the symmetry centre)");
    p.centre = std::make_pair(cx, cy);
  }
  if (o.axis_angle == "auto") {
    p.auto_axis = true;
  } else {
    char* end = nullptr;
    p.axis_angle = std::strtod(o.axis_angle.c_str(), &end);
    require(end && *end == '\0' && std::isfinite(p.axis_angle), "--axis-angle must be a number of degrees or 'auto'");
  }
  CameraSetup& cs = s.cameras;
  cs.symmetry = parse_symmetry(o.symmetry);
  cs.distribution = parse_distribution(o.distribution);
  cs.views = o.views;
  require(std::isfinite(o.inclination) && std::abs(o.inclination) < 90,
          "--inclination must lie between -90 and 90 degrees");
  require(o.inclination == 0 || cs.symmetry == Symmetry::axial, "--inclination tilts an axis: it needs --symmetry axial");
  cs.inclination_deg = o.inclination;
  cs.jitter = o.jitter;
  cs.seed = o.seed;
  return s;
}


// The run's options on a job (a photograph's or a views file's): FISTA,
// the constraint, checkpoints, and the schedule of levels. `saved`: a views
// file's record of its photograph's run (ViewSet::Schedule), which the
// options left at auto take, so that the replay is that run.
void configure(ReconstructJob& job, const ReconstructionOptions& o, bool photo,
               const ViewSet::Schedule* saved = nullptr) {
  if (saved && !saved->present) saved = nullptr;
  job.quiet = o.quiet;
  job.log_json = o.log_json;
  job.depth_tilt = o.depth_tilt != 0 || !saved ? o.depth_tilt : saved->depth_tilt;
  // A photograph's FISTA answer gives way to the held preview where its
  // novel views streak 4× more finely than its Earth view (the gallery's
  // are at most 1.8×, M46's 36–44×; ReconstructJob::streak_guard).
  job.streak_guard = o.streak_guard >= 0 ? o.streak_guard : saved ? saved->streak_guard : photo ? 4.0 : 0.0;
  if (saved) job.guard_radius = saved->guard_radius;
  if (o.constraint_power > 0) job.constraint_power = o.constraint_power;
  job.ensemble_members = o.ensemble;
  job.options.iterations = o.iterations >= 0 ? o.iterations : saved ? saved->iterations : photo ? 6 : 1;
  job.options.inner = o.inner;
  job.options.cg_steps = o.cg_steps;
  // A photograph's constraint is its columns' exact projection, whole in one
  // step, in one process or over MPI slabs
  // (EarthColumnOperator::project_nonnegative; the 2 more steps count only
  // where a level's Earth view is not its grid's). A views file's are CG
  // steps.
  job.options.final_inner =
      o.inner > 0 ? (o.final_inner >= 0 ? o.final_inner : saved ? saved->final_inner : photo || job.exact_earth ? 2 : 8)
                  : 0;
  job.options.tolerance = o.tolerance;
  // Without --checkpoint, OUT.checkpoint is written only when a signal stops
  // the run (core/interrupt.h), and --resume looks there.
  job.options.checkpoint = checkpoint_base(o);
  job.options.checkpoint_every = o.checkpoint.empty() ? 0 : o.checkpoint_every;
  job.options.resume = o.resume;
  // A photograph's FISTA runs at the solve size and its N³ is held to the
  // Earth view (schedule/reconstruct.h, issue #22); 0: at N. -1 (auto): 64,
  // or a views file's saved one.
  job.solve_size = o.solve_size >= 0 && (photo || saved) ? o.solve_size : photo ? 64 : saved ? saved->solve_size : 0;
  // Coarse to fine (schedule/multilevel.h): "auto" halves while the coarsest
  // level keeps at least 64 voxels an edge, at most 3 levels, for a
  // photograph (below the solve size: with the default 64, the solve level
  // alone). A 32³ level was tried as the default and dropped: it saves no
  // time and its coarse correction, prolonged, left rings in spherical
  // reconstructions (Abell 39: displayed Earth-view error 0.062 against
  // 0.028; docs/performance.md). A views file is solved as given (one
  // level), as a tomography user expects of FISTA's iterations.
  int wanted = saved ? saved->levels : photo ? 3 : 1;
  if (o.levels != "auto") {
    char* end = nullptr;
    const long v = std::strtol(o.levels.c_str(), &end, 10);
    require(end && *end == '\0' && v >= 1 && v <= 6, "--levels must be auto or a number from 1 to 6");
    wanted = int(v);
  }
  const int possible =
      possible_levels(solve_geometry(job), solve_views(job), wanted, o.levels == "auto" && !saved ? 64 : 4);
  require(o.levels == "auto" || possible == wanted,
          fmt::format("--levels {}: the volume and image sizes allow only {} (each level halves them)", wanted,
                      possible));
  job.levels = possible;
  job.coarse_iterations = o.coarse_iterations >= 0 ? o.coarse_iterations : saved ? saved->coarse_iterations : 6;
  job.probe_power = photo || (saved && saved->probe_power);
}

// τ as a views file's photograph's run resolved it.
TauField saved_tau(const ViewSet::Schedule& s) {
  TauField t;
  t.kind = s.tau_kind == "radial" ? TauField::Kind::radial
           : s.tau_kind == "axial" ? TauField::Kind::axial
                                   : TauField::Kind::constant;
  t.value = s.tau_value;
  t.centre = s.tau_centre;
  t.axis = normalized(s.tau_axis);
  return t;
}

}  // namespace

Reconstruction::Reconstruction(const ReconstructionOptions& o, const Comm& comm, const PhotoInMemory& photo) {
  require(o.iterations >= -1, "--iterations must not be negative");
  require(o.ensemble >= 0 && o.ensemble <= 1000, "--ensemble must be between 0 (one run) and 1000");
  require(o.init == "auto" || o.init == "abel" || o.init == "zero",
          "--init must be auto, abel or zero, not '" + o.init + "'");
  require(o.iterations != 0 || (resolved_init(o) == "abel" && o.views_file.empty()),
          "--iterations 0 writes the symmetric inversion (the preview): it needs an IMAGE and --init abel");
  require(o.inner >= 0, "--inner must not be negative");
  require(o.streak_guard == -1 || (o.streak_guard >= 0 && std::isfinite(o.streak_guard)),
          "--streak-guard must be 0 (never) or more");
  require(o.final_inner >= -1, "--final-inner must not be negative");
  require(o.coarse_iterations >= -1, "--coarse-iterations must not be negative");
  require(o.channels == "auto" || o.channels == "rgb" || o.channels == "luma", "--channels must be rgb or luma");
  const Backend backend = choose_backend(o.backend);  // before any work: a missing GPU stops here
  ReconstructJob& job = job_;
  ViewSet::Schedule saved;
  std::optional<PhotoSetup> save_setup;  // --save-views: written once the job is configured
  Image saved_image;
  double saved_axis_angle = 0;
  bool axial = false;
  Vec3 axis{0, 1, 0};
  if (!o.views_file.empty()) {
    require(o.image.empty() && !photo.pixels, "give either IMAGE or --views-file, not both");
    job = views_file_job(o.views_file, resolved_init(o) == "abel", comm, &saved);
    if (o.channels == "luma")
      require(job.channel_images.size() == 1, "--channels luma needs a single-channel views file");
  } else {
    require(!o.image.empty() || photo.pixels, "give an IMAGE or --views-file");
    require(o.max_size >= 16 && o.max_size <= 2048, "--max-size must be between 16 and 2048");
    require(o.solve_size == -1 || o.solve_size == 0 || (o.solve_size >= 16 && o.solve_size <= 2048),
            "--solve-size must be 0 (FISTA at N) or between 16 and 2048");
    require(o.views >= 1, "--views must be at least 1");
    require(o.crop == "auto" || o.crop == "none" || o.crop.find(',') != std::string::npos,
            "--crop must be auto, none or X0,Y0,X1,Y1, not '" + o.crop + "'");
    PhotoSetup setup = photo_setup(o);
    setup.pixels = photo.pixels;
    setup.header_cards = photo.header_cards;
    setup.memory_at = [&o, &setup, &comm](int n, int channels) {
      // A stand-in job at N³ with this run's options (the images' sizes are what count).
      ReconstructJob probe;
      probe.geometry = {{n, n, n}, 1.0};
      CameraSetup cs = setup.cameras;
      cs.width = cs.height = n;
      cs.jitter = std::max(0.0, cs.jitter);
      probe.views = make_symmetry_views(cs);
      const auto image = std::make_shared<const std::vector<float>>(std::size_t(n) * n);
      probe.channel_images.assign(std::size_t(channels), std::vector(probe.views.size(), image));
      configure(probe, o, true);
      probe.support_radius = 1;
      return job_memory_bytes(probe, comm);
    };
    PhotoJob pj = photo_job(setup, !o.quiet && comm.rank() == 0, comm);
    job = std::move(pj.job);
    axial = pj.axial;
    axis = pj.axis;
    fits_cards_ = std::move(pj.fits_cards);
    keys_ = std::move(pj.keys);
    prepare_seconds_ = pj.prepare_seconds;
    if (!setup.save_views.empty() && comm.rank() == 0) {
      saved_image = std::move(pj.prepared.image);
      saved_axis_angle = pj.prepared.axis_angle;
      save_setup = std::move(setup);
    }
  }
  configure(job, o, o.views_file.empty(), &saved);
  job.backend = backend;
  if (job.options.iterations == 0)
    job.tau = TauField{};  // the preview runs no FISTA
  else if (o.tau == "auto" && o.tau_scale == ReconstructionOptions{}.tau_scale && !saved.tau_kind.empty())
    job.tau = saved_tau(saved);
  else if (o.tau == "auto" || o.tau == "r*auto")
    job.tau = automatic_tau(job, axial, axis, o.tau_scale, comm);
  else
    job.tau = parse_tau(o.tau, job.geometry, axial, {0, 0, 0}, axis);
  if (save_setup) save_photo_views(*save_setup, job, saved_image, fits_cards_, saved_axis_angle);
  run_ = std::make_unique<ScheduledRun>(job_, comm);
}

Reconstruction::~Reconstruction() = default;

ReconstructionOutput Reconstruction::finish() {
  ReconstructionOutput out;
  out.part = run_->finish();
  out.part.keys = std::move(keys_);
  out.fits_cards = std::move(fits_cards_);
  out.prepare_seconds = prepare_seconds_;
  return out;
}

ReconstructionOutput reconstruct(const ReconstructionOptions& o, const Comm& comm, const PhotoInMemory& photo) {
  return Reconstruction(o, comm, photo).finish();
}

}  // namespace neb
