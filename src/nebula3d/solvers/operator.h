// What the solver sees (STYLE principle 4): a linear operator {apply,
// adjoint} between a volume (a Field, possibly one brick of a distributed
// volume) and a stack of images, and the reductions that make its vector
// algebra global. Nothing here knows about projectors, views or MPI.
#pragma once
#include <cstdint>
#include <memory>
#include <vector>

#include "nebula3d/geometry/grid.h"

namespace neb {

// Seconds and bytes spent in each phase of an operator, summed over calls.
struct PhaseTimes {
  double projection = 0, gather = 0, spread = 0, backprojection = 0;
  double bytes_moved = 0;  // sent plus received by this rank
  PhaseTimes& operator+=(const PhaseTimes& o) {
    projection += o.projection;
    gather += o.gather;
    spread += o.spread;
    backprojection += o.backprojection;
    bytes_moved += o.bytes_moved;
    return *this;
  }
};

// Reductions over the processes that each hold part of the domain (the MPI
// ranks of distributed/distributed_operator.h), for work whose rows span
// several processes' bricks. Every process calls each one alike and gets the
// same values back.
class AcrossProcesses {
 public:
  virtual ~AcrossProcesses() = default;
  virtual void sum(double* values, std::int64_t n) const = 0;  // element-wise, in place
  virtual double max(double local) const = 0;
};

class LinearOperator {
 public:
  virtual ~LinearOperator() = default;
  virtual std::int64_t range_size() const = 0;
  virtual Field make_domain() const = 0;                      // a zero volume of the domain's layout
  virtual void apply(const Field& x, float* y) const = 0;     // y = A x
  virtual void adjoint(const float* y, Field& x) const = 0;   // x = Aᵀ y
  // Sum of a per-process partial sum over the domain (identity in one process).
  virtual double sum_domain(double local) const { return local; }
  // d = diag(A W Aᵀ) for the diagonal W = diag(w), where A W Aᵀ is itself
  // diagonal (rows with disjoint supports, e.g. projectors/earth_columns.h),
  // returning true; false (d untouched) for every other operator. The
  // Earth-view constraint then projects exactly instead of by CG steps.
  virtual bool normal_diagonal(const Field& w, float* d) const {
    (void)w, (void)d;
    return false;
  }
  // Where A's rows have disjoint supports (projectors/earth_columns.h): the
  // exact projection of x onto {A x' = A x + r, x' ≥ 0} in the metric of
  // diag(w)⁻¹, x' = max(x + λ w, 0) with λ one number per row, returning
  // true; false (x untouched) for every other operator. Where each process
  // holds part of every row's support (MPI bricks), `across` adds up the
  // processes' partial row sums (DistributedOperator passes its ranks');
  // nullptr: this process holds the rows whole, or answers false.
  virtual bool project_nonnegative(const Field& w, const float* r, Field& x, const AcrossProcesses* across) const {
    (void)w, (void)r, (void)x, (void)across;
    return false;
  }
  // Where the time went (operators that keep count; zeros otherwise).
  virtual PhaseTimes times() const { return {}; }
};

// W A for a diagonal 0/1 pixel weight W (masked pixels, issue #25): the data
// term ‖W(Ax − b)‖² and the constraint W Bx = W c then ignore the pixels
// that a photograph does not have. `weights[k]` holds view k's pixels
// (views may share a buffer); `offsets` are ImageStack's. Because W² = W,
// the normal diagonal is W·diag(B D Bᵀ). Test: solver_test
// Solver.MaskedOperatorIsWAAndItsAdjoint.
class MaskedOperator : public LinearOperator {
 public:
  MaskedOperator(std::unique_ptr<LinearOperator> inner, std::vector<std::shared_ptr<const std::vector<float>>> weights,
                 std::vector<std::int64_t> offsets)
      : inner_(std::move(inner)), weights_(std::move(weights)), offsets_(std::move(offsets)) {}
  std::int64_t range_size() const override { return inner_->range_size(); }
  Field make_domain() const override { return inner_->make_domain(); }
  void apply(const Field& x, float* y) const override {
    inner_->apply(x, y);
    weigh(y);
  }
  void adjoint(const float* y, Field& x) const override {
    std::vector<float> wy(y, y + range_size());
    weigh(wy.data());
    inner_->adjoint(wy.data(), x);
  }
  double sum_domain(double local) const override { return inner_->sum_domain(local); }
  bool normal_diagonal(const Field& w, float* d) const override {
    if (!inner_->normal_diagonal(w, d)) return false;
    weigh(d);
    return true;
  }
  // r is W r (a masked pixel's residual is zero): its row stays as it is.
  bool project_nonnegative(const Field& w, const float* r, Field& x, const AcrossProcesses* across) const override {
    return inner_->project_nonnegative(w, r, x, across);
  }
  PhaseTimes times() const override { return inner_->times(); }

 private:
  void weigh(float* y) const {
    for (std::size_t k = 0; k < weights_.size(); ++k) {
      const std::vector<float>& w = *weights_[k];
      float* yk = y + offsets_[k];
      for (std::size_t i = 0; i < w.size(); ++i) yk[i] *= w[i];
    }
  }
  std::unique_ptr<LinearOperator> inner_;
  std::vector<std::shared_ptr<const std::vector<float>>> weights_;
  std::vector<std::int64_t> offsets_;
};

// The data b: one image per view, where many views may share one image
// buffer (the symmetric case stores the photograph once).
struct ImageStack {
  std::vector<std::shared_ptr<const std::vector<float>>> images;  // per view
  std::vector<std::int64_t> offsets;                             // per view, plus the total
  std::int64_t size() const { return offsets.empty() ? 0 : offsets.back(); }
  // Copies into a flat range vector.
  std::vector<float> flatten() const;
  // One image per view, cut out of a flat range vector (e.g. A x) at
  // `offsets` (per view, plus the total).
  static ImageStack split(const std::vector<std::int64_t>& offsets, const std::vector<float>& flat);
};

}  // namespace neb
