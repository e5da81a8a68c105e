// A over bricks (paper §6, Fig. 5), as a decorator over any brick operator
// (CPU or CUDA, distributed/backend.h): each rank projects its own brick
// into partial images of every view; the partial images are summed with the
// work spread over all ranks (MPI_Reduce_scatter: rank r sums chunk r of the
// image stack, the "compositing gather") and the sums are spread back to
// every rank (MPI_Allgatherv, the "compositing spread"). Aᵀ needs no
// communication: each rank back-projects the full images into its brick.
// Domain sums use MPI_Allreduce. With one rank it only keeps the times.
// MPI plus CUDA is one rank per GPU, as in the paper.
//
// Communication per apply, per rank: (P−1)/P·R floats sent in the reduce-
// scatter and (P−1)/P·R received in the allgather, R = Σ pixels of all views
// (docs/performance.md has the model). Test: tests/mpi_test.cpp.
#pragma once
#include <memory>
#include <vector>

#include "nebula3d/distributed/comm.h"
#include "nebula3d/solvers/operator.h"

namespace neb {

class DistributedOperator : public LinearOperator {
 public:
  // `brick` projects this rank's brick (brick_of(g, comm.rank(), comm.size())).
  DistributedOperator(std::unique_ptr<LinearOperator> brick, const Comm& comm);
  std::int64_t range_size() const override { return brick_->range_size(); }
  Field make_domain() const override { return brick_->make_domain(); }
  void apply(const Field& x, float* y) const override;
  void adjoint(const float* y, Field& x) const override;
  bool normal_diagonal(const Field& w, float* d) const override;
  // Across ranks each row's support is split over the bricks: the brick
  // operator's partial row sums are added up over the ranks.
  bool project_nonnegative(const Field& w, const float* r, Field& x, const AcrossProcesses* across) const override;
  double sum_domain(double local) const override { return comm_.sum(local); }
  PhaseTimes times() const override { return times_; }

 private:
  // The partial images of all ranks summed into y (the compositing).
  void composite(float* y, double t0) const;
  std::unique_ptr<LinearOperator> brick_;
  const Comm& comm_;
  std::vector<int> counts_;
  mutable std::vector<float> partial_, chunk_;
  mutable PhaseTimes times_;
};

}  // namespace neb
