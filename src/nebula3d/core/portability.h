// One portability header (STYLE principle 1): kernels marked NEB_CPU_GPU compile
// as plain C++ for the OpenMP build and as __host__ __device__ under nvcc, so the
// CPU tests exercise the very arithmetic the GPU runs (pbrt's PBRT_CPU_GPU).
#pragma once

#if defined(__CUDACC__)
#define NEB_CPU_GPU __host__ __device__
#else
#define NEB_CPU_GPU
#endif

#if defined(__CUDA_ARCH__)
#define NEB_IS_GPU_CODE 1
#endif

#if defined(__GNUC__) || defined(__clang__)
#define NEB_INLINE inline __attribute__((always_inline))
#else
#define NEB_INLINE inline
#endif

// Full unrolling of the short fixed loops inside kernels, so that the CPU
// vectoriser sees straight-line code (GCC needs it before it can vectorise
// the enclosing loop over SIMD lanes).
#if defined(__CUDACC__)
#define NEB_UNROLL _Pragma("unroll")
#elif defined(__clang__)
#define NEB_UNROLL _Pragma("unroll")
#elif defined(__GNUC__)
#define NEB_UNROLL _Pragma("GCC unroll 16")
#else
#define NEB_UNROLL
#endif
