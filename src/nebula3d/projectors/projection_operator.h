// The projector of a view set as the solver's LinearOperator, on one process
// (solvers/operator.h knows no projector; this adapter is where they meet).
#pragma once
#include <utility>
#include <vector>

#include "nebula3d/projectors/projector.h"
#include "nebula3d/solvers/operator.h"

namespace neb {

class ProjectionOperator : public LinearOperator {
 public:
  explicit ProjectionOperator(Projector p) : p_(std::move(p)) {}
  std::int64_t range_size() const override { return p_.range_size(); }
  Field make_domain() const override { return Field(p_.geometry(), p_.brick()); }
  void apply(const Field& x, float* y) const override { p_.forward(x, y); }
  void adjoint(const float* y, Field& x) const override { p_.backward(y, x); }
  const Projector& projector() const { return p_; }

 private:
  Projector p_;
};

// One image per view of p, cut out of a flat range vector (e.g. A x).
inline ImageStack split_by_views(const Projector& p, const std::vector<float>& flat) {
  std::vector<std::int64_t> offsets;
  for (std::size_t k = 0; k <= p.views().size(); ++k) offsets.push_back(p.image_offset(int(k)));
  return ImageStack::split(offsets, flat);
}

}  // namespace neb
