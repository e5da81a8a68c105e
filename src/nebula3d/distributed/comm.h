// The processes of a run: MPI when the program was started by mpirun (and the
// build has MPI), otherwise one process. Only this file and comm.cpp include
// mpi.h; the solver sees reductions through LinearOperator::sum_domain.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

#include "nebula3d/geometry/grid.h"

namespace neb {

class Comm {
 public:
  // MPI_Init when launched by mpirun/mpiexec (Open MPI, PMIx or MPICH
  // variables present); a plain start stays a single process.
  static void init(int* argc, char*** argv);
  static void finalize();
  static const Comm& world();

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool distributed() const { return size_ > 1; }

  double sum(double local) const;
  double max(double local) const;
  void sum_in_place(double* values, int n) const;
  // out = this rank's chunk of the element-wise sum of every rank's `in`;
  // chunk r has counts[r] floats (MPI_Reduce_scatter).
  void reduce_scatter_sum(const float* in, float* out, const std::vector<int>& counts) const;
  // out = all ranks' chunks one after another (MPI_Allgatherv).
  void allgather(const float* chunk, float* out, const std::vector<int>& counts) const;
  void broadcast(void* data, std::size_t bytes, int root = 0) const;
  void send(const float* data, std::size_t n, int to) const;
  void receive(float* data, std::size_t n, int from) const;
  void barrier() const;
  [[noreturn]] void abort(int code) const;

 private:
  int rank_ = 0, size_ = 1;
};

// Near-equal split of [0, n) into `parts` ranges; part r is [split(r), split(r+1)).
inline std::int64_t split_point(std::int64_t n, int parts, int r) { return n * r / parts; }
// The brick of rank r: a slab of z-planes (the slowest axis, so a brick is
// one contiguous run of the NRRD file).
Box3 brick_of(const VolumeGeometry& g, int rank, int size);

}  // namespace neb
