#include "nebula3d/solvers/fista.h"

#include <chrono>
#include <csignal>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>

#include <opencv2/imgproc.hpp>

#include "nebula3d/core/error.h"
#include "nebula3d/core/interrupt.h"
#include "nebula3d/core/parallel.h"
#include "nebula3d/io/atomic_file.h"

namespace neb {

std::vector<float> ImageStack::flatten() const {
  std::vector<float> out(std::size_t(this->size()), 0.0f);
  for (std::size_t k = 0; k < images.size(); ++k)
    std::copy(images[k]->begin(), images[k]->end(), out.begin() + offsets[k]);
  return out;
}

ImageStack ImageStack::split(const std::vector<std::int64_t>& offsets, const std::vector<float>& flat) {
  ImageStack s;
  s.offsets.push_back(0);
  for (std::size_t k = 0; k + 1 < offsets.size(); ++k) {
    s.images.push_back(std::make_shared<std::vector<float>>(flat.begin() + offsets[k], flat.begin() + offsets[k + 1]));
    s.offsets.push_back(offsets[k + 1] - offsets[0]);
  }
  return s;
}

namespace {

double dot(const float* a, const float* b, std::int64_t n) {
  return parallel_sum(n, [&](std::int64_t i) { return double(a[i]) * b[i]; });
}

// Fields share one layout; their halos are zero, so storage-wide sums equal
// interior sums.
double dot(const LinearOperator& a, const Field& x, const Field& y) {
  return a.sum_domain(dot(x.data(), y.data(), std::int64_t(x.storage_size())));
}

double residual_norm2(const float* ax, const ImageStack& b) {
  double s = 0;
  for (std::size_t k = 0; k < b.images.size(); ++k) {
    const float* bk = b.images[k]->data();
    const float* ak = ax + b.offsets[k];
    const std::int64_t n = b.offsets[k + 1] - b.offsets[k];
    s += parallel_sum(n, [&](std::int64_t i) {
      const double r = double(ak[i]) - bk[i];
      return r * r;
    });
  }
  return s;
}

// ---- Checkpoints: header, then x_i and x_{i−1} (interior storage) ----
struct CheckpointHeader {
  char magic[8] = {'N', 'E', 'B', 'C', 'K', 'P', 'T', '1'};
  std::uint64_t problem_id = 0;
  std::uint64_t floats = 0;
  std::int32_t iteration = 0;
  std::int32_t pad = 0;
  double t = 1, lipschitz = 0, objective = 0;
};

void save_checkpoint(const std::string& path, const CheckpointHeader& h, const Field& x, const Field& xp) {
  write_atomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out.write(reinterpret_cast<const char*>(&h), sizeof h);
    out.write(reinterpret_cast<const char*>(x.data()), std::streamsize(x.storage_size() * sizeof(float)));
    out.write(reinterpret_cast<const char*>(xp.data()), std::streamsize(xp.storage_size() * sizeof(float)));
    out.close();
    require(bool(out), "cannot write checkpoint '" + path + "'");
  });
}

bool load_checkpoint(const std::string& path, std::uint64_t problem_id, CheckpointHeader& h, Field& x, Field& xp) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  in.read(reinterpret_cast<char*>(&h), sizeof h);
  require(bool(in) && std::memcmp(h.magic, "NEBCKPT1", 8) == 0, "'" + path + "' is not a nebula3d checkpoint");
  require(h.problem_id == problem_id && h.floats == x.storage_size(),
          "checkpoint '" + path + "' belongs to a different problem (other input, views or parameters)");
  in.read(reinterpret_cast<char*>(x.data()), std::streamsize(x.storage_size() * sizeof(float)));
  in.read(reinterpret_cast<char*>(xp.data()), std::streamsize(xp.storage_size() * sizeof(float)));
  require(bool(in), "checkpoint '" + path + "' is truncated");
  return true;
}

}  // namespace

std::uint64_t fista_memory_bytes(std::int64_t domain_floats, std::int64_t range_floats, std::int64_t data_floats,
                                 std::int64_t constraint_floats) {
  return 4ull * (3ull * domain_floats + 3ull * range_floats + data_floats + 3ull * constraint_floats);
}

