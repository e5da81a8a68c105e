// CUDA backend of the projector. The kernels are the same write-once
// templates as the CPU build's (project_pixels, backproject_pixels in
// projectors/projector.h over walk_ray in ray_walk.h), instantiated with one
// lane (L = float) and launched one thread per pixel; the CPU instantiates
// them with eight lanes. Nothing here needs
// CUDA headers, so the rest of the library includes it freely.
#pragma once
#include "nebula3d/geometry/grid.h"

namespace neb {
class Projector;
namespace gpu {

// True when the build has CUDA and a device is present.
bool available();
// images = A x, and x = Aᵀ images, computed on the GPU (whole-operator calls:
// upload, launch, download). Throw std::runtime_error without a device.
void forward(const Projector& a, const Field& x, float* images);
void backward(const Projector& a, const float* images, Field& x);

}  // namespace gpu
}  // namespace neb
