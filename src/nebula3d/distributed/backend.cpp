#include "nebula3d/distributed/backend.h"

#include <fmt/core.h>

#include "nebula3d/core/error.h"
#include "nebula3d/core/lanes.h"
#include "nebula3d/core/parallel.h"
#include "nebula3d/distributed/distributed_operator.h"
#include "nebula3d/gpu/cuda.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/volume_io.h"
#include "nebula3d/projectors/earth_columns.h"
#include "nebula3d/projectors/projection_operator.h"

namespace neb {

namespace {

// A on a CUDA device: the brick's rays and buffers live on the device for
// the operator's lifetime (gpu/cuda.h); each call moves x or the images.
class CudaOperator : public LinearOperator {
 public:
  CudaOperator(Projector p, int device) : p_(std::move(p)), device_(make_device(device)) {}
  std::int64_t range_size() const override { return p_.range_size(); }
  Field make_domain() const override { return Field(p_.geometry(), p_.brick()); }
  void apply(const Field& x, float* y) const override { device_->forward(x.data(), y); }
  void adjoint(const float* y, Field& x) const override {
    device_->backward(y, x.data());
    x.zero_halo();
  }

 private:
  std::unique_ptr<gpu::DeviceProjector> make_device(int device) const {
    std::vector<std::int64_t> offsets;
    for (std::size_t k = 0; k <= p_.views().size(); ++k)
      offsets.push_back(k < p_.views().size() ? p_.image_offset(int(k)) : p_.range_size());
    const Field layout = make_domain();  // the device buffers follow the host field's padded layout
    return std::make_unique<gpu::DeviceProjector>(ray_grid(layout), std::int64_t(layout.storage_size()),
                                                  p_.view_rays(), offsets, device);
  }
  Projector p_;
  std::unique_ptr<gpu::DeviceProjector> device_;
};

}  // namespace

Backend parse_backend(const std::string& text) {
  if (text == "auto") return Backend::automatic;
  if (text == "cpu") return Backend::cpu;
  if (text == "cuda") return Backend::cuda;
  fail("--backend must be auto, cpu or cuda, not '" + text + "'");
}

const char* backend_name(Backend b) {
  switch (b) {
    case Backend::automatic: return "auto";
    case Backend::cpu: return "cpu";
    case Backend::cuda: return "cuda";
  }
  return "?";
}

Backend resolve_backend(Backend b) {
  if (b == Backend::cpu) return b;
  const bool have = !gpu::devices().empty();
  if (b == Backend::automatic) return have ? Backend::cuda : Backend::cpu;
  require(gpu::compiled(), "--backend cuda: this build has no CUDA backend (rebuild with nvcc present, or use --backend cpu)");
  require(have, "--backend cuda: no CUDA device found (" + gpu::no_device_reason() + "); use --backend cpu or auto");
  return b;
}

Backend choose_backend(const std::string& text) { return resolve_backend(parse_backend(text)); }

std::unique_ptr<LinearOperator> make_brick_operator(const VolumeGeometry& g, const Box3& brick, std::vector<View> views,
                                                    Backend b, int device) {
  Projector p(g, brick, std::move(views));
  if (resolve_backend(b) == Backend::cuda) return std::make_unique<CudaOperator>(std::move(p), device);
  return std::make_unique<ProjectionOperator>(std::move(p));
}

std::unique_ptr<LinearOperator> make_operator(const VolumeGeometry& g, std::vector<View> views, Backend b,
                                              const Comm& comm) {
  const Backend r = resolve_backend(b);
  // One GPU per process, chosen by the process's rank in the whole run (not
  // in `comm`: the coarse levels run on a one-process comm on every rank).
  const int devices = r == Backend::cuda ? int(gpu::devices().size()) : 1;
  const int device = Comm::world().rank() % devices;
  return std::make_unique<DistributedOperator>(
      make_brick_operator(g, brick_of(g, comm.rank(), comm.size()), std::move(views), r, device), comm);
}

std::unique_ptr<LinearOperator> make_constraint_operator(const VolumeGeometry& g, std::vector<View> views, Backend b,
                                                         const Comm& comm) {
  if (views.size() == 1 && is_grid_earth_view(g, views[0]))
    return std::make_unique<DistributedOperator>(
        std::make_unique<EarthColumnOperator>(g, brick_of(g, comm.rank(), comm.size())), comm);
  return make_operator(g, std::move(views), b, comm);
}

std::vector<std::string> backend_report() {
  std::vector<std::string> lines;
  lines.push_back(fmt::format("cpu: {} lanes, {} threads", Lanes<CpuLanes>::width, thread_count()));
  if (!gpu::compiled()) {
    lines.push_back("cuda: not compiled (no nvcc at build time)");
  } else if (const auto ds = gpu::devices(); ds.empty()) {
    lines.push_back("cuda: compiled, no device (" + gpu::no_device_reason() + ")");
  } else {
    lines.push_back(fmt::format("cuda: compiled, {} device{}", ds.size(), ds.size() == 1 ? "" : "s"));
    for (const gpu::Device& d : ds)
      lines.push_back(fmt::format("  cuda:{} {}, {:.1f} GiB, compute capability {}.{}, {} multiprocessors", d.index,
                                  d.name, d.memory_bytes / 1073741824.0, d.major, d.minor, d.multiprocessors));
  }
  return lines;
}

std::vector<Image> project_volume(const Volume& v, const std::vector<View>& views, Backend backend) {
  const VolumeGeometry& g = v.geometry;
  const Projector layout(g, Box3::whole(g), views);
  const auto a = make_brick_operator(g, Box3::whole(g), views, backend);
  std::vector<Image> images;
  for (const View& view : views) images.emplace_back(view.width, view.height, v.channels);
  Field x(g, Box3::whole(g));
  std::vector<float> flat(std::size_t(layout.range_size()));
  for (int c = 0; c < v.channels; ++c) {
    x.from_dense(v.channel(c).data());
    a->apply(x, flat.data());
    for (std::size_t k = 0; k < views.size(); ++k)
      for (std::int64_t i = 0; i < views[k].pixel_count(); ++i)
        images[k].data[i * v.channels + c] = flat[layout.image_offset(int(k)) + i];
  }
  return images;
}

}  // namespace neb
