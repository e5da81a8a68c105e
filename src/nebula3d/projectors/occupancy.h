// Empty-space skipping for the forward walks (projector, renderer): blocks of
// kBlock³ cells whose corner samples are all zero contribute exactly nothing
// to a line integral, so a ray need only be walked from the first occupied
// block it meets to the last. The span is found by a coarse Amanatides–Woo
// walk over the blocks from each end of the ray; inside the span every cell
// is walked as before, so the result is bit for bit what the full walk gives
// up to the order of additions of zeros. Nebulae (and phantoms such as the
// shell) are mostly empty around the object; for a dense volume the coarse
// walk stops at its first block and costs nothing measurable.
// Test: tests/projector_test.cpp (SparseVolumesSkipEmptySpaceExactly).
#pragma once
#include <cstdint>
#include <vector>

#include "nebula3d/geometry/grid.h"
#include "nebula3d/projectors/ray_walk.h"

namespace neb {

class Occupancy {
 public:
  static constexpr int kBlock = 8;
  // Blocks over the cells of g (a RayGrid of f, see ray_grid).
  Occupancy(const Field& f, const RayGrid& g);

  bool all_occupied() const { return occupied_count_ == std::int64_t(full_.size()); }
  // [t_a, t_b] holds every t at which the ray o + t·d (grid units) is inside
  // an occupied block (with a small margin); false when there is none.
  bool span(const float o[3], const float d[3], float& t_a, float& t_b) const { return span(full_, 0, o, d, t_a, t_b); }
  // The same for every ray parallel to o + t·d and closer to it than one
  // block: a ray within kBlock of a point of an occupied block is in that
  // block or a neighbour, so the span over the blocks dilated by one holds
  // the spans of all such rays (the walk also starts and ends up to a block
  // outside the grid, where such a ray may still be near a boundary block).
  // One walk then serves a packet of rays.
  bool span_near(const float o[3], const float d[3], float& t_a, float& t_b) const {
    return span(near_, kBlock, o, d, t_a, t_b);
  }

 private:
  using Grid = std::vector<std::uint8_t>;
  bool span(const Grid& grid, int pad, const float o[3], const float d[3], float& t_a, float& t_b) const;
  // The t at which the ray, walked forward from t0, enters its first
  // occupied block of grid; +∞ if none before t1.
  float first_hit(const Grid& grid, const float o[3], const float d[3], float t0, float t1) const;

  int lo_[3], hi_[3], n_[3];
  Grid full_, near_;
  std::int64_t occupied_count_ = 0;
};

}  // namespace neb
