#include "detail/packed_symmetric.hpp"

#include <algorithm>

#include "detail/cpu.hpp"

namespace gplvm_ik::detail {

PackedSymmetric::PackedSymmetric(const Matrix& S) : n_(S.rows()), blocks_((S.rows() + 3) / 4) {
  tiles_.assign(static_cast<size_t>(8 * blocks_ * (blocks_ + 1)), 0.0);  // 16 per tile
  double* t = tiles_.data();
  for (Index b = 0; b < blocks_; ++b)
    for (Index r = b; r < blocks_; ++r, t += 16)
      for (Index c = 0; c < 4; ++c)
        for (Index i = 0; i < 4; ++i) {
          const Index row = 4 * r + i, col = 4 * b + c;
          if (row < n_ && col < n_) t[4 * c + i] = row >= col ? S(row, col) : S(col, row);
        }
}

namespace {

void multiply_portable(const double* tiles, Index blocks, const double* k, double* out) {
  const double* t = tiles;
  for (Index b = 0; b < blocks; ++b) {
    const double* kb = k + 4 * b;
    double acc[4] = {0, 0, 0, 0};
    for (Index c = 0; c < 4; ++c)
      for (Index i = 0; i < 4; ++i) out[4 * b + i] += t[4 * c + i] * kb[c];  // the diagonal tile, whole
    t += 16;
    for (Index r = b + 1; r < blocks; ++r, t += 16) {
      const double* kr = k + 4 * r;
      double* vr = out + 4 * r;
      for (Index c = 0; c < 4; ++c)
        for (Index i = 0; i < 4; ++i) {
          vr[i] += t[4 * c + i] * kb[c];
          acc[c] += t[4 * c + i] * kr[i];
        }
    }
    for (Index c = 0; c < 4; ++c) out[4 * b + c] += acc[c];
  }
}

#if defined(GPLVM_IK_HAVE_AVX2_PATH)
__attribute__((target("avx2,fma"))) void multiply_avx2(const double* tiles, Index blocks, const double* k,
                                                      double* out) {
  const double* t = tiles;
  for (Index b = 0; b < blocks; ++b) {
    const __m256d k0 = _mm256_broadcast_sd(k + 4 * b), k1 = _mm256_broadcast_sd(k + 4 * b + 1),
                  k2 = _mm256_broadcast_sd(k + 4 * b + 2), k3 = _mm256_broadcast_sd(k + 4 * b + 3);
    // The diagonal tile, stored whole.
    __m256d d = _mm256_mul_pd(_mm256_loadu_pd(t), k0);
    d = _mm256_fmadd_pd(_mm256_loadu_pd(t + 4), k1, d);
    d = _mm256_fmadd_pd(_mm256_loadu_pd(t + 8), k2, d);
    d = _mm256_fmadd_pd(_mm256_loadu_pd(t + 12), k3, d);
    _mm256_storeu_pd(out + 4 * b, _mm256_add_pd(_mm256_loadu_pd(out + 4 * b), d));
    t += 16;
    __m256d a0 = _mm256_setzero_pd(), a1 = a0, a2 = a0, a3 = a0;
    for (Index r = b + 1; r < blocks; ++r, t += 16) {
      const __m256d c0 = _mm256_loadu_pd(t), c1 = _mm256_loadu_pd(t + 4), c2 = _mm256_loadu_pd(t + 8),
                    c3 = _mm256_loadu_pd(t + 12);
      const __m256d kr = _mm256_loadu_pd(k + 4 * r);
      const __m256d lo = _mm256_fmadd_pd(c1, k1, _mm256_mul_pd(c0, k0));
      const __m256d hi = _mm256_fmadd_pd(c3, k3, _mm256_mul_pd(c2, k2));
      _mm256_storeu_pd(out + 4 * r, _mm256_add_pd(_mm256_loadu_pd(out + 4 * r), _mm256_add_pd(lo, hi)));
      a0 = _mm256_fmadd_pd(c0, kr, a0);
      a1 = _mm256_fmadd_pd(c1, kr, a1);
      a2 = _mm256_fmadd_pd(c2, kr, a2);
      a3 = _mm256_fmadd_pd(c3, kr, a3);
    }
    out[4 * b] += hsum(a0);
    out[4 * b + 1] += hsum(a1);
    out[4 * b + 2] += hsum(a2);
    out[4 * b + 3] += hsum(a3);
  }
}

#endif

}  // namespace

void PackedSymmetric::multiply(const double* k, double* out, bool simd) const {
  std::fill(out, out + padded_size(), 0.0);
#if defined(GPLVM_IK_HAVE_AVX2_PATH)
  if (simd && cpu_has_avx2_fma()) return multiply_avx2(tiles_.data(), blocks_, k, out);
#else
  (void)simd;
#endif
  multiply_portable(tiles_.data(), blocks_, k, out);
}

}  // namespace gplvm_ik::detail
