// The CUDA backend's device side: the write-once projector kernels
// (project_pixels, backproject_pixels in projectors/projector.h) and the
// render kernel (projectors/render_kernel.h), instantiated with one lane and
// launched one thread per pixel, and the device memory that stays put across
// calls. Nothing here needs CUDA headers; a build without CUDA links
// gpu/no_cuda.cpp instead, whose devices() is empty and whose constructors
// throw. The LinearOperator over it is in distributed/backend.cpp.
// Test: tests/backend_test.cpp (every case runs on each backend present).
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "nebula3d/projectors/ray_walk.h"

namespace neb {
struct ViewRays;
struct RenderRays;
namespace gpu {

struct Device {
  int index = 0;
  std::string name;
  std::uint64_t memory_bytes = 0;
  int major = 0, minor = 0;  // compute capability
  int multiprocessors = 0;
};

// Whether this build has the CUDA backend, and the devices it can use
// (empty without CUDA, a driver or a device).
bool compiled();
std::vector<Device> devices();
// The CUDA runtime's reason when devices() is empty (e.g. "no CUDA-capable
// device is detected"); empty otherwise.
std::string no_device_reason();

// One brick's projector with everything on the device: the view rays and
// image offsets uploaded once, the field and image buffers allocated once.
// A call moves only its input and its output across the bus.
class DeviceProjector {
 public:
  DeviceProjector(const RayGrid& grid, std::int64_t field_size, const std::vector<ViewRays>& rays,
                  const std::vector<std::int64_t>& offsets, int device);
  ~DeviceProjector();
  DeviceProjector(const DeviceProjector&) = delete;
  DeviceProjector& operator=(const DeviceProjector&) = delete;
  // images = A field (host arrays: field_size samples, offsets.back() pixels).
  void forward(const float* field, float* images) const;
  // field = Aᵀ images (the halo is left for the caller to clear).
  void backward(const float* images, float* field) const;

 private:
  struct State;
  std::unique_ptr<State> s_;
};

// A render's raw image (width × height floats, rows from the top) of one
// channel: camera_ray and emission_absorption per pixel on the device.
void render(const RenderRays& rays, const RayGrid& grid, const float* field, std::int64_t field_size, float* image,
            int device = 0);

}  // namespace gpu
}  // namespace neb
