// Lane types for the write-once kernels (STYLE principles 1–2). A kernel is a
// template over its lane type L and is written with the helpers below only:
//   float — one ray: the GPU (one ray per thread) and the reference path;
//   F8    — eight rays side by side in one AVX2 register;
//   F16   — sixteen in one AVX-512 register.
// CpuLanes names the widest the build's CPU has; the CPU projectors walk
// that many pixels of an image row per step. All run the same arithmetic, so
// the CPU tests check the code the GPU runs. F8 and F16 use GCC's vector
// extensions; a build for CPUs without AVX2 (NEB_NATIVE=OFF) walks one ray
// at a time.
//
// Sixteen lanes beat eight by about 20 % on the per-ray walk at N = 128
// (docs/performance.md): the DDA's and the interpolation's instructions
// halve, while the sample loads, one 64-bit load per lane and corner pair,
// stay per lane.
#pragma once
#include <cfloat>
#include <cmath>
#include <cstdint>

#include "nebula3d/core/portability.h"

#if !defined(__CUDACC__) && (defined(__GNUC__) || defined(__clang__)) && defined(__AVX2__)
#define NEB_HAVE_F8 1
#include <immintrin.h>
#endif

namespace neb {

template <class L>
struct Lanes;

// ---- one lane --------------------------------------------------------------
template <>
struct Lanes<float> {
  using Mask = bool;
  using Int = std::int64_t;  // storage indices (64-bit: any volume)
  using IntElem = std::int64_t;
  static constexpr int width = 1;
};

NEB_CPU_GPU NEB_INLINE bool lane_any(bool m) { return m; }
NEB_CPU_GPU NEB_INLINE float lane_select(bool m, float a, float b) { return m ? a : b; }
NEB_CPU_GPU NEB_INLINE std::int64_t lane_select(bool m, std::int64_t a, std::int64_t b) { return m ? a : b; }
NEB_CPU_GPU NEB_INLINE float lane_floor(float x) { return floorf(x); }
NEB_CPU_GPU NEB_INLINE float lane_ceil(float x) { return ceilf(x); }
NEB_CPU_GPU NEB_INLINE float lane_abs(float x) { return fabsf(x); }
NEB_CPU_GPU NEB_INLINE float lane_min(float a, float b) { return fminf(a, b); }
NEB_CPU_GPU NEB_INLINE float lane_max(float a, float b) { return fmaxf(a, b); }
NEB_CPU_GPU NEB_INLINE std::int64_t lane_to_int(float x) { return std::int64_t(x); }
NEB_CPU_GPU NEB_INLINE float lane_to_float(std::int64_t i) { return float(i); }
NEB_CPU_GPU NEB_INLINE float lane_exp(float x) { return expf(x); }
NEB_CPU_GPU NEB_INLINE void lane_set(float& v, int, float x) { v = x; }
NEB_CPU_GPU NEB_INLINE void lane_set(bool& v, int, bool x) { v = x; }
NEB_CPU_GPU NEB_INLINE float lane_get(float v, int) { return v; }
// 0, 1, …, width - 1.
template <class L>
NEB_CPU_GPU NEB_INLINE L lane_iota();
template <>
NEB_CPU_GPU NEB_INLINE float lane_iota<float>() {
  return 0.0f;
}
NEB_CPU_GPU NEB_INLINE void lane_gather_pair(const float* p, std::int64_t i, bool, float& first, float& second) {
  first = p[i];
  second = p[i + 1];
}

// Eight (or one) consecutive floats of an array.
template <class L>
NEB_CPU_GPU NEB_INLINE L lane_load(const float* p);
template <>
NEB_CPU_GPU NEB_INLINE float lane_load<float>(const float* p) {
  return *p;
}
NEB_CPU_GPU NEB_INLINE void lane_store(float* p, float x) { *p = x; }

// A family tap (ray_families.h) at consecutive levels of storage stride sa,
// one level per lane: samples i and i + 1 when the levels are not along x,
// sample i alone when they are (sa = 1; second is then 0 and unused).
NEB_CPU_GPU NEB_INLINE void lane_level_tap(const float* p, std::int64_t i, std::int64_t sa, float& first,
                                           float& second) {
  first = p[i];
  second = sa == 1 ? 0.0f : p[i + 1];
}
NEB_CPU_GPU NEB_INLINE void lane_level_tap_add(float* p, std::int64_t i, std::int64_t sa, float first, float second) {
  p[i] += first;
  if (sa != 1) p[i + 1] += second;
}

// Adds to samples: plainly on the CPU, where the caller owns the cells it
// walks; atomically on the GPU, where rays of one view run concurrently.
NEB_CPU_GPU NEB_INLINE void lane_scatter_add(float* p, std::int64_t i, float x, bool) {
#ifdef NEB_IS_GPU_CODE
  atomicAdd(p + i, x);
#else
  p[i] += x;
#endif
}

// Adds w[k] to the 8 corners of each lane's cell, corner (α,β,γ) at
// base + α + β·sy + γ·sz and k = α + 2β + 4γ.
NEB_CPU_GPU NEB_INLINE void lane_scatter_add_corners(float* p, std::int64_t base, std::int64_t sy, std::int64_t sz,
                                                     const float w[8], bool m) {
  const std::int64_t off[8] = {0, 1, sy, sy + 1, sz, sz + 1, sy + sz, sy + sz + 1};
  for (int k = 0; k < 8; ++k) lane_scatter_add(p, base + off[k], w[k], m);
}

#ifdef NEB_HAVE_F8
// ---- helpers that read the same for every vector lane type (F8, F16) ------
template <class F>
concept VectorLanes = requires { requires(Lanes<F>::width > 1); };
template <VectorLanes F>
inline F lane_select(typename Lanes<F>::Mask m, F a, F b) {
  return m ? a : b;
}
template <VectorLanes F>
inline F lane_abs(F x) {
  return x < 0.0f ? -x : x;
}
template <VectorLanes F>
inline F lane_min(F a, F b) {
  return b < a ? b : a;
}
template <VectorLanes F>
inline F lane_max(F a, F b) {
  return a < b ? b : a;
}
template <VectorLanes F>
inline F lane_exp(F x) {
  for (int l = 0; l < Lanes<F>::width; ++l) x[l] = expf(x[l]);
  return x;
}
template <VectorLanes F>
inline void lane_set(F& v, int l, float x) {
  v[l] = x;
}
template <VectorLanes F>
inline float lane_get(F v, int l) {
  return v[l];
}
template <VectorLanes F>
inline typename Lanes<F>::Int lane_to_int(F x) {
  return __builtin_convertvector(x, typename Lanes<F>::Int);
}

// ---- eight lanes -----------------------------------------------------------
typedef float F8 __attribute__((vector_size(32)));
typedef std::int32_t I8 __attribute__((vector_size(32)));  // also the mask type: all ones or zero

template <>
struct Lanes<F8> {
  using Mask = I8;
  using Int = I8;  // storage indices: 32-bit, so callers keep fields under 2³¹ samples
  using IntElem = std::int32_t;
  static constexpr int width = 8;
};

template <>
inline F8 lane_iota<F8>() {
  return F8{0, 1, 2, 3, 4, 5, 6, 7};
}
inline bool lane_any(I8 m) { return !_mm256_testz_si256(__m256i(m), __m256i(m)); }
inline I8 lane_select(I8 m, I8 a, I8 b) { return m ? a : b; }
inline F8 lane_floor(F8 x) { return F8(_mm256_floor_ps(__m256(x))); }
inline F8 lane_ceil(F8 x) { return F8(_mm256_ceil_ps(__m256(x))); }
inline void lane_set(I8& v, int l, bool x) { v[l] = x ? -1 : 0; }
inline F8 lane_to_float(I8 i) { return __builtin_convertvector(i, F8); }
// Two neighbouring floats as one 64-bit value, through a type that may alias
// float storage (and needs only float alignment).
typedef double PairBits __attribute__((__may_alias__, __aligned__(4)));
inline double load_pair(const float* p) { return *reinterpret_cast<const PairBits*>(p); }
inline void store_pair(float* p, double v) { *reinterpret_cast<PairBits*>(p) = v; }

// Loads the neighbours p[i] and p[i + 1] of each lane. Eight 64-bit loads
// beat the gather instructions on the reference CPU (AMD Zen 5): an 8-lane
// 64-bit VGATHERDPD costs about 11 cycles even from L1, and the forward
// projector ran 25-30 % faster with plain loads (docs/performance.md). Lanes
// off the mask load too (the walk keeps their index valid); their segment
// weight is 0.
inline void lane_gather_pair(const float* p, I8 i, I8 m, F8& first, F8& second) {
  (void)m;
  auto at = [&](int l) { return load_pair(p + i[l]); };
  const __m128d a = _mm_set_pd(at(1), at(0)), b = _mm_set_pd(at(3), at(2));
  const __m128d c = _mm_set_pd(at(5), at(4)), d = _mm_set_pd(at(7), at(6));
  const F8 lo = F8(_mm256_castpd_ps(_mm256_insertf128_pd(_mm256_castpd128_pd256(a), b, 1)));  // lanes 0-3
  const F8 hi = F8(_mm256_castpd_ps(_mm256_insertf128_pd(_mm256_castpd128_pd256(c), d, 1)));  // lanes 4-7
  first = __builtin_shufflevector(lo, hi, 0, 2, 4, 6, 8, 10, 12, 14);
  second = __builtin_shufflevector(lo, hi, 1, 3, 5, 7, 9, 11, 13, 15);
}
// Lane after lane, so two lanes may add to the same sample. Lanes off the
// mask add +0 instead of branching; their cell must still be valid (the walk
// keeps every lane's cell inside its grid). 12-15 % faster than 64 scalar
// adds from a buffer (docs/performance.md).
inline void lane_scatter_add_corners(float* p, I8 base, std::int32_t sy, std::int32_t sz, const F8 w[8], I8 m) {
  // Transpose the 8 weight vectors (corner × lane) into one vector per lane.
  __m256 r[8], t[8], u[8], c[8];
  for (int k = 0; k < 8; ++k) r[k] = __m256(m ? w[k] : F8{});
  for (int k = 0; k < 4; ++k) {
    t[2 * k] = _mm256_unpacklo_ps(r[2 * k], r[2 * k + 1]);
    t[2 * k + 1] = _mm256_unpackhi_ps(r[2 * k], r[2 * k + 1]);
  }
  for (int h = 0; h < 2; ++h) {
    u[4 * h + 0] = _mm256_shuffle_ps(t[4 * h + 0], t[4 * h + 2], _MM_SHUFFLE(1, 0, 1, 0));
    u[4 * h + 1] = _mm256_shuffle_ps(t[4 * h + 0], t[4 * h + 2], _MM_SHUFFLE(3, 2, 3, 2));
    u[4 * h + 2] = _mm256_shuffle_ps(t[4 * h + 1], t[4 * h + 3], _MM_SHUFFLE(1, 0, 1, 0));
    u[4 * h + 3] = _mm256_shuffle_ps(t[4 * h + 1], t[4 * h + 3], _MM_SHUFFLE(3, 2, 3, 2));
  }
  for (int k = 0; k < 4; ++k) {
    c[k] = _mm256_permute2f128_ps(u[k], u[k + 4], 0x20);
    c[k + 4] = _mm256_permute2f128_ps(u[k], u[k + 4], 0x31);
  }
  // Each lane adds its four x-pairs as 64-bit loads, adds and stores. Lanes go
  // in the order 0 2 4 6 1 3 5 7: neighbouring rays' pairs often overlap by one
  // float, and a load that half-overlaps a store still in flight waits for it.
  const std::int64_t off[4] = {0, sy, sz, sy + sz};
  constexpr int order[8] = {0, 2, 4, 6, 1, 3, 5, 7};
  for (int l : order) {
    float* q = p + base[l];
    const __m128 lo = _mm256_castps256_ps128(c[l]), hi = _mm256_extractf128_ps(c[l], 1);
    const __m128 add[4] = {lo, _mm_movehl_ps(lo, lo), hi, _mm_movehl_ps(hi, hi)};
    for (int k = 0; k < 4; ++k) {
      float* d = q + off[k];
      store_pair(d, _mm_cvtsd_f64(_mm_castps_pd(_mm_add_ps(_mm_castpd_ps(_mm_set_sd(load_pair(d))), add[k]))));
    }
  }
}
template <>
inline F8 lane_load<F8>(const float* p) {
  F8 x;
  __builtin_memcpy(&x, p, sizeof x);
  return x;
}
inline void lane_store(float* p, F8 x) { __builtin_memcpy(p, &x, sizeof x); }

// Lane l holds level l: contiguous loads when the levels are (sa = 1), else
// one x-pair per lane.
inline void lane_level_tap(const float* p, std::int64_t i, std::int64_t sa, F8& first, F8& second) {
  if (sa == 1) {
    first = lane_load<F8>(p + i);
    second = F8{};
  } else {
    const I8 at = std::int32_t(i) + std::int32_t(sa) * I8{0, 1, 2, 3, 4, 5, 6, 7};
    lane_gather_pair(p, at, at, first, second);
  }
}
// Levels never share a sample, so the lanes add in any order.
inline void lane_level_tap_add(float* p, std::int64_t i, std::int64_t sa, F8 first, F8 second) {
  if (sa == 1) {
    lane_store(p + i, lane_load<F8>(p + i) + first);
    return;
  }
  // (first, second) of each lane as one 64-bit pair: unpacklo gives lanes
  // 0 1 4 5, unpackhi lanes 2 3 6 7.
  const __m256 t[2] = {_mm256_unpacklo_ps(__m256(first), __m256(second)),
                       _mm256_unpackhi_ps(__m256(first), __m256(second))};
  constexpr int lane_of[2][4] = {{0, 1, 4, 5}, {2, 3, 6, 7}};
  for (int h = 0; h < 2; ++h) {
    const __m128 lo = _mm256_castps256_ps128(t[h]), hi = _mm256_extractf128_ps(t[h], 1);
    const __m128 pair[4] = {lo, _mm_movehl_ps(lo, lo), hi, _mm_movehl_ps(hi, hi)};
    for (int k = 0; k < 4; ++k) {
      float* d = p + i + lane_of[h][k] * sa;
      store_pair(d, _mm_cvtsd_f64(_mm_castps_pd(_mm_add_ps(_mm_castpd_ps(_mm_set_sd(load_pair(d))), pair[k]))));
    }
  }
}
#ifdef __AVX512F__
// ---- sixteen lanes (AVX-512) ------------------------------------------------
typedef float F16 __attribute__((vector_size(64)));
typedef std::int32_t I16 __attribute__((vector_size(64)));  // also the mask type

template <>
struct Lanes<F16> {
  using Mask = I16;
  using Int = I16;
  using IntElem = std::int32_t;
  static constexpr int width = 16;
};

template <>
inline F16 lane_iota<F16>() {
  return F16{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};
}
inline bool lane_any(I16 m) { return _mm512_test_epi32_mask(__m512i(m), __m512i(m)) != 0; }
inline I16 lane_select(I16 m, I16 a, I16 b) { return m ? a : b; }
// (The masked form: GCC 12 warns about the unmasked one's undefined source.)
inline F16 lane_floor(F16 x) {
  return F16(_mm512_mask_roundscale_ps(__m512(x), 0xFFFF, __m512(x), _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC));
}
inline F16 lane_ceil(F16 x) {
  return F16(_mm512_mask_roundscale_ps(__m512(x), 0xFFFF, __m512(x), _MM_FROUND_TO_POS_INF | _MM_FROUND_NO_EXC));
}
inline void lane_set(I16& v, int l, bool x) { v[l] = x ? -1 : 0; }
inline F16 lane_to_float(I16 i) { return __builtin_convertvector(i, F16); }

// Memory work goes through the eight-lane halves: it is one operation per
// lane either way.
inline I8 lane_half(I16 v, int h) {
  return h ? __builtin_shufflevector(v, v, 8, 9, 10, 11, 12, 13, 14, 15)
           : __builtin_shufflevector(v, v, 0, 1, 2, 3, 4, 5, 6, 7);
}
inline F8 lane_half(F16 v, int h) {
  return h ? __builtin_shufflevector(v, v, 8, 9, 10, 11, 12, 13, 14, 15)
           : __builtin_shufflevector(v, v, 0, 1, 2, 3, 4, 5, 6, 7);
}
inline F16 lane_join(F8 lo, F8 hi) {
  return __builtin_shufflevector(lo, hi, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
}
inline void lane_gather_pair(const float* p, I16 i, I16 m, F16& first, F16& second) {
  F8 f[2], s[2];
  for (int h = 0; h < 2; ++h) lane_gather_pair(p, lane_half(i, h), lane_half(m, h), f[h], s[h]);
  first = lane_join(f[0], f[1]);
  second = lane_join(s[0], s[1]);
}
// Lanes 0-7, then 8-15: still one lane after another.
inline void lane_scatter_add_corners(float* p, I16 base, std::int32_t sy, std::int32_t sz, const F16 w[8], I16 m) {
  for (int h = 0; h < 2; ++h) {
    F8 half[8];
    for (int k = 0; k < 8; ++k) half[k] = lane_half(w[k], h);
    lane_scatter_add_corners(p, lane_half(base, h), sy, sz, half, lane_half(m, h));
  }
}
using CpuLanes = F16;  // the lane type CPU kernels use
#else
using CpuLanes = F8;
#endif

#else
using CpuLanes = float;
#endif

}  // namespace neb
