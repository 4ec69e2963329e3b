#pragma once
// The RBF-plus-white kernel of docs method.md section 2:
//   k(x, x') = alpha * exp(-gamma/2 * |x - x'|^2) + delta(x, x') / beta.
#include "gplvm_ik/types.hpp"

namespace gplvm_ik {

struct KernelParams {
  double alpha = 1.0;  // signal variance
  double beta = 100.0; // inverse noise variance (the white term is 1/beta)
  double gamma = 1.0;  // inverse squared length scale
};

// Throws std::invalid_argument unless alpha, beta, gamma are finite and > 0.
void validate_kernel_params(const KernelParams& params);

// K[N, N] = alpha * E + (1/beta + jitter) * I for latent points X[N, q].
// Fills the whole matrix (both triangles).
Matrix kernel_matrix(const MatrixRef& X, const KernelParams& params, double jitter = 0.0);

// Noise-free cross kernel: Kx[M, N], Kx_ij = alpha * exp(-gamma/2 |a_i - b_j|^2)
// for A[M, q], B[N, q].
Matrix cross_kernel(const MatrixRef& A, const MatrixRef& B, const KernelParams& params);

}  // namespace gplvm_ik
