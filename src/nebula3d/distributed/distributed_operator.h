// A over bricks (paper §6, Fig. 5): each rank projects its own brick into
// partial images of every view; the partial images are summed with the work
// spread over all ranks (MPI_Reduce_scatter: rank r sums chunk r of the image
// stack, the "compositing gather") and the sums are spread back to every rank
// (MPI_Allgatherv, the "compositing spread"). Aᵀ needs no communication: each
// rank back-projects the full images into its brick. Domain sums use
// MPI_Allreduce. With one rank it is the plain projector.
//
// Communication per apply, per rank: (P−1)/P·R floats sent in the reduce-
// scatter and (P−1)/P·R received in the allgather, R = Σ pixels of all views
// (docs/performance.md has the model). Test: tests/mpi_test.cpp.
#pragma once
#include <vector>

#include "nebula3d/distributed/comm.h"
#include "nebula3d/solvers/operator.h"

namespace neb {

// Seconds and bytes spent in each phase of the operator, summed over calls.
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

class DistributedOperator : public LinearOperator {
 public:
  DistributedOperator(const VolumeGeometry& g, std::vector<View> views, const Comm& comm);
  std::int64_t range_size() const override { return p_.range_size(); }
  Field make_domain() const override { return Field(p_.geometry(), p_.brick()); }
  void apply(const Field& x, float* y) const override;
  void adjoint(const float* y, Field& x) const override;
  double sum_domain(double local) const override { return comm_.sum(local); }
  const Projector& projector() const { return p_; }
  const PhaseTimes& times() const { return times_; }

 private:
  const Comm& comm_;
  Projector p_;
  std::vector<int> counts_;
  mutable std::vector<float> partial_, chunk_;
  mutable PhaseTimes times_;
};

}  // namespace neb