double largest_eigenvalue(const LinearOperator& a, int max_iterations, double tolerance, double extrapolated,
                          Field* vector, double expected) {
  Field v = a.make_domain(), w = a.make_domain();
  const bool warm = vector && vector->storage_size() == v.storage_size() && dot(a, *vector, *vector) > 0;
  if (warm) {
    v = *vector;
    v.zero_halo();  // the halo is not part of the domain (a prolonged vector may carry values there)
  }
  // Deterministic positive start (every process, every run): AᵀA's top
  // eigenvector is non-negative, so a positive start cannot be orthogonal to it.
  std::uint64_t state = 0x9E3779B97F4A7C15ull;
  const Box3 box = v.box();
  for (int k = box.lo.z; k < (warm ? box.lo.z : box.hi.z); ++k)
    for (int j = box.lo.y; j < box.hi.y; ++j)
      for (int i = box.lo.x; i < box.hi.x; ++i) {
        std::uint64_t h = state ^ (std::uint64_t(i) * 73856093u) ^ (std::uint64_t(j) * 19349663u) ^
                          (std::uint64_t(k) * 83492791u);
        h ^= h >> 33;
        h *= 0xff51afd7ed558ccdull;
        h ^= h >> 33;
        v.at(i, j, k) = 0.5f + float(h % 1000) / 2000.0f;
      }
  std::vector<float> av(std::size_t(a.range_size()));
  double lambda = 0, last_delta = 0;
  double nv = std::sqrt(dot(a, v, v));
  for (int it = 0; it < max_iterations; ++it) {
    const float s = float(1.0 / nv);
    for (std::size_t i = 0; i < v.storage_size(); ++i) v.data()[i] *= s;
    a.apply(v, av.data());
    if (warm && it == 0 && expected > 0) {
      // From a coarser level's eigenvector (prolonged) the first Rayleigh
      // quotient vᵀAᵀAv = ‖Av‖² is already within a few 0.1 % of λmax (the
      // error of a Rayleigh quotient is quadratic in the vector's); when it
      // agrees with the coarse level's prediction to 2 % it ends the
      // iteration, and the adjoint that would make the next iterate is not
      // needed (the range is whole on every process: no reduction). At 128³
      // × 128 views that saves one back projection: M27's 128³ power
      // iteration 1.63 → 0.69 s.
      const double q = dot(av.data(), av.data(), a.range_size());
      if (std::abs(q - expected) <= 0.02 * expected) {
        lambda = q;
        break;
      }
    }
    a.adjoint(av.data(), w);
    const double next = dot(a, v, w);  // Rayleigh quotient vᵀAᵀAv with ‖v‖ = 1
    std::swap(v, w);
    nv = std::sqrt(dot(a, v, v));
    if (nv == 0) return 0;
    // The Rayleigh quotients of a PSD operator's power iterates rise
    // monotonically to λmax, their increases shrinking about geometrically
    // (by r ≈ (λ₂/λ₁)²). So besides a small increase, stop when the rest of
    // the geometric series, δ·r/(1 − r), is below `extrapolated`·λ: the
    // caller's margin (5 %) then still covers the shortfall.
    const double delta = next - lambda;
    // From a warm start that missed the prediction (or had none), two
    // quotients that agree to 0.3 % end it. The caller's 5 % margin covers
    // the rest.
    bool done = it > (warm ? 0 : 2) && std::abs(delta) <= (warm ? std::max(tolerance, 3e-3) : tolerance) * next;
    if (it > 2 && delta > 0 && last_delta > 0) {
      const double r = delta / last_delta;
      done = done || (r < 0.9 && delta * r / (1 - r) <= extrapolated * next);
    }
    last_delta = delta;
    lambda = next;
    if (done) break;
  }
  if (vector) *vector = std::move(v);
  return lambda;
}

