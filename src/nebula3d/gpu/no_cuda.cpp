// The CUDA backend's stand-in for builds without nvcc: no devices, and the
// device objects cannot be made (distributed/backend.cpp never asks for them,
// because resolve_backend refuses Backend::cuda first).
#include <stdexcept>

#include "nebula3d/gpu/cuda.h"
#include "nebula3d/projectors/projector.h"
#include "nebula3d/projectors/render_kernel.h"

namespace neb::gpu {

namespace {
[[noreturn]] void no_cuda() { throw std::runtime_error("this build has no CUDA backend"); }
}  // namespace

bool compiled() { return false; }
std::vector<Device> devices() { return {}; }
std::string no_device_reason() { return "built without CUDA"; }

struct DeviceProjector::State {};
DeviceProjector::DeviceProjector(const RayGrid&, std::int64_t, const std::vector<ViewRays>&,
                                 const std::vector<std::int64_t>&, int) {
  no_cuda();
}
DeviceProjector::~DeviceProjector() = default;
void DeviceProjector::forward(const float*, float*) const { no_cuda(); }
void DeviceProjector::backward(const float*, float*) const { no_cuda(); }
void render(const RenderRays&, const RayGrid&, const float*, std::int64_t, float*, int) { no_cuda(); }

}  // namespace neb::gpu
