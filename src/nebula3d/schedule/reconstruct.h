// A whole reconstruction job, shared by `reconstruct IMAGE` (symmetry views)
// and `reconstruct --views-file` (general tomography): checks memory, runs
// FISTA per colour channel with progress and logs, on one process or on the
// bricks of an MPI run, and returns this process's brick of the volume.
#pragma once
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "nebula3d/distributed/backend.h"
#include "nebula3d/io/volume_io.h"
#include "nebula3d/solvers/fista.h"

namespace neb {

struct ReconstructJob {
  VolumeGeometry geometry;
  std::vector<View> views;
  // Per channel, per view: the image data (views may share a buffer).
  std::vector<std::vector<std::shared_ptr<const std::vector<float>>>> channel_images;
  // Per view, 0/1 pixel weights (issue #25: a photograph's masked pixels);
  // empty: every pixel counts. The images are zero where a weight is. The
  // data term and the Earth-view constraint then see W A and W B
  // (solvers/operator.h: MaskedOperator), at every level.
  std::vector<std::shared_ptr<const std::vector<float>>> pixel_weights;
  TauField tau;
  FistaOptions options;  // options.iterations: at the finest level
  // Coarse to fine (schedule/multilevel.h): `levels` levels in all (1: the
  // fine level alone), each coarser one with `coarse_iterations` iterations.
  int levels = 1;
  int coarse_iterations = 10;
  // Start the coarsest level's power iteration from the eigenvector of a
  // grid half as fine (1/8 the cost; L within about 0.5 % of the converged
  // one, inside the 5 % margin). Always with coarse levels; with one level
  // only when asked (photographs ask; a views file's run keeps the full
  // power iteration that its validation figures were measured with).
  bool probe_power = false;
  // The solve size M (photographs, issue #22): 0 or ≥ N, FISTA runs at the
  // job's N. Below N, FISTA (and its coarser levels) runs on the same world
  // cube at M³ with the images area-averaged to M², and the job's N³ is
  // reached without a tomographic iteration: the start at N (the symmetric
  // inversion, which carries the photograph's full-resolution symmetric
  // detail) plus the prolonged correction x_M − s_M, held to the Earth view
  // by the constraint's steps (inner + final_inner), which at N cost one
  // pass over the volume each (projectors/earth_columns.h).
  int solve_size = 0;
  // The Earth-view constraint uses the exact column sums where the Earth
  // view is grid-aligned (projectors/earth_columns.h: an exact projection
  // per step); false keeps the projector and CG (views files, as validated).
  bool exact_earth = false;
  Backend backend = Backend::cpu;  // resolved by make_operator (distributed/backend.h)
  // The Earth-view constraint fills empty voxels only inside this ball (world
  // units; EqualityConstraint::support_radius); 0: everywhere.
  double support_radius = 0;
  // Non-empty: the constraint's ε is kept inside this solid of revolution
  // too (EqualityConstraint::support_outline; an axial photograph's).
  AxialOutline support_outline{};
  double depth_tilt = 0;  // EqualityConstraint::depth_tilt (an ensemble member's depth prior)
  // > 0 (photographs): where FISTA's answer at the solve size draws novel
  // views with more than this many times the angular fine structure of its
  // own Earth view (photo_metrics.h angular_fine_structure, the streak
  // figure of `compare`, on rings out to `guard_radius` world units), its
  // correction is dropped and the result is the held preview (--iterations
  // 0). Decided on the first channel, for all. 0: never. guard_radius 0:
  // 0.9 of the half cube.
  double streak_guard = 0;
  double guard_radius = 0;
  int constraint_power = 1;  // EqualityConstraint::weight_power (photographs: 2)
  double constraint_fine_sigma = 0;  // EqualityConstraint::fine_sigma (photographs: 1.5)
  // Balls added to each channel of the result (a kept central star,
  // geometry/view.h PointSource); the solver never sees them.
  std::vector<PointSource> point_sources;
  // > 1: the run is one of an ensemble's members, beside which the ensemble
  // holds its mean (all channels) and the luminance's mean and sum of
  // squares (schedule/ensemble.cpp), counted in job_memory_bytes.
  int ensemble_members = 0;
  bool quiet = false;
  // The start of FISTA per channel (e.g. the symmetric inversion), filling a
  // zero field of this process's brick; empty: x = 0. With 0 iterations the
  // start is the result.
  std::function<void(int channel, Field& x)> initial;
  std::string log_json;     // path; empty: none
  nlohmann::json log_extra; // top-level fields added to the log (e.g. "input_box")
};

// This process's part of the result: the brick `box` of the volume, dense
// (channel fastest, then x, y, z), and the time spent in each phase.
struct BrickResult {
  VolumeGeometry geometry;
  Box3 box;
  int channels = 1;
  std::vector<float> data;
  PhaseTimes times;
  double solver_seconds = 0;
  std::vector<std::pair<std::string, std::string>> keys;  // written to the volume's header
  std::vector<double> residuals;  // per channel: ‖Bx − c‖/‖c‖ of the result (-1: no Earth view measured)
  std::vector<int> level_sizes;   // the grid edges run, finest first (the hold's N, then FISTA's levels)
  Volume to_volume() &&;  // the whole volume (one process only), its data moved
};

// The grid and views FISTA runs on: the job's, or the solve size's (above).
bool has_hold_level(const ReconstructJob& job);
VolumeGeometry solve_geometry(const ReconstructJob& job);
std::vector<View> solve_views(const ReconstructJob& job);

// Memory the job will need on this process, in bytes (core/memory.h checks it).
std::uint64_t job_memory_bytes(const ReconstructJob& job, const Comm& comm);

// What one step of a run did.
struct StepReport {
  int channel = 0;
  // "fista" (a level's iterations), "hold" (the job's grid held to the Earth
  // view), "start" (the start alone: the preview), "skipped" (a coarse level
  // while resuming from a checkpoint at the finest).
  std::string stage;
  int level_size = 0;                // the grid's edge
  int iterations = 0;                // FISTA iterations run
  double constraint_residual = -1;   // ‖Bx − c‖/‖c‖ after the step; -1: not measured
  double seconds = 0;
};

// A run that is stepped (Python's nebula3d.Reconstruction; issue #24). The
// constructor checks the memory, makes the schedule of levels and announces
// it; each step() runs one level of one channel, coarse to fine, or the
// hold at N; finish() runs what is left and returns this process's brick,
// with the timers and the log. The job must outlive the run.
class ScheduledRun {
 public:
  explicit ScheduledRun(const ReconstructJob& job, const Comm& comm = Comm::world());
  ~ScheduledRun();
  ScheduledRun(const ScheduledRun&) = delete;
  ScheduledRun& operator=(const ScheduledRun&) = delete;
  int steps() const;       // in all: channels × (levels + the hold), at least one a channel
  int steps_done() const;
  bool done() const;
  StepReport step();       // InputError when none is left
  // The iterate of the channel in progress, on its current level's grid, or
  // of the last channel finished (one channel; one process only).
  Volume iterate() const;
  BrickResult finish();    // once

 private:
  struct State;
  std::unique_ptr<State> state_;
};

// ScheduledRun(job, comm).finish().
BrickResult run_reconstruction(const ReconstructJob& job, const Comm& comm = Comm::world());

// FNV-1a fingerprint of the problem (geometry, views, data, τ, options that
// change the iterates), to refuse resuming another problem's checkpoint.
std::uint64_t problem_fingerprint(const ReconstructJob& job, int channel);

// Writes the bricks of all ranks as one volume. One process: any format. MPI:
// NRRD, streamed by rank 0 brick after brick, so no rank holds the whole
// volume; atomic like every output.
void write_bricks(const std::string& path, BrickResult&& part, const Comm& comm,
                  const VolumeWriteOptions& options = {});

}  // namespace neb