std::vector<std::uint8_t> ball_mask(const Field& x, double radius) {
  std::vector<std::uint8_t> inside(x.storage_size(), 0);
  const VolumeGeometry& g = x.geometry();
  for_each_row(x, [&](int i0, int i1, int j, int k, std::int64_t at) {
    for (int i = i0; i < i1; ++i) inside[at + i - i0] = norm(g.voxel_position(i, j, k)) <= radius;
  });
  return inside;
}

std::vector<std::uint8_t> ball_taper(const Field& x, double radius, const AxialOutline& outline) {
  std::vector<std::uint8_t> taper(x.storage_size(), 0);
  const VolumeGeometry& g = x.geometry();
  const double r2 = radius * radius;
  for_each_row(x, [&](int i0, int i1, int j, int k, std::int64_t at) {
    for (int i = i0; i < i1; ++i) {
      const Vec3 p = g.voxel_position(i, j, k);
      double q = dot(p, p) / r2;
      if (!outline.empty() && q <= 1) {
        double rho2 = 0;
        const double limit = outline.radius_at(p, &rho2);
        q = limit > 0 ? std::max(q, rho2 / (limit * limit)) : 2.0;
      }
      if (q <= 1) taper[at + i - i0] = std::uint8_t(std::max(1.0, std::round(255 * (1 - q))));
    }
  });
  return taper;
}

