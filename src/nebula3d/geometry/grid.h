// Volume grid (CONTRACT §1) and bricks of it.
//
// A Field holds the samples of one brick, a box [lo, hi) of global voxel
// indices, inside a one-voxel halo of zeros. The halo makes the trilinear
// footprint explicit: the field of the brick's own samples vanishes one voxel
// beyond its outermost centres, exactly as CONTRACT §1 says of the whole
// volume, so the projector needs no bounds tests. Bricks that partition the
// volume therefore have projections that sum to the whole projection
// (tests/projector_test.cpp, BricksSumToWhole).
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "nebula3d/core/huge_pages.h"
#include "nebula3d/core/vec3.h"

namespace neb {

struct Index3 {
  int x = 0, y = 0, z = 0;
  int operator[](int a) const { return a == 0 ? x : (a == 1 ? y : z); }
  int& operator[](int a) { return a == 0 ? x : (a == 1 ? y : z); }
  bool operator==(const Index3& o) const { return x == o.x && y == o.y && z == o.z; }
};

// The global volume: sizes and voxel edge h.
struct VolumeGeometry {
  Index3 size{1, 1, 1};
  double voxel_size = 1.0;

  std::int64_t voxel_count() const { return std::int64_t(size.x) * size.y * size.z; }
  // World position of voxel (i, j, k)'s centre.
  Vec3 voxel_position(double i, double j, double k) const {
    return {(i - (size.x - 1) * 0.5) * voxel_size, (j - (size.y - 1) * 0.5) * voxel_size,
            (k - (size.z - 1) * 0.5) * voxel_size};
  }
  // Grid coordinates (voxel i at coordinate i) of a world point.
  Vec3 to_grid(Vec3 p) const {
    return {p.x / voxel_size + (size.x - 1) * 0.5, p.y / voxel_size + (size.y - 1) * 0.5,
            p.z / voxel_size + (size.z - 1) * 0.5};
  }
  bool operator==(const VolumeGeometry& o) const { return size == o.size && voxel_size == o.voxel_size; }
};

// Box of global voxel indices [lo, hi).
struct Box3 {
  Index3 lo, hi;
  Index3 extent() const { return {hi.x - lo.x, hi.y - lo.y, hi.z - lo.z}; }
  std::int64_t count() const {
    auto e = extent();
    return std::int64_t(e.x) * e.y * e.z;
  }
  static Box3 whole(const VolumeGeometry& g) { return {{0, 0, 0}, g.size}; }
};

// Samples of one brick with a zero halo of one voxel.
class Field {
 public:
  Field() = default;
  Field(const VolumeGeometry& g, const Box3& box);

  const VolumeGeometry& geometry() const { return geometry_; }
  const Box3& box() const { return box_; }
  // Padded extents and strides.
  Index3 padded_extent() const { return padded_; }
  std::int64_t stride_y() const { return padded_.x; }
  std::int64_t stride_z() const { return std::int64_t(padded_.x) * padded_.y; }
  // Storage index of global voxel (i, j, k); the halo is lo-1 and hi.
  std::int64_t index(int i, int j, int k) const {
    return (i - box_.lo.x + 1) + stride_y() * (j - box_.lo.y + 1) + stride_z() * (k - box_.lo.z + 1);
  }
  float& at(int i, int j, int k) { return data_[index(i, j, k)]; }
  float at(int i, int j, int k) const { return data_[index(i, j, k)]; }

  float* data() { return data_.data(); }
  const float* data() const { return data_.data(); }
  std::size_t storage_size() const { return data_.size(); }

  void fill(float v);   // interior only; the halo stays zero
  void zero_halo();
  // Dense copies in CONTRACT memory order (x fastest) over the brick's box.
  std::vector<float> to_dense() const;
  void from_dense(const float* dense);  // dense over box()

 private:
  VolumeGeometry geometry_;
  Box3 box_;
  Index3 padded_;
  std::vector<float, HugePageAllocator<float>> data_;
};

// Visits the interior voxels of a field row by row: body(i_lo, i_hi, j, k, row)
// where row points at voxel (i_lo, j, k). Used by element-wise kernels that need
// voxel coordinates (regularisation weights, phantoms).
template <class Body>
void for_each_row(const Field& f, Body&& body);

}  // namespace neb

#include "nebula3d/geometry/grid_inl.h"
