#pragma once
// Run-time CPU dispatch for the hand-vectorised kernels: AVX2 + FMA paths
// are compiled where the compiler can target them (GCC or Clang on x86-64)
// and taken where the CPU has them; every kernel has a portable path too.
#if defined(__GNUC__) && defined(__x86_64__)
#define GPLVM_IK_HAVE_AVX2_PATH 1
#include <immintrin.h>

namespace gplvm_ik::detail {

inline bool cpu_has_avx2_fma() {
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
}

__attribute__((target("avx2,fma"))) inline double hsum(__m256d a) {
  const __m128d s = _mm_add_pd(_mm256_castpd256_pd128(a), _mm256_extractf128_pd(a, 1));
  return _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)));
}

}  // namespace gplvm_ik::detail
#endif