double enforce_constraint(const EqualityConstraint& con, Field& x, Field& work, int inner, int cg_steps) {
  require(con.weight_power == 1 || con.weight_power == 2, "the constraint's weight power must be 1 or 2");
  const LinearOperator& bop = *con.op;
  const std::int64_t n = bop.range_size();
  const std::int64_t m = std::int64_t(x.storage_size());
  std::vector<float> r(n), p(n), q(n), z(n);
  const double cnorm = std::sqrt(dot(con.data.data(), con.data.data(), n));
  if (cnorm == 0) return 0;
  // The support ball as a taper (ball_taper; empty: ε everywhere): ε is
  // zero outside it, where a voxel that holds nothing stays empty (a ray's
  // residual would otherwise spread along the whole ray, e.g. a line through
  // a star, out of the nebula), and falls as 1 − r²/R² inside it, so that the
  // part of a ray's residual that ε places fades toward the ball's edge
  // instead of ending there: a band with hard ends, and the square-edged
  // haze where the ball meets the cube, in the novel views (issue #23 items
  // 4 and 5; NGC 3132's worst clutter 0.46 → 0.34 % and its Earth error
  // 0.0048 → 0.0028, docs/gallery.md). Within an axial nebula's revolved
  // outline too (EqualityConstraint::support_outline): at an elongated
  // nebula's waist the ball is far deeper than the nebula is wide (IC 4406's
  // clutter beyond its Earth view's 0.028 → 0.000 %, docs/gallery.md "The
  // outline revolved"). One byte a voxel, made once per call that takes steps
  // (or once for the calls that share EqualityConstraint::taper).
  const bool tapered = con.support_radius > 0 && inner > 0;
  std::vector<std::uint8_t> own;  // without a shared taper; stays empty when untapered
  std::vector<std::uint8_t>& taper = con.taper ? *con.taper : own;
  if (tapered && taper.size() != x.storage_size()) taper = ball_taper(x, con.support_radius, con.support_outline);
  const std::vector<std::uint8_t>& inside = tapered ? taper : own;
  // The depth prior's factor per storage slice (halo slices included).
  std::vector<float> depth;
  if (con.depth_tilt != 0 && inner > 0) {
    const VolumeGeometry& g = x.geometry();
    const double radius = con.support_radius > 0 ? con.support_radius : 0.5 * g.size.z * g.voxel_size;
    for (int ks = 0; ks < x.padded_extent().z; ++ks)
      depth.push_back(float(std::exp(con.depth_tilt * g.voxel_position(0, 0, ks - 1 + x.box().lo.z).z / radius)));
  }
  auto residual = [&] {
    bop.apply(x, r.data());
    for (std::int64_t i = 0; i < n; ++i) r[i] = con.data[i] - r[i];
    return std::sqrt(dot(r.data(), r.data(), n)) / cnorm;
  };
  double rel = residual();
  std::vector<std::uint8_t> takes;  // weight_power 2: per voxel, whether the correction takes away
  for (int it = 0; it < inner && rel > 0; ++it) {
    // Projection onto {Bx = c} in the metric of D⁻¹, D = diag(x + ε) (or
    // x²/x̄ + ε, EqualityConstraint::weight_power):
    //     x ← x + D Bᵀ z,   (B D Bᵀ) z = c − Bx,
    // with z from a few conjugate-gradient steps in image space (B D Bᵀ is
    // symmetric positive semi-definite). Weighting the correction by x keeps
    // negative corrections where the emission is, so that the projection onto
    // x ≥ 0 that follows undoes little of it; ε (a fraction of the mean of x)
    // lets empty regions take emission. BBᵀ ≠ I for a real projector, hence CG
    // rather than the paper's x + Bᵀ(c − Bx).
    const float* xd = x.data();
    const auto [sum, support] =
        parallel_sum2(m, [&](std::int64_t i) { return std::pair{double(xd[i]), xd[i] > 0 ? 1.0 : 0.0}; });
    double totals[2] = {bop.sum_domain(sum), bop.sum_domain(support)};
    const float mean_x = totals[1] > 0 ? float(totals[0] / totals[1]) : 1.0f;
    const float eps = totals[1] > 0 ? 0.1f * mean_x : 1.0f;
    const float gather = con.weight_power == 2 && mean_x > 0 ? 1.0f / mean_x : 0.0f;
    const std::uint8_t* in_ball = inside.empty() ? nullptr : inside.data();
    const float* tilt = depth.empty() ? nullptr : depth.data();
    const std::int64_t slice = x.stride_z();
    if (gather > 0 && it == 0) {
      // Where the correction takes away (Bᵀr < 0: the photograph is darker
      // than x along the voxel's rays) the metric is x³/x̄²: the loss comes
      // off the brightest crossing (a shell's cap) instead of thinning the
      // whole chord, which side views show as a dark band. It cannot grow
      // spikes, as the cube did where it adds (docs/gallery.md "Gathered on
      // the shells"). It clamps more, which the exact projection of the
      // Earth view's columns absorbs (docs/gallery.md "The Earth view
      // projected exactly"). The sign is taken once per call: one metric per
      // call. Test: solver_test Constraint.CorrectionThatTakesAway*.
      takes.resize(std::size_t(m));
      bop.adjoint(r.data(), work);
      const float* a = work.data();
      parallel_for_static(m, [&](std::int64_t i) { takes[std::size_t(i)] = a[i] < 0; });
    }
    // `cubed`: x³/x̄² + ε wherever the correction goes (the residual's fine
    // part, EqualityConstraint::fine_sigma).
    auto weight = [&](std::int64_t i, bool cubed = false) {
      const float v = gather > 0 ? xd[i] * xd[i] * gather * (cubed || takes[std::size_t(i)] ? xd[i] * gather : 1.0f) : xd[i];
      const float w = v + (in_ball ? eps * (1.0f / 255) * float(in_ball[i]) : eps);
      return tilt ? w * tilt[i / slice] : w;
    };
    auto apply_bdbt = [&](const std::vector<float>& in, std::vector<float>& out) {
      bop.adjoint(in.data(), work);
      float* w = work.data();
      parallel_for_static(m, [&](std::int64_t i) { w[i] *= weight(i); });
      work.zero_halo();
      bop.apply(work, out.data());
    };
    // Where B D Bᵀ is diagonal (B's rows disjoint, e.g. the grid-aligned
    // Earth view, projectors/earth_columns.h) the system is solved exactly:
    // z = r / diag(B D Bᵀ), the whole projection in one step.
    {
      float* w = work.data();
      parallel_for_static(m, [&](std::int64_t i) { w[i] = weight(i); });
      work.zero_halo();
    }
    // Where B's rows are disjoint (the Earth view's columns, in one process
    // or over MPI slabs), the projection onto {Bx = c, x ≥ 0} in this metric
    // is solved exactly, per column (LinearOperator::project_nonnegative): the
    // clamping at zero no longer leaves part of a step for the next one, and
    // one step is the whole projection (what remains is rounding).
    const int width = x.geometry().size.x, height = x.geometry().size.y;
    const bool split = con.fine_sigma > 0 && gather > 0 && n == std::int64_t(width) * height;
    if (split) {
      // The smooth part first, in the metric above; then what is left of
      // r (its fine part, recomputed as c − Bx) in x³/x̄² + ε
      // (EqualityConstraint::fine_sigma). Where r = 0 (the pixels a mask
      // leaves out, and dark sky over empty columns) the smooth part is 0
      // too: the blur does not carry the rest there.
      cv::Mat rm(height, width, CV_32F, r.data()), smooth;
      cv::GaussianBlur(rm, smooth, cv::Size(0, 0), con.fine_sigma, con.fine_sigma, cv::BORDER_REFLECT);
      const float* blurred = smooth.ptr<float>();  // continuous: GaussianBlur allocates it whole
      std::vector<float> coarse(static_cast<std::size_t>(n));
      for (std::int64_t i = 0; i < n; ++i) coarse[i] = r[i] != 0 ? blurred[i] : 0.0f;
      if (bop.project_nonnegative(work, coarse.data(), x, nullptr)) {
        x.zero_halo();
        residual();
        float* w = work.data();
        parallel_for_static(m, [&](std::int64_t i) { w[i] = weight(i, true); });
        work.zero_halo();
      }
    }
    if (bop.project_nonnegative(work, r.data(), x, nullptr)) {
      x.zero_halo();
      rel = residual();
      break;
    }
    const bool exact = bop.normal_diagonal(work, q.data());
    if (exact) {
      for (std::int64_t i = 0; i < n; ++i) z[i] = q[i] > 0 ? r[i] / q[i] : 0.0f;
    } else {
      std::fill(z.begin(), z.end(), 0.0f);
      std::copy(r.begin(), r.end(), p.begin());
    }
    double rr = exact ? 0.0 : dot(r.data(), r.data(), n);
    for (int s = 0; s < cg_steps && rr > 0; ++s) {
      apply_bdbt(p, q);
      const double pq = dot(p.data(), q.data(), n);
      if (!(pq > 0)) break;
      const float alpha = float(rr / pq);
      for (std::int64_t i = 0; i < n; ++i) {
        z[i] += alpha * p[i];
        r[i] -= alpha * q[i];
      }
      const double rr_next = dot(r.data(), r.data(), n);
      const float beta = float(rr_next / rr);
      for (std::int64_t i = 0; i < n; ++i) p[i] = r[i] + beta * p[i];
      rr = rr_next;
    }
    // x ← max(x + D Bᵀ z, 0): the projection onto the non-negative set.
    bop.adjoint(z.data(), work);
    float* xw = x.data();
    const float* w = work.data();
    parallel_for_static(m, [&](std::int64_t i) { xw[i] = std::max(xw[i] + weight(i) * w[i], 0.0f); });
    x.zero_halo();
    rel = residual();
  }
  return rel;
}

