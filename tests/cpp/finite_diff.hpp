#pragma once
// One finite-difference harness for every analytic derivative in the
// project (in the spirit of manif/Sophus): central differences of a scalar
// function (gradients) or of a vector function (Jacobians).
#include <algorithm>
#include <functional>

#include "gplvm_ik/types.hpp"

namespace gplvm_ik::test {

// d f / d x by central differences with a step relative to |x_i|.
inline Vector central_gradient(const std::function<double(const Vector&)>& f, const Vector& x, double h = 1e-6) {
  Vector g(x.size());
  for (Index i = 0; i < x.size(); ++i) {
    const double step = h * std::max(1.0, std::abs(x[i]));
    Vector xp = x, xm = x;
    xp[i] += step;
    xm[i] -= step;
    g[i] = (f(xp) - f(xm)) / (2 * step);
  }
  return g;
}

// J[m, n] = d f / d x for f: R^n -> R^m.
inline Matrix central_jacobian(const std::function<Vector(const Vector&)>& f, const Vector& x, double h = 1e-6) {
  const Vector f0 = f(x);
  Matrix J(f0.size(), x.size());
  for (Index i = 0; i < x.size(); ++i) {
    const double step = h * std::max(1.0, std::abs(x[i]));
    Vector xp = x, xm = x;
    xp[i] += step;
    xm[i] -= step;
    J.col(i) = (f(xp) - f(xm)) / (2 * step);
  }
  return J;
}

// |analytic - numeric| / max(|numeric|, floor), Frobenius norms.
template <typename A, typename B>
double relative_error(const Eigen::MatrixBase<A>& analytic, const Eigen::MatrixBase<B>& numeric,
                      double floor = 1e-8) {
  return (analytic - numeric).norm() / std::max(numeric.norm(), floor);
}

}  // namespace gplvm_ik::test
