#include "gplvm_ik/kernel.hpp"

#include <cmath>

#include "detail/rbf.hpp"
#include "detail/validate.hpp"

namespace gplvm_ik {

void validate_kernel_params(const KernelParams& params) {
  detail::require_positive("alpha", params.alpha);
  detail::require_positive("beta", params.beta);
  detail::require_positive("gamma", params.gamma);
}

Matrix cross_kernel(const MatrixRef& A, const MatrixRef& B, const KernelParams& params) {
  validate_kernel_params(params);
  if (A.cols() != B.cols())
    detail::fail("latent points must have the same dimension; got " + detail::shape_of(A) + " and " +
                 detail::shape_of(B));
  detail::require_finite("latent points", A);
  detail::require_finite("latent points", B);
  // |a - b|^2 = |a|^2 + |b|^2 - 2 a.b can lose all digits for close points;
  // q is tiny, so the direct difference costs nothing extra.
  // The same kernel column as IK's, so every path computes the same k(x, x').
  Matrix out(A.rows(), B.rows());
  Vector b(B.cols());
  for (Index j = 0; j < B.rows(); ++j) {
    b = B.row(j).transpose();
    detail::rbf_column(A, b.data(), params.gamma, params.alpha, out.col(j).data());
  }
  return out;
}

Matrix kernel_matrix(const MatrixRef& X, const KernelParams& params, double jitter) {
  Matrix K = cross_kernel(X, X, params);
  K.diagonal().array() += 1.0 / params.beta + jitter;
  return K;
}

}  // namespace gplvm_ik