namespace {

using clock = std::chrono::steady_clock;
double seconds_since(clock::time_point t) { return std::chrono::duration<double>(clock::now() - t).count(); }

// Zero outside the support ball (a convex set like x ≥ 0: the prox projects
// onto both, since zeroing outside commutes with the non-negative shrinkage).
void keep_inside(Field& f, const std::vector<std::uint8_t>& support) {
  float* d = f.data();
  parallel_for_static(std::int64_t(f.storage_size()), [&](std::int64_t i) {
    if (!support[i]) d[i] = 0.0f;
  });
}

// The state at the first iteration: a checkpoint's (then A x and A x_prev
// afresh), or L (given, or 2·λmax(AᵀA) by power iteration with its margin)
// and F(x_0).
CheckpointHeader first_state(const LinearOperator& a, const ImageStack& b, const TauField& tau, Field& x, Field& xp,
                             std::vector<float>& ax, std::vector<float>& axp, bool warm, const FistaOptions& opt,
                             FistaResult& result, const std::function<void(const std::string&)>& say) {
  CheckpointHeader state;
  state.problem_id = opt.problem_id;
  state.floats = x.storage_size();
  if (opt.resume && !opt.checkpoint.empty() && std::filesystem::exists(opt.checkpoint) &&
      load_checkpoint(opt.checkpoint, opt.problem_id, state, x, xp)) {
    result.resumed_from = state.iteration;
    result.lipschitz = state.lipschitz;
    a.apply(x, ax.data());
    a.apply(xp, axp.data());
    say("resumed from checkpoint '" + opt.checkpoint + "' at iteration " + std::to_string(state.iteration));
    return state;
  }
  if (opt.lipschitz > 0) {
    result.lipschitz = opt.lipschitz;
  } else {
    const auto t0 = clock::now();
    const double lambda =
        largest_eigenvalue(a, opt.power_iterations, 1e-4, 0.003, opt.eigenvector, opt.expected_eigenvalue);
    result.lipschitz = 2.0 * lambda * opt.lipschitz_margin;
    result.power_seconds = seconds_since(t0);
  }
  state.lipschitz = result.lipschitz;
  state.objective = residual_norm2(ax.data(), b) + (warm ? a.sum_domain(l1_penalty(x, tau)) : 0.0);  // F(x_0)
  if (!(opt.lipschitz > 0))
    say("Lipschitz constant L = 2·λmax(AᵀA)·" + std::to_string(opt.lipschitz_margin) + " = " +
        std::to_string(result.lipschitz) + " (power iteration, " + std::to_string(result.power_seconds) + " s)");
  return state;
}

// r = A y − b at the extrapolated point y = x + β(x − x_prev), from the
// cached projections (A is linear): (1 + β)·A x − β·A x_prev − b.
void extrapolated_residual(const ImageStack& b, const std::vector<float>& ax, const std::vector<float>& axp,
                           double beta, std::vector<float>& r) {
  const float fb = float(beta), f1 = float(1.0 + beta);
  for (std::size_t k = 0; k < b.images.size(); ++k) {
    const float* bk = b.images[k]->data();
    const std::int64_t o = b.offsets[k], n = b.offsets[k + 1] - o;
    parallel_for_static(n, [&](std::int64_t i) { r[o + i] = f1 * ax[o + i] - fb * axp[o + i] - bk[i]; });
  }
}

// x_{i+1} = max(y − (2·g + τ)/L, 0) with y = x + β(x − x_prev) and
// g = Aᵀ(Ay − b), written over x_prev, then put inside the support.
void proximal_step(const Field& x, Field& xp, const Field& g, double beta, double L, const TauField& tau,
                   const std::vector<std::uint8_t>& support) {
  float* xn = xp.data();
  const float* xc = x.data();
  const float* gd = g.data();
  const float fb = float(beta), two_over_l = float(2.0 / L);
  parallel_for_static(std::int64_t(x.storage_size()),
                      [&](std::int64_t i) { xn[i] = xc[i] + fb * (xc[i] - xn[i]) - two_over_l * gd[i]; });
  prox_nonnegative_l1(xp, tau, 1.0 / L);
  if (!support.empty()) keep_inside(xp, support);
  xp.zero_halo();
}

// ‖x − x_prev‖ / ‖x‖ over the whole (distributed) domain.
double relative_change(const LinearOperator& a, const Field& x, const Field& xp) {
  const float* p = x.data();
  const float* q = xp.data();
  auto [dd, nn] = parallel_sum2(std::int64_t(x.storage_size()), [&](std::int64_t i) {
    const double d = double(p[i]) - q[i];
    return std::pair{d * d, double(p[i]) * p[i]};
  });
  dd = a.sum_domain(dd);
  nn = a.sum_domain(nn);
  return nn > 0 ? std::sqrt(dd / nn) : 0.0;
}

}  // namespace

