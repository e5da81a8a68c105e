// FISTA (Beck & Teboulle 2009, "A fast iterative shrinkage-thresholding
// algorithm for linear inverse problems") for
//     min F(x) = ‖Ax − b‖² + Σ τᵢ|xᵢ|   subject to x ≥ 0,
// with the Earth-view equality constraint Bx = c of paper §4, adaptive
// restart, checkpoints and a per-iteration log.
//
// The step. f(x) = ‖Ax − b‖² has ∇f = 2Aᵀ(Ax − b), which is Lipschitz with
// L = 2·λmax(AᵀA). The proximal gradient step of FISTA is then
//     x = argmin_x (L/2)‖x − (y − ∇f(y)/L)‖² + Σ τᵢxᵢ + ι(x ≥ 0)
//       = max(y − (2Aᵀ(Ay − b) + τ)/L, 0).
// Paper Fig. 3 and Eq. 4 write this with L and L² mixed (Eq. 4 divides by
// L²/2, Fig. 3 by L/2 after defining L = 2λmax): both scale the step wrongly.
// We use the derivation above, with L from power iteration times a safety
// margin (power iteration approaches λmax from below).
//
// One A and one Aᵀ per iteration: with y = x_i + β(x_i − x_{i−1}),
// Ay = (1+β)·Ax_i − β·Ax_{i−1} from the cached projections, so each iteration
// costs Aᵀ(Ay − b) and the forward projection A x_{i+1}, which also gives
// F(x_{i+1}) for the log and for the restart test.
//
// Restart (O'Donoghue & Candès 2015, "Adaptive restart for accelerated
// gradient schemes"): when F increases, momentum is reset (t = 1). It costs
// nothing here and removes FISTA's oscillations.
//
// Memory: three domain volumes (x_i, x_{i−1}, one work volume) and three
// range stacks (A x_i, A x_{i−1}, the residual), plus b.
#pragma once
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "nebula3d/geometry/outline.h"
#include "nebula3d/solvers/operator.h"
#include "nebula3d/solvers/regularization.h"

