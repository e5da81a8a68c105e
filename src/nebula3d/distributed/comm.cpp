#include "nebula3d/distributed/comm.h"

#include <cstdlib>
#include <cstring>
#include <stdexcept>

#include "nebula3d/core/error.h"

#ifdef NEB_HAVE_MPI
#include <mpi.h>
#endif

namespace neb {

namespace {
Comm g_world;
[[maybe_unused]] bool g_initialised = false;  // set and read only in the MPI build

bool launched_by_mpirun() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE", "MPI_LOCALNRANKS"})
    if (std::getenv(v)) return true;
  return false;
}
}  // namespace

void Comm::init(int* argc, char*** argv) {
#ifdef NEB_HAVE_MPI
  if (!launched_by_mpirun()) return;
  MPI_Init(argc, argv);
  g_initialised = true;
  MPI_Comm_rank(MPI_COMM_WORLD, &g_world.rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &g_world.size_);
#else
  (void)argc;
  (void)argv;
  if (launched_by_mpirun() && std::getenv("OMPI_COMM_WORLD_SIZE") &&
      std::atoi(std::getenv("OMPI_COMM_WORLD_SIZE")) > 1)
    fail("this build has no MPI (apt-get install libopenmpi-dev, then rebuild): run it without mpirun");
#endif
}

void Comm::finalize() {
#ifdef NEB_HAVE_MPI
  if (g_initialised) MPI_Finalize();
  g_initialised = false;
#endif
}

const Comm& Comm::world() { return g_world; }

double Comm::sum(double local) const {
  sum_in_place(&local, 1);
  return local;
}

double Comm::max(double local) const {
#ifdef NEB_HAVE_MPI
  if (size_ > 1) MPI_Allreduce(MPI_IN_PLACE, &local, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
#endif
  return local;
}

void Comm::sum_in_place(double* values, int n) const {
#ifdef NEB_HAVE_MPI
  if (size_ > 1) MPI_Allreduce(MPI_IN_PLACE, values, n, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
#else
  (void)values;
  (void)n;
#endif
}

void Comm::reduce_scatter_sum(const float* in, float* out, const std::vector<int>& counts) const {
#ifdef NEB_HAVE_MPI
  if (size_ > 1) {
    MPI_Reduce_scatter(in, out, counts.data(), MPI_FLOAT, MPI_SUM, MPI_COMM_WORLD);
    return;
  }
#endif
  std::memcpy(out, in, sizeof(float) * std::size_t(counts[0]));
}

void Comm::allgather(const float* chunk, float* out, const std::vector<int>& counts) const {
#ifdef NEB_HAVE_MPI
  if (size_ > 1) {
    std::vector<int> displs(counts.size(), 0);
    for (std::size_t r = 1; r < counts.size(); ++r) displs[r] = displs[r - 1] + counts[r - 1];
    MPI_Allgatherv(chunk, counts[rank_], MPI_FLOAT, out, counts.data(), displs.data(), MPI_FLOAT, MPI_COMM_WORLD);
    return;
  }
#endif
  if (out != chunk) std::memcpy(out, chunk, sizeof(float) * std::size_t(counts[0]));
}

void Comm::broadcast(void* data, std::size_t bytes, int root) const {
#ifdef NEB_HAVE_MPI
  if (size_ > 1) {
    constexpr std::size_t kMax = std::size_t(1) << 30;
    for (std::size_t off = 0; off < bytes; off += kMax)
      MPI_Bcast(static_cast<char*>(data) + off, int(std::min(kMax, bytes - off)), MPI_BYTE, root, MPI_COMM_WORLD);
  }
#else
  (void)data;
  (void)bytes;
  (void)root;
#endif
}

void Comm::send(const float* data, std::size_t n, int to) const {
#ifdef NEB_HAVE_MPI
  constexpr std::size_t kMax = std::size_t(1) << 28;
  for (std::size_t off = 0; off < n; off += kMax)
    MPI_Send(data + off, int(std::min(kMax, n - off)), MPI_FLOAT, to, 7, MPI_COMM_WORLD);
#else
  (void)data;
  (void)n;
  (void)to;
#endif
}

void Comm::receive(float* data, std::size_t n, int from) const {
#ifdef NEB_HAVE_MPI
  constexpr std::size_t kMax = std::size_t(1) << 28;
  for (std::size_t off = 0; off < n; off += kMax)
    MPI_Recv(data + off, int(std::min(kMax, n - off)), MPI_FLOAT, from, 7, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
#else
  (void)data;
  (void)n;
  (void)from;
#endif
}

void Comm::barrier() const {
#ifdef NEB_HAVE_MPI
  if (size_ > 1) MPI_Barrier(MPI_COMM_WORLD);
#endif
}

void Comm::abort(int code) const {
#ifdef NEB_HAVE_MPI
  if (g_initialised) MPI_Abort(MPI_COMM_WORLD, code);
#endif
  std::exit(code);
}

Box3 brick_of(const VolumeGeometry& g, int rank, int size) {
  require(size <= g.size.z, "more processes than z-planes: use at most " + std::to_string(g.size.z) + " ranks");
  Box3 b = Box3::whole(g);
  b.lo.z = int(split_point(g.size.z, size, rank));
  b.hi.z = int(split_point(g.size.z, size, rank + 1));
  return b;
}

}  // namespace neb