// Test: solver_test (Fista.*: known minimisers, restart, warm start,
// checkpoints and resume, the constraint), pipeline_test.
FistaResult fista(const LinearOperator& a, const ImageStack& b, const TauField& tau,
                  const EqualityConstraint* constraint, Field& x, const FistaOptions& opt) {
  const auto say = [&](const std::string& s) {
    if (opt.on_message) opt.on_message(s);
  };
  require(b.size() == a.range_size(), "data and operator sizes differ");
  FistaResult result;
  const std::int64_t m = a.range_size();
  Field xp = a.make_domain(), work = a.make_domain();
  const bool warm = opt.warm_start && x.storage_size() == xp.storage_size() && x.box().lo == xp.box().lo &&
                    x.box().hi == xp.box().hi;
  if (!warm) x = a.make_domain();
  // The support ball; the start is put inside it.
  const std::vector<std::uint8_t> support =
      opt.emission_radius > 0 ? ball_mask(x, opt.emission_radius) : std::vector<std::uint8_t>{};
  if (warm && !support.empty()) keep_inside(x, support);
  std::vector<float> ax(m, 0.0f), axp(m, 0.0f), r(m);
  if (warm) {
    // x_0 = x_{−1} = the start: no momentum at first, A x_0 once.
    xp = x;
    a.apply(x, ax.data());
    axp = ax;
  }
  CheckpointHeader state = first_state(a, b, tau, x, xp, ax, axp, warm, opt, result, say);
  const double L = result.lipschitz;
  if (!(L > 0)) {
    say("the operator is zero on this volume: the solution is x = 0");
    return result;
  }
  double t = state.t, f_prev = state.objective;
  for (int it = state.iteration + 1; it <= opt.iterations; ++it) {
    const auto t0 = clock::now();
    // β from t_{i} → t_{i+1} (t = 1 after a restart gives β = 0).
    const double t_next = 0.5 * (1.0 + std::sqrt(1.0 + 4.0 * t * t));
    const double beta = (t - 1.0) / t_next;
    extrapolated_residual(b, ax, axp, beta, r);
    a.adjoint(r.data(), work);  // work = Aᵀ(Ay − b)
    proximal_step(x, xp, work, beta, L, tau, support);
    std::swap(x, xp);  // x = x_{i+1}, xp = x_i
    IterationRecord rec;
    rec.iteration = it;
    if (constraint && opt.inner > 0) {
      const auto tc = clock::now();
      rec.constraint_residual = enforce_constraint(
          *constraint, x, work, opt.inner + (it == opt.iterations ? opt.final_inner : 0), opt.cg_steps);
      result.constraint_seconds += seconds_since(tc);
    }
    std::swap(ax, axp);  // axp = A x_i
    rec.penalty = a.sum_domain(l1_penalty(x, tau));
    if (opt.evaluate_last || it < opt.iterations) {
      a.apply(x, ax.data());
      rec.data_term = residual_norm2(ax.data(), b);
      rec.objective = rec.data_term + rec.penalty;
    } else {
      rec.data_term = rec.objective = std::nan("");
    }
    rec.relative_change = relative_change(a, x, xp);
    t = t_next;
    if (opt.restart && rec.objective > f_prev) {
      t = 1.0;  // momentum off for the next step
      rec.restarted = true;
    }
    const double f_before = f_prev;
    f_prev = rec.objective;
    rec.seconds = seconds_since(t0);
    result.log.push_back(rec);
    if (opt.on_iteration) opt.on_iteration(rec, x);
    const bool last = it == opt.iterations ||
                      (opt.tolerance > 0 && rec.relative_change < opt.tolerance) ||
                      (opt.objective_tolerance > 0 && std::abs(f_before - rec.objective) <
                                                          opt.objective_tolerance * std::abs(rec.objective));
    const int sig = opt.checkpoint.empty() ? 0 : pending_interrupt();
    if (!opt.checkpoint.empty() && ((opt.checkpoint_every > 0 && it % opt.checkpoint_every == 0 && !last) || sig)) {
      state.iteration = it;
      state.t = t;
      state.objective = f_prev;
      save_checkpoint(opt.checkpoint, state, x, xp);
    }
    if (sig)
      throw Interrupted(sig, "stopped by " + std::string(signal_name(sig)) + " after iteration " +
                                 std::to_string(it) + "; checkpoint '" + opt.checkpoint + "'");
    if (last) break;
  }
  return result;
}

}  // namespace neb
