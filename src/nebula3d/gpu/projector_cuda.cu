// GPU launch of the write-once projector kernels (STYLE principles 1–2).
// Test: tests/gpu_test.cpp (CPU and GPU agree to 1e-5; skipped without a GPU).
#include <cuda_runtime.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "nebula3d/gpu/gpu_projector.h"
#include "nebula3d/projectors/projector.h"

namespace neb::gpu {

namespace {

void check(cudaError_t e, const char* what) {
  if (e != cudaSuccess) throw std::runtime_error(std::string("CUDA ") + what + ": " + cudaGetErrorString(e));
}

__global__ void forward_kernel(RayGrid g, const float* field, const ViewRays* views, const long long* offsets,
                               int nviews, float* images) {
  const int k = blockIdx.y;
  if (k >= nviews) return;
  const ViewRays v = views[k];
  const long long p = (long long)blockIdx.x * blockDim.x + threadIdx.x;
  if (p >= (long long)v.width * v.height) return;
  images[offsets[k] + p] = project_pixel(g, field, v, int(p % v.width), int(p / v.width));
}

__global__ void backward_kernel(RayGrid g, float* field, const ViewRays* views, const long long* offsets, int nviews,
                                const float* images) {
  const int k = blockIdx.y;
  if (k >= nviews) return;
  const ViewRays v = views[k];
  const long long p = (long long)blockIdx.x * blockDim.x + threadIdx.x;
  if (p >= (long long)v.width * v.height) return;
  const float value = images[offsets[k] + p];
  if (value != 0.0f) backproject_pixel(g, field, v, int(p % v.width), int(p / v.width), value);
}

struct DeviceSetup {
  ViewRays* rays = nullptr;
  long long* offsets = nullptr;
  float* field = nullptr;
  float* images = nullptr;
  int max_pixels = 0;
  ~DeviceSetup() {
    cudaFree(rays);
    cudaFree(offsets);
    cudaFree(field);
    cudaFree(images);
  }
};

void upload(const Projector& a, const Field& x, DeviceSetup& d) {
  const int n = int(a.views().size());
  std::vector<ViewRays> rays;
  std::vector<long long> offsets;
  for (int k = 0; k < n; ++k) {
    rays.push_back(a.view_rays()[k]);
    offsets.push_back(a.image_offset(k));
    d.max_pixels = std::max<int>(d.max_pixels, int(a.views()[k].pixel_count()));
  }
  check(cudaMalloc(&d.rays, sizeof(ViewRays) * n), "malloc");
  check(cudaMalloc(&d.offsets, sizeof(long long) * n), "malloc");
  check(cudaMalloc(&d.field, sizeof(float) * x.storage_size()), "malloc");
  check(cudaMalloc(&d.images, sizeof(float) * a.range_size()), "malloc");
  check(cudaMemcpy(d.rays, rays.data(), sizeof(ViewRays) * n, cudaMemcpyHostToDevice), "copy");
  check(cudaMemcpy(d.offsets, offsets.data(), sizeof(long long) * n, cudaMemcpyHostToDevice), "copy");
}

}  // namespace

bool available() {
  int count = 0;
  return cudaGetDeviceCount(&count) == cudaSuccess && count > 0;
}

void forward(const Projector& a, const Field& x, float* images) {
  if (!available()) throw std::runtime_error("no CUDA device");
  DeviceSetup d;
  upload(a, x, d);
  check(cudaMemcpy(d.field, x.data(), sizeof(float) * x.storage_size(), cudaMemcpyHostToDevice), "copy");
  const int n = int(a.views().size());
  dim3 grid((d.max_pixels + 127) / 128, n);
  forward_kernel<<<grid, 128>>>(ray_grid(x), d.field, d.rays, d.offsets, n, d.images);
  check(cudaGetLastError(), "launch");
  check(cudaMemcpy(images, d.images, sizeof(float) * a.range_size(), cudaMemcpyDeviceToHost), "copy");
}

void backward(const Projector& a, const float* images, Field& x) {
  if (!available()) throw std::runtime_error("no CUDA device");
  DeviceSetup d;
  upload(a, x, d);
  check(cudaMemset(d.field, 0, sizeof(float) * x.storage_size()), "memset");
  check(cudaMemcpy(d.images, images, sizeof(float) * a.range_size(), cudaMemcpyHostToDevice), "copy");
  const int n = int(a.views().size());
  dim3 grid((d.max_pixels + 127) / 128, n);
  backward_kernel<<<grid, 128>>>(ray_grid(x), d.field, d.rays, d.offsets, n, d.images);
  check(cudaGetLastError(), "launch");
  check(cudaMemcpy(x.data(), d.field, sizeof(float) * x.storage_size(), cudaMemcpyDeviceToHost), "copy");
  x.zero_halo();
}

}  // namespace neb::gpu
