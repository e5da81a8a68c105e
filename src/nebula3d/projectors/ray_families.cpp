#include "nebula3d/projectors/ray_families.h"

#include <cmath>

#include "nebula3d/projectors/projector.h"

namespace neb {

namespace {

// The one axis a vector lies along, or -1.
int lone_axis(const float v[3]) {
  int axis = -1;
  for (int a = 0; a < 3; ++a)
    if (v[a] != 0.0f) {
      if (axis >= 0) return -1;
      axis = a;
    }
  return axis;
}

// Whether rays moved by `along` (a whole number of cells along one axis, with
// `across`, the other image step, and the ray ⟂ that axis) share one walk.
bool translates(const float along[3], const float across[3], const float dir[3], int& axis) {
  axis = lone_axis(along);
  if (axis < 0) return false;
  const float m = along[axis];
  return m == std::nearbyint(m) && std::abs(m) <= 4096.0f && across[axis] == 0.0f && dir[axis] == 0.0f;
}

}  // namespace

FamilyPlan plan_families(const ViewRays& r) {
  FamilyPlan p;
  int by_rows = -1, by_columns = -1;
  const bool rows = translates(r.dv, r.du, r.dir, by_rows);
  const bool cols = translates(r.du, r.dv, r.dir, by_columns);
  if (!rows && !cols) return p;
  // Levels along x are contiguous in memory: prefer them.
  p.shared = true;
  p.columns = rows && !(cols && by_columns == 0 && by_rows != 0);
  p.axis = p.columns ? by_rows : by_columns;
  p.step = p.columns ? r.dv[p.axis] : r.du[p.axis];
  p.families = p.columns ? r.width : r.height;
  p.members = p.columns ? r.height : r.width;
  p.family_stride = p.columns ? 1 : r.width;
  p.member_stride = p.columns ? r.width : 1;
  for (int a = 0, n = 0; a < 3; ++a)
    if (a != p.axis) p.plane[n++] = a;
  return p;
}

void family_cells(const RayGrid& g, const ViewRays& r, const FamilyPlan& p, int f, std::vector<FamilyCell>& cells) {
  cells.clear();
  const float* across = p.columns ? r.du : r.dv;
  float o[3];
  for (int a = 0; a < 3; ++a) o[a] = r.origin[a] + float(f) * across[a];
  // Walk the family's ray in the lowest level only; its cells' storage
  // indices are then those of level 0.
  const int a = p.axis;
  RayGrid level = g;
  level.cell_hi[a] = g.cell_lo[a] + 1;
  o[a] = float(g.cell_lo[a]) + 0.5f;  // any point inside the level: the ray is ⟂ a
  const int u = p.plane[0], v = p.plane[1];
  walk_ray<float>(level, o, r.dir, [&](std::int64_t base, const CellSegment& s, bool) {
    const float pa0 = 1.0f - s.a[u], pb0 = 1.0f - s.b[u];
    const float qa0 = 1.0f - s.a[v], qb0 = 1.0f - s.b[v];
    cells.push_back({base,
                     {s.half * (pa0 * qa0 + pb0 * qb0), s.half * (s.a[u] * qa0 + s.b[u] * qb0),
                      s.half * (pa0 * s.a[v] + pb0 * s.b[v]), s.half * (s.a[u] * s.a[v] + s.b[u] * s.b[v])}});
  });
}

}  // namespace neb
