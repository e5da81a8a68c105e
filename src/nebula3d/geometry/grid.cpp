#include "nebula3d/geometry/grid.h"

#include <algorithm>

#include "nebula3d/core/error.h"

namespace neb {

Field::Field(const VolumeGeometry& g, const Box3& box) : geometry_(g), box_(box) {
  const auto e = box.extent();
  require(e.x > 0 && e.y > 0 && e.z > 0, "empty brick");
  padded_ = {e.x + 2, e.y + 2, e.z + 2};
  data_.assign(std::size_t(padded_.x) * padded_.y * padded_.z, 0.0f);
}

void Field::fill(float v) {
  for_each_row(*this, [&](int i0, int i1, int, int, std::int64_t row) {
    std::fill(data_.data() + row, data_.data() + row + (i1 - i0), v);
  });
}

void Field::zero_halo() {
  const std::int64_t sy = stride_y(), sz = stride_z();
  const int px = padded_.x, py = padded_.y, pz = padded_.z;
  for (int k = 0; k < pz; ++k)
    for (int j = 0; j < py; ++j) {
      float* row = data_.data() + k * sz + j * sy;
      if (k == 0 || k == pz - 1 || j == 0 || j == py - 1) {
        std::fill(row, row + px, 0.0f);
      } else {
        row[0] = 0.0f;
        row[px - 1] = 0.0f;
      }
    }
}

std::vector<float> Field::to_dense() const {
  const auto e = box_.extent();
  std::vector<float> out(std::size_t(box_.count()));
  for_each_row(*this, [&](int i0, int i1, int j, int k, std::int64_t row) {
    std::copy(data_.data() + row, data_.data() + row + (i1 - i0),
              out.data() + (std::size_t(k - box_.lo.z) * e.y + (j - box_.lo.y)) * e.x);
  });
  return out;
}

void Field::from_dense(const float* dense) {
  const auto e = box_.extent();
  for_each_row(*this, [&](int i0, int i1, int j, int k, std::int64_t row) {
    const float* src = dense + (std::size_t(k - box_.lo.z) * e.y + (j - box_.lo.y)) * e.x;
    std::copy(src, src + (i1 - i0), data_.data() + row);
  });
}

}  // namespace neb