namespace neb {

struct IterationRecord {
  int iteration = 0;
  double objective = 0, data_term = 0, penalty = 0;
  double relative_change = 0;
  double constraint_residual = -1;  // ‖Bx − c‖/‖c‖ after the inner loop, −1 without constraint
  double seconds = 0;               // wall time of this iteration
  bool restarted = false;
};

struct FistaOptions {
  int iterations = 40;          // n_outer
  int inner = 0;                // n_inner: Earth-view constraint iterations per outer iteration
  int cg_steps = 4;             // CG steps approximating (BBᵀ)⁻¹ in each inner iteration
  // Extra constraint iterations after the last outer one: the result meets
  // Bx = c more closely for the price of a few one-view projections.
  int final_inner = 0;
  double tolerance = 0;         // stop when the relative change of x falls below (0: off)
  double objective_tolerance = 0;  // stop when |ΔF|/F falls below (0: off)
  bool restart = true;          // adaptive restart on an increase of F
  int power_iterations = 30;    // at most; stops at 1e-4 relative change
  double lipschitz_margin = 1.05;
  double lipschitz = 0;          // > 0: use this L and skip the power iteration
  Field* eigenvector = nullptr;  // the power iteration's start (if non-zero) and final vector
  double expected_eigenvalue = 0;  // λmax predicted from a coarser level (0: none)
  // The last iteration's A x serves only its objective in the log (NaN
  // without it); a short run saves a projection by skipping it.
  bool evaluate_last = true;
  bool warm_start = false;      // start from x as given (e.g. the Abel inversion) instead of 0
  // > 0: x = 0 outside this ball about the volume's centre (world units), a
  // support constraint that joins x ≥ 0 in the prox (docs/guide.md, "Solver
  // notes"); 0: none.
  double emission_radius = 0;
  std::string checkpoint;       // path; empty: no checkpoints
  int checkpoint_every = 5;
  bool resume = false;          // continue from `checkpoint` if it exists
  std::uint64_t problem_id = 0; // fingerprint of the problem, checked on resume
  std::function<void(const IterationRecord&, const Field& x)> on_iteration;
  std::function<void(const std::string&)> on_message;
};

struct FistaResult {
  std::vector<IterationRecord> log;
  double lipschitz = 0;
  double power_seconds = 0;       // the power iteration for L
  double constraint_seconds = 0;  // the Earth-view constraint's inner loops
  int resumed_from = 0;  // iteration of the checkpoint resumed from (0: fresh start)
};

// The constraint Bx = c: B is an operator (the projection into the constrained
// views), c its data.
struct EqualityConstraint {
  const LinearOperator* op = nullptr;
  std::vector<float> data;
  // > 0: the ball (world units, about the volume's centre) outside which the
  // constraint puts no emission into empty voxels (docs/guide.md, "Solver
  // notes"); 0: everywhere.
  double support_radius = 0;
  // Non-empty: the ε of empty voxels within the ball is also kept inside
  // this solid of revolution (an axial nebula's outline), tapering as
  // 1 − ρ²/radius(a)² toward its surface (ball_taper).
  AxialOutline support_outline{};
  // The depth prior of the projection's correction (issue #26's ensemble):
  // its weights are scaled by exp(depth_tilt · z / R), z the voxel's world
  // coordinate along the Earth view's line of sight (+z toward the
  // observer), R the support radius (or half the cube). 0: none. Where along
  // its ray the photograph's asymmetric rest lies is unknown; members with
  // other tilts place it nearer or farther.
  double depth_tilt = 0;
  // The metric of the projection's correction is D = diag(x^p / x̄^(p−1) + ε),
  // x̄ the mean of x over its support: p = 1 is x + ε; p = 2 gathers a
  // ray's residual onto the brightest voxels along it (a photograph's
  // asymmetric rest onto the symmetric model's shells rather than along the
  // whole chord, which novel views show as bands; docs/gallery.md "Gathered
  // on the shells"). 1 or 2. With 2, where the correction takes away
  // (Bᵀ(c − Bx) < 0) the metric is x³/x̄² + ε (fista.cpp).
  int weight_power = 1;
  // > 0 (with weight_power 2, and B one image of the volume's x × y pixels,
  // as the Earth view's columns are): the residual r = c − Bx is split into
  // its smooth part G_σ * r (a Gaussian of σ pixels, where r ≠ 0), placed
  // in the metric above, and the rest r − G_σ * r, the photograph's fine
  // asymmetric texture, placed in the metric x³/x̄² + ε: onto the brightest
  // voxel of each ray rather than along the whole shell, so that novel views
  // show it as texture on the shells instead of stripes along the Earth
  // view's rays (docs/gallery.md "The fine rest on the shells"). 0: one
  // metric for all of r. Test: solver_test
  // Constraint.FineRestGoesOntoTheBrightestVoxel.
  double fine_sigma = 0;
  // Where enforce_constraint keeps the support's taper (ball_taper): it
  // depends on the domain, the radius and the outline only, so the calls
  // that share them (a level's channels) share one. Null: made per call.
  // A 512³ one takes 0.35 s to make.
  std::shared_ptr<std::vector<std::uint8_t>> taper{};
};

// λmax(AᵀA) by power iteration from a fixed pseudo-random start: the last
// Rayleigh quotient (never above λmax). It stops when the quotient changes by
// less than `tolerance` (relative) or when the geometric extrapolation of the
// remaining rise is below `extrapolated` (relative). With `vector` given and
// non-zero (e.g. a coarser level's eigenvector, prolonged), it starts there
// and may stop after one quotient (when it is within 2 % of `expected`, e.g.
// half the coarser level's λmax) or two; `vector` receives the last iterate.
double largest_eigenvalue(const LinearOperator& a, int max_iterations, double tolerance = 1e-4,
                          double extrapolated = 0.003, Field* vector = nullptr, double expected = 0);

// Projects x (approximately) onto {Bx = c} and then onto {x ≥ 0}, `inner`
// times; `work` is a scratch volume. Returns ‖Bx − c‖/‖c‖ after the last
// projection. Test: tests/solver_test.cpp (ConstraintResidualFalls).
// 1 for the voxels of x's storage (halo included) within `radius` of the
// volume's centre, 0 elsewhere.
std::vector<std::uint8_t> ball_mask(const Field& x, double radius);
// round(255 (1 − q)), at least 1, where q = r²/radius² < 1 within `radius` of
// the centre; 0 beyond: the constraint's ε within its support ball. With a
// non-empty `outline`, q is the larger of that and ρ²/outline.radius(a)²
// (ρ the distance from its axis): the ε within the ball and the outline.
// Tests: solver_test Constraint.EpsilonTapersInsideTheSupportBall,
// Constraint.OutlinePlacesTheRestWithinIt.
std::vector<std::uint8_t> ball_taper(const Field& x, double radius, const AxialOutline& outline = {});

double enforce_constraint(const EqualityConstraint& con, Field& x, Field& work, int inner, int cg_steps);

// Minimises F from x = 0, from x as given (warm_start, when x has the
// domain's layout), or from the checkpoint; x receives the result.
FistaResult fista(const LinearOperator& a, const ImageStack& b, const TauField& tau,
                  const EqualityConstraint* constraint, Field& x, const FistaOptions& options);

// Bytes that fista() will hold for a domain of `domain_floats` and a range of
// `range_floats` (plus the data), for the memory check before a run.
std::uint64_t fista_memory_bytes(std::int64_t domain_floats, std::int64_t range_floats, std::int64_t data_floats,
                                 std::int64_t constraint_floats);

}  // namespace neb
