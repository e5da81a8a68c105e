// GPU launches of the write-once kernels (STYLE principles 1–2): the
// projector's forward and backward (projectors/projector.h) and the render
// (projectors/render_kernel.h), one thread per pixel, lane type float.
// Test: tests/backend_test.cpp (GPU equals CPU to 1e-5; skipped without a GPU).
#include <cuda_runtime.h>

#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

#include "nebula3d/gpu/cuda.h"
#include "nebula3d/projectors/projector.h"
#include "nebula3d/projectors/render_kernel.h"

namespace neb::gpu {

namespace {

void check(cudaError_t e, const char* what) {
  if (e != cudaSuccess) throw std::runtime_error(std::string("CUDA ") + what + ": " + cudaGetErrorString(e));
}

constexpr int kBlock = 128;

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

__global__ void render_kernel(RenderRays r, RayGrid g, const float* field, float* image) {
  const long long p = (long long)blockIdx.x * blockDim.x + threadIdx.x;
  if (p >= (long long)r.width * r.height) return;
  float o[3], d[3], t_min;
  float sum = 0;
  if (camera_ray(r, int(p % r.width), int(p / r.width), o, d, t_min))
    sum = emission_absorption<float>(g, field, o, d, t_min, true, r.h, r.kappa);
  image[p] = sum;
}

template <class T>
struct DeviceArray {
  T* p = nullptr;
  std::size_t n = 0;
  void allocate(std::size_t count) {
    n = count;
    check(cudaMalloc(&p, sizeof(T) * std::max<std::size_t>(1, count)), "malloc");
  }
  ~DeviceArray() { cudaFree(p); }
  void upload(const T* host) { check(cudaMemcpy(p, host, sizeof(T) * n, cudaMemcpyHostToDevice), "copy to device"); }
  void download(T* host) const {
    check(cudaMemcpy(host, p, sizeof(T) * n, cudaMemcpyDeviceToHost), "copy from device");
  }
};

}  // namespace

bool compiled() { return true; }

std::vector<Device> devices() {
  int count = 0;
  std::vector<Device> out;
  if (cudaGetDeviceCount(&count) != cudaSuccess) return out;
  for (int i = 0; i < count; ++i) {
    cudaDeviceProp p{};
    if (cudaGetDeviceProperties(&p, i) != cudaSuccess) continue;
    out.push_back({i, p.name, std::uint64_t(p.totalGlobalMem), p.major, p.minor, p.multiProcessorCount});
  }
  return out;
}

std::string no_device_reason() {
  int count = 0;
  const cudaError_t e = cudaGetDeviceCount(&count);
  if (e != cudaSuccess) return cudaGetErrorString(e);
  return count == 0 ? "no CUDA device" : "";
}

struct DeviceProjector::State {
  int device = 0;
  RayGrid grid;
  int views = 0, max_pixels = 0;
  DeviceArray<ViewRays> rays;
  DeviceArray<long long> offsets;
  DeviceArray<float> field, images;
};

DeviceProjector::DeviceProjector(const RayGrid& grid, std::int64_t field_size, const std::vector<ViewRays>& rays,
                                 const std::vector<std::int64_t>& offsets, int device)
    : s_(std::make_unique<State>()) {
  check(cudaSetDevice(device), "set device");
  s_->device = device;
  s_->grid = grid;
  s_->views = int(rays.size());
  for (const ViewRays& r : rays) s_->max_pixels = std::max(s_->max_pixels, r.width * r.height);
  s_->rays.allocate(rays.size());
  s_->rays.upload(rays.data());
  const std::vector<long long> off(offsets.begin(), offsets.end());
  s_->offsets.allocate(off.size());
  s_->offsets.upload(off.data());
  s_->field.allocate(std::size_t(field_size));
  s_->images.allocate(std::size_t(offsets.back()));
}

DeviceProjector::~DeviceProjector() = default;

void DeviceProjector::forward(const float* field, float* images) const {
  check(cudaSetDevice(s_->device), "set device");
  s_->field.upload(field);
  const dim3 grid((s_->max_pixels + kBlock - 1) / kBlock, s_->views);
  forward_kernel<<<grid, kBlock>>>(s_->grid, s_->field.p, s_->rays.p, s_->offsets.p, s_->views, s_->images.p);
  check(cudaGetLastError(), "forward launch");
  s_->images.download(images);
}

void DeviceProjector::backward(const float* images, float* field) const {
  check(cudaSetDevice(s_->device), "set device");
  check(cudaMemset(s_->field.p, 0, sizeof(float) * s_->field.n), "memset");
  s_->images.upload(images);
  const dim3 grid((s_->max_pixels + kBlock - 1) / kBlock, s_->views);
  backward_kernel<<<grid, kBlock>>>(s_->grid, s_->field.p, s_->rays.p, s_->offsets.p, s_->views, s_->images.p);
  check(cudaGetLastError(), "backward launch");
  s_->field.download(field);
}

void render(const RenderRays& rays, const RayGrid& grid, const float* field, std::int64_t field_size, float* image,
            int device) {
  check(cudaSetDevice(device), "set device");
  DeviceArray<float> f, img;
  f.allocate(std::size_t(field_size));
  f.upload(field);
  img.allocate(std::size_t(rays.width) * rays.height);
  const long long pixels = (long long)rays.width * rays.height;
  render_kernel<<<unsigned((pixels + kBlock - 1) / kBlock), kBlock>>>(rays, grid, f.p, img.p);
  check(cudaGetLastError(), "render launch");
  img.download(image);
}

}  // namespace neb::gpu
