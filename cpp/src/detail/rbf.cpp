#include "detail/rbf.hpp"

#include <algorithm>
#include <cstdint>
#include <cstring>

namespace gplvm_ik::detail {

namespace {

// 1.5 * 2^52: adding it rounds to an integer held in the low mantissa bits.
constexpr double kRound = 6755399441055744.0;
constexpr double kLog2e = 1.4426950408889634;
constexpr double kLn2Hi = 6.93147180369123816490e-01;  // ln 2, high part (exact product with small k)
constexpr double kLn2Lo = 1.90821492927058770002e-10;  // ln 2 - kLn2Hi

__attribute__((always_inline)) inline double exp_kernel(double x) {
  const double xc = x > -708.0 ? x : -708.0;
  const double t = xc * kLog2e + kRound;
  const double k = t - kRound;
  const double r = (xc - k * kLn2Hi) - k * kLn2Lo;
  // Taylor series of e^r to r^13 / 13!: truncation below 1e-17 for |r| <= 0.35.
  double p = 1.0 / 6227020800.0;
  p = p * r + 1.0 / 479001600.0;
  p = p * r + 1.0 / 39916800.0;
  p = p * r + 1.0 / 3628800.0;
  p = p * r + 1.0 / 362880.0;
  p = p * r + 1.0 / 40320.0;
  p = p * r + 1.0 / 5040.0;
  p = p * r + 1.0 / 720.0;
  p = p * r + 1.0 / 120.0;
  p = p * r + 1.0 / 24.0;
  p = p * r + 1.0 / 6.0;
  p = p * r + 0.5;
  p = p * r + 1.0;
  p = p * r + 1.0;
  std::uint64_t bits;
  std::memcpy(&bits, &t, sizeof bits);
  bits = (bits + 1023u) << 52;  // low bits of t hold k; keep (k + 1023) as the exponent
  double scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return x < -708.0 ? 0.0 : p * scale;
}

// target_clones dispatches through an ifunc resolver that the dynamic
// loader runs before any sanitizer runtime is up: ThreadSanitizer builds
// (GCC defines __SANITIZE_THREAD__) take the portable path only.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) && \
    !defined(__SANITIZE_THREAD__)
#define GPLVM_IK_TARGET_CLONES __attribute__((target_clones("avx2,fma", "default")))
#else
#define GPLVM_IK_TARGET_CLONES
#endif

GPLVM_IK_TARGET_CLONES
void rbf_lower_impl(const double* x, Index n, Index q, Index ldx, double gamma, double* e, Index ld,
                    double* d2) {
  const double c = -0.5 * gamma;
  for (Index j = 0; j < n; ++j) {
    const Index len = n - j;
    for (Index i = 0; i < len; ++i) d2[i] = 0.0;
    for (Index k = 0; k < q; ++k) {
      const double* col = x + k * ldx + j;
      const double xj = col[0];
      for (Index i = 0; i < len; ++i) {
        const double diff = col[i] - xj;
        d2[i] += diff * diff;
      }
    }
    double* out = e + j * ld + j;
    for (Index i = 0; i < len; ++i) out[i] = exp_kernel(c * d2[i]);
  }
}

GPLVM_IK_TARGET_CLONES
void rbf_column_impl(const double* X, Index n, Index q, Index ldx, const double* x, double gamma, double alpha,
                     double* k) {
  for (Index i = 0; i < n; ++i) k[i] = 0.0;
  for (Index a = 0; a < q; ++a) {
    const double* col = X + a * ldx;
    const double xa = x[a];
    for (Index i = 0; i < n; ++i) {
      const double diff = col[i] - xa;
      k[i] += diff * diff;
    }
  }
  const double c = -0.5 * gamma;
  for (Index i = 0; i < n; ++i) k[i] = alpha * exp_kernel(c * k[i]);
}

GPLVM_IK_TARGET_CLONES
RbfGradientSums rbf_gradient_lower_impl(const double* G, const double* E, Index n, const double* x, Index q,
                                        Index ldx, double alpha_gamma, double* gX, double* m) {
  RbfGradientSums s;
  const double c = -2.0 * alpha_gamma;
  for (Index i = 0; i < n * q; ++i) gX[i] = 0.0;
  for (Index j = 0; j < n; ++j) {
    const double* gcol = G + j * n;
    const double* ecol = E + j * n;
    s.trace_g += gcol[j];
    s.sum_ge += gcol[j];  // E_jj = 1
    const Index start = j + 1;
    double col_sum = 0.0, col_d2 = 0.0;
    for (Index i = start; i < n; ++i) {
      m[i] = gcol[i] * ecol[i];
      col_sum += m[i];
    }
    for (Index k = 0; k < q; ++k) {
      const double* xk = x + k * ldx;
      double* gk = gX + k * n;
      const double xj = xk[j];
      double pull = 0.0;
      for (Index i = start; i < n; ++i) {
        const double diff = xk[i] - xj;
        const double md = m[i] * diff;
        col_d2 += md * diff;
        gk[i] += c * md;
        pull += md;
      }
      gk[j] -= c * pull;
    }
    // Off-diagonal entries stand for both (i, j) and (j, i).
    s.sum_ge += 2.0 * col_sum;
    s.sum_ge_d2 += 2.0 * col_d2;
  }
  return s;
}

}  // namespace

RbfGradientSums rbf_gradient_lower(const double* G, const double* E, Index n, const MatrixRef& X,
                                   double alpha_gamma, double* gX, double* m) {
  return rbf_gradient_lower_impl(G, E, n, X.data(), X.cols(), X.outerStride(), alpha_gamma, gX, m);
}

double exp_nonpositive(double x) { return exp_kernel(x); }

void rbf_column(const MatrixRef& X, const double* x, double gamma, double alpha, double* k) {
  rbf_column_impl(X.data(), X.rows(), X.cols(), X.outerStride(), x, gamma, alpha, k);
}

void rbf_lower(const MatrixRef& X, double gamma, double* e, Index ld, double* d2) {
  rbf_lower_impl(X.data(), X.rows(), X.cols(), X.outerStride(), gamma, e, ld, d2);
}

}  // namespace gplvm_ik::detail
