#pragma once
// The exponential-kernel fill, the one O(N^2) transcendental loop of L_GP.
#include "gplvm_ik/types.hpp"

namespace gplvm_ik::detail {

// exp(x) for x <= 0, within 2 ulp of std::exp (0 below -708). Branch-free so
// that loops over it vectorise: Cody-Waite reduction x = k ln2 + r with
// |r| <= ln2/2, a degree-13 Taylor polynomial for e^r, and 2^k built
// directly in the exponent bits (k is read from the rounding constant).
double exp_nonpositive(double x);

// Lower triangle (diagonal included) of E_ij = exp(-gamma/2 |x_i - x_j|^2)
// for X[N, q], written into the column-major N x N buffer e (leading
// dimension ld). d2 is scratch of length N. Dispatches at run time to an
// AVX2 build where the CPU has it.
void rbf_lower(const MatrixRef& X, double gamma, double* e, Index ld, double* d2);

// k_i = alpha exp(-gamma/2 |X_i - x|^2) for the rows of X[N, q] and a point
// x[q], into k[N]: the kernel column of one latent point (vectorised, the
// same exponential). No allocation.
void rbf_column(const MatrixRef& X, const double* x, double gamma, double alpha, double* k);

}  // namespace gplvm_ik::detail

namespace gplvm_ik::detail {

struct RbfGradientSums {
  double sum_ge = 0;     // sum_ij G_ij E_ij
  double sum_ge_d2 = 0;  // sum_ij G_ij E_ij |x_i - x_j|^2
  double trace_g = 0;    // sum_i G_ii
};

// One pass over the lower triangles of the symmetric G and E (N x N,
// column-major, leading dimension n) for the kernel gradients of method.md
// section 2: returns the three sums and writes
//   gX_i = -2 alpha gamma sum_j G_ij E_ij (x_i - x_j)      (gX[N, q], column-major)
// with alpha_gamma = alpha * gamma. m is scratch of length N.
RbfGradientSums rbf_gradient_lower(const double* G, const double* E, Index n, const MatrixRef& X,
                                   double alpha_gamma, double* gX, double* m);

}  // namespace gplvm_ik::detail
