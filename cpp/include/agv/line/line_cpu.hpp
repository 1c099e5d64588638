// Run-time choice between the AVX2 and the portable code of the line pipeline: the library is
// built for baseline x86-64, and the hot loops are compiled a second time for AVX2.
#pragma once

#if defined(__GNUC__) && defined(__x86_64__)
#define AGV_LINE_AVX2_DISPATCH 1
#else
#define AGV_LINE_AVX2_DISPATCH 0
#endif

#if defined(__GNUC__)
#define AGV_LINE_ALWAYS_INLINE __attribute__((always_inline))
#else
#define AGV_LINE_ALWAYS_INLINE
#endif

// Unrolls the vectorised loop that follows four times: a loop of one vector operation otherwise
// spends about half its instructions on the loop itself.
#if defined(__GNUC__)
#define AGV_LINE_UNROLL4 _Pragma("GCC unroll 4")
#else
#define AGV_LINE_UNROLL4
#endif

namespace agv::line::detail {

//! True when this CPU runs AVX2 code and the library holds some (x86-64 with GCC or Clang).
inline bool cpu_has_avx2() noexcept {
#if AGV_LINE_AVX2_DISPATCH
  // cpu_init first: harmless after libgcc's own, needed if called from a static initialiser
  static const bool has_avx2 = (__builtin_cpu_init(), __builtin_cpu_supports("avx2") != 0);
  return has_avx2;
#else
  return false;
#endif
}

}  // namespace agv::line::detail
