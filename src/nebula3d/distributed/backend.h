// The one backend-neutral seam (issue #14): which hardware computes A and Aᵀ.
// The solver, the pipeline and the renderer ask make_operator for a
// LinearOperator and never see which backend it is; MPI composes over it
// (DistributedOperator), so MPI plus CUDA is one rank per GPU.
// Test: tests/backend_test.cpp (each case on every backend present).
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "nebula3d/distributed/comm.h"
#include "nebula3d/geometry/view.h"
#include "nebula3d/solvers/operator.h"

namespace neb {
struct Image;
struct Volume;
}  // namespace neb

namespace neb {

enum class Backend { automatic, cpu, cuda };

// "auto", "cpu" or "cuda"; a one-line InputError otherwise.
Backend parse_backend(const std::string& text);
const char* backend_name(Backend b);
// The backend that will run: `automatic` is CUDA when a device is present,
// else the CPU; `cuda` without a device (or without CUDA in the build) is an
// InputError saying so, raised before anything is written.
Backend resolve_backend(Backend b);
// parse_backend then resolve_backend: what every command and the Python
// module call with the user's --backend / backend=.
Backend choose_backend(const std::string& text);

// A of the views restricted to one brick, on one device (CUDA: device index).
std::unique_ptr<LinearOperator> make_brick_operator(const VolumeGeometry& g, const Box3& brick, std::vector<View> views,
                                                    Backend b, int device = 0);
// A of the views over this process's brick of g (brick_of), composited over
// the ranks of comm; with CUDA, world rank r uses device r mod (devices).
std::unique_ptr<LinearOperator> make_operator(const VolumeGeometry& g, std::vector<View> views, Backend b,
                                              const Comm& comm);

// B of the constrained views over this process's brick: the exact column
// sums of projectors/earth_columns.h when it is the grid-aligned Earth view
// alone (on the CPU whatever the backend: one memory pass), else
// make_operator's projector.
std::unique_ptr<LinearOperator> make_constraint_operator(const VolumeGeometry& g, std::vector<View> views, Backend b,
                                                         const Comm& comm);

// One line per backend for `nebula3d info`: "cpu: 16 lanes, 2 threads",
// "cuda: compiled, no device (…)" or the device list.
std::vector<std::string> backend_report();

// Exact line integrals of every channel of v into each view: one image per
// view, with v's channels (`nebula3d project` and Python's project).
std::vector<Image> project_volume(const Volume& v, const std::vector<View>& views, Backend backend);

}  // namespace neb
