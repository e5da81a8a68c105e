#pragma once
#include "nebula3d/core/parallel.h"

namespace neb {

template <class Body>
void for_each_row(const Field& f, Body&& body) {
  const Box3 b = f.box();
  const auto e = b.extent();
  parallel_for(std::int64_t(e.z) * e.y, [&](std::int64_t r) {
    const int k = b.lo.z + int(r / e.y), j = b.lo.y + int(r % e.y);
    body(b.lo.x, b.hi.x, j, k, f.index(b.lo.x, j, k));
  }, 16);
}

}  // namespace neb
