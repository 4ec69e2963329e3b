#include "detail/cross_product.hpp"

#include "detail/cpu.hpp"

namespace gplvm_ik::detail {

namespace {

void cross_product_portable(const double* A, Index n, Index m, const double* B, Index p, double* out) {
  for (Index j = 0; j < p; ++j)
    for (Index c = 0; c < m; ++c) {
      const double* a = A + c * n;
      const double* b = B + j * n;
      double s = 0;
      for (Index i = 0; i < n; ++i) s += a[i] * b[i];
      out[j * m + c] = s;
    }
}

#if defined(GPLVM_IK_HAVE_AVX2_PATH)
// C columns of A (1 or 2) against P columns of B (1 to 4): C * P
// accumulators over 4 rows a step, then the ragged rows one by one.
template <int C, int P>
__attribute__((target("avx2,fma"))) void block_avx2(const double* a, const double* b, Index n, Index m,
                                                   double* o) {
  const Index n4 = n - n % 4;
  // The fixed-count loops unroll at any optimisation level (the
  // accumulators must live in registers).
  __m256d s[C][P];
#pragma GCC unroll 2
  for (int c = 0; c < C; ++c)
#pragma GCC unroll 4
    for (int j = 0; j < P; ++j) s[c][j] = _mm256_setzero_pd();
  for (Index i = 0; i < n4; i += 4) {
    __m256d y[P];
#pragma GCC unroll 4
    for (int j = 0; j < P; ++j) y[j] = _mm256_loadu_pd(b + j * n + i);
#pragma GCC unroll 2
    for (int c = 0; c < C; ++c) {
      const __m256d x = _mm256_loadu_pd(a + c * n + i);
#pragma GCC unroll 4
      for (int j = 0; j < P; ++j) s[c][j] = _mm256_fmadd_pd(x, y[j], s[c][j]);
    }
  }
  for (int c = 0; c < C; ++c)
    for (int j = 0; j < P; ++j) {
      double r = hsum(s[c][j]);
      for (Index i = n4; i < n; ++i) r += a[c * n + i] * b[j * n + i];
      o[j * m + c] = r;
    }
}

template <int P>
__attribute__((target("avx2,fma"))) void columns_avx2(const double* A, Index n, Index m, const double* B,
                                                     double* out) {
  Index c = 0;
  for (; c + 2 <= m; c += 2) block_avx2<2, P>(A + c * n, B, n, m, out + c);
  if (c < m) block_avx2<1, P>(A + c * n, B, n, m, out + c);
}

__attribute__((target("avx2,fma"))) void cross_product_avx2(const double* A, Index n, Index m, const double* B,
                                                            Index p, double* out) {
  for (Index j = 0; j < p; j += 4) {
    const double* b = B + j * n;
    double* o = out + j * m;
    switch (p - j) {
      case 1: columns_avx2<1>(A, n, m, b, o); break;
      case 2: columns_avx2<2>(A, n, m, b, o); break;
      case 3: columns_avx2<3>(A, n, m, b, o); break;
      default: columns_avx2<4>(A, n, m, b, o); break;
    }
  }
}
#endif

}  // namespace

void cross_product(const double* A, Index n, Index m, const double* B, Index p, double* out, bool simd) {
#if defined(GPLVM_IK_HAVE_AVX2_PATH)
  if (simd && cpu_has_avx2_fma()) return cross_product_avx2(A, n, m, B, p, out);
#else
  (void)simd;
#endif
  cross_product_portable(A, n, m, B, p, out);
}

}  // namespace gplvm_ik::detail
