#include "nebula3d/projectors/ray_families.h"

#include <algorithm>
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

namespace {

// One cell of the walk: its local in-plane coordinates and corner weights,
// corner (α, β) at w[α + 2β].
struct Cell {
  int u, v;
  float w[4];
};

// Sums of the corner weights per sample along one row (fixed v) of the plane.
struct Row {
  std::vector<float> w;
  int lo = 1 << 30, hi = -1;
  void add(int u, float x) {
    w[u] += x;
    lo = std::min(lo, u);
    hi = std::max(hi, u);
  }
};

}  // namespace

void family_taps(const RayGrid& g, const ViewRays& r, const FamilyPlan& p, int f, std::vector<FamilyTap>& taps) {
  thread_local std::vector<Cell> cells;
  thread_local Row rows[2];
  cells.clear();
  taps.clear();
  const int a = p.axis, u = p.plane[0], v = p.plane[1];
  const std::int64_t sa = g.stride[a], su = g.stride[u], sv = g.stride[v];
  const std::int64_t level0 = std::int64_t(g.cell_lo[a] - g.origin[a]) * sa;

  const float* across = p.columns ? r.du : r.dv;
  float o[3];
  for (int k = 0; k < 3; ++k) o[k] = r.origin[k] + float(f) * across[k];
  // Walk the family's ray in the lowest level only (any point inside it
  // will do: the ray is ⟂ a).
  RayGrid level = g;
  level.cell_hi[a] = g.cell_lo[a] + 1;
  o[a] = float(g.cell_lo[a]) + 0.5f;
  std::int64_t last = 0;
  walk_ray<float>(level, o, r.dir, [&](std::int64_t base, const CellSegment& s, bool) {
    // A cell follows the last by a step along u, v or both (where the ray
    // passes through an edge, the walk skips the zero-length cell between):
    // step = Δu·su + Δv·sv with |Δu·su| < sv/2, so Δv is step/sv rounded.
    Cell c;
    if (cells.empty()) {
      const std::int64_t rem = base - level0;
      c.u = int((rem % sv) / su);
      c.v = int(rem / sv);
    } else {
      c = cells.back();
      const std::int64_t step = base - last;
      const std::int64_t dv = step >= 0 ? (step + sv / 2) / sv : -((sv / 2 - step) / sv);
      c.u += int((step - dv * sv) / su);
      c.v += int(dv);
    }
    last = base;
    const float pa0 = 1.0f - s.a[u], pb0 = 1.0f - s.b[u];
    const float qa0 = 1.0f - s.a[v], qb0 = 1.0f - s.b[v];
    c.w[0] = s.half * (pa0 * qa0 + pb0 * qb0);
    c.w[1] = s.half * (s.a[u] * qa0 + s.b[u] * qb0);
    c.w[2] = s.half * (pa0 * s.a[v] + pb0 * s.b[v]);
    c.w[3] = s.half * (s.a[u] * s.a[v] + s.b[u] * s.b[v]);
    cells.push_back(c);
  });
  if (cells.empty()) return;

  // Sum the weights row by row: in order of v, the cells of row v add to
  // sample rows v and v + 1 only.
  const int top = g.cell_hi[u] - g.origin[u];  // the row's last sample
  for (Row& row : rows) row.w.assign(std::size_t(top) + 1, 0.0f);
  auto flush = [&](Row& row, int v_row) {
    const std::int64_t at = level0 + std::int64_t(v_row) * sv;
    for (int x = row.lo; x <= row.hi;) {
      if (sa == 1) {  // single samples (the levels are contiguous)
        if (row.w[x] != 0.0f) taps.push_back({at + x * su, {row.w[x], 0.0f}});
        ++x;
      } else if (x < row.hi) {  // pairs along u (= x, su = 1)
        taps.push_back({at + x, {row.w[x], row.w[x + 1]}});
        x += 2;
      } else {  // an odd sample at the end: pair it with a neighbour inside the row
        taps.push_back(x < top ? FamilyTap{at + x, {row.w[x], 0.0f}} : FamilyTap{at + x - 1, {0.0f, row.w[x]}});
        ++x;
      }
    }
    if (row.hi >= row.lo) std::fill(row.w.begin() + row.lo, row.w.begin() + row.hi + 1, 0.0f);
    row.lo = 1 << 30;
    row.hi = -1;
  };
  const bool reverse = r.dir[v] < 0.0f;
  const int n = int(cells.size());
  int current = cells[reverse ? n - 1 : 0].v;
  for (int i = 0; i < n; ++i) {
    const Cell& c = cells[reverse ? n - 1 - i : i];
    while (c.v > current) {
      flush(rows[0], current);
      std::swap(rows[0], rows[1]);
      ++current;
    }
    rows[0].add(c.u, c.w[0]);
    rows[0].add(c.u + 1, c.w[1]);
    rows[1].add(c.u, c.w[2]);
    rows[1].add(c.u + 1, c.w[3]);
  }
  flush(rows[0], current);
  flush(rows[1], current + 1);
}

}  // namespace neb
