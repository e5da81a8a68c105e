#include "nebula3d/distributed/distributed_operator.h"

#include <chrono>

namespace neb {

namespace {
double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }
}  // namespace

DistributedOperator::DistributedOperator(std::unique_ptr<LinearOperator> brick, const Comm& comm)
    : brick_(std::move(brick)), comm_(comm) {
  const std::int64_t r = brick_->range_size();
  for (int k = 0; k < comm.size(); ++k)
    counts_.push_back(int(split_point(r, comm.size(), k + 1) - split_point(r, comm.size(), k)));
  if (comm.distributed()) {
    partial_.resize(std::size_t(r));
    chunk_.resize(std::size_t(counts_[comm.rank()]));
  }
}

void DistributedOperator::apply(const Field& x, float* y) const {
  const double t0 = now();
  if (!comm_.distributed()) {  // one process: no compositing, no copies
    brick_->apply(x, y);
    times_.projection += now() - t0;
    return;
  }
  brick_->apply(x, partial_.data());
  composite(y, t0);
}

bool DistributedOperator::normal_diagonal(const Field& w, float* d) const {
  const double t0 = now();
  if (!comm_.distributed()) {
    const bool exact = brick_->normal_diagonal(w, d);
    times_.projection += now() - t0;
    return exact;
  }
  // Every rank's brick operator is of one kind: all answer alike.
  if (!brick_->normal_diagonal(w, partial_.data())) return false;
  composite(d, t0);
  return true;
}

namespace {
// The ranks of `comm` as project_nonnegative's reductions (MPI_Allreduce).
class Ranks : public AcrossProcesses {
 public:
  explicit Ranks(const Comm& comm) : comm_(comm) {}
  void sum(double* values, std::int64_t n) const override { comm_.sum_in_place(values, int(n)); }
  double max(double local) const override { return comm_.max(local); }

 private:
  const Comm& comm_;
};
}  // namespace

bool DistributedOperator::project_nonnegative(const Field& w, const float* r, Field& x,
                                              const AcrossProcesses* across) const {
  const double t0 = now();
  const Ranks ranks(comm_);
  // Every rank's brick operator is of one kind and its brick a slab of whole
  // planes: all answer alike.
  const bool done = brick_->project_nonnegative(w, r, x, comm_.distributed() ? &ranks : across);
  times_.projection += now() - t0;
  return done;
}

void DistributedOperator::composite(float* y, double t0) const {
  const double t1 = now();
  comm_.reduce_scatter_sum(partial_.data(), chunk_.data(), counts_);
  const double t2 = now();
  comm_.allgather(chunk_.data(), y, counts_);
  const double t3 = now();
  times_.projection += t1 - t0;
  times_.gather += t2 - t1;
  times_.spread += t3 - t2;
  const double p = comm_.size(), r = double(brick_->range_size());
  times_.bytes_moved += 2.0 * 4.0 * r * (p - 1) / p;
}

void DistributedOperator::adjoint(const float* y, Field& x) const {
  const double t0 = now();
  brick_->adjoint(y, x);
  times_.backprojection += now() - t0;
}

}  // namespace neb
