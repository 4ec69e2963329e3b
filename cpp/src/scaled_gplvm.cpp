#include "gplvm_ik/scaled_gplvm.hpp"

#include <cmath>
#include <sstream>

#include "detail/lapack.hpp"
#include "detail/validate.hpp"
#include "gplvm_ik/errors.hpp"
#include "gplvm_ik/io.hpp"

namespace gplvm_ik {

namespace {

void check_data(const MatrixRef& Y, Index latent_dim) {
  if (latent_dim < 1) detail::fail("latent_dim must be >= 1; got " + std::to_string(latent_dim));
  if (Y.rows() < 1 || Y.cols() < 1) detail::fail("Y must be [N, D] with N >= 1 and D >= 1; got " + detail::shape_of(Y));
  detail::require_finite("Y", Y);
}

// Lower triangle of E_ij = exp(-gamma/2 |x_i - x_j|^2), one column at a time
// so that the exponentials vectorise. col_d2 is scratch of length N.
void fill_rbf_lower(const MatrixRef& X, double gamma, Matrix& E, Vector& col_d2) {
  const Index n = X.rows();
  for (Index j = 0; j < n; ++j) {
    const Index len = n - j;
    auto d2 = col_d2.head(len);
    d2.setZero();
    for (Index c = 0; c < X.cols(); ++c)
      d2.array() += (X.col(c).tail(len).array() - X(j, c)).square();
    E.col(j).tail(len).array() = (-0.5 * gamma * d2.array()).exp();
  }
}

void fill_kernel_lower(const Matrix& E, const KernelParams& p, double jitter, Matrix& K) {
  const Index n = E.rows();
  for (Index j = 0; j < n; ++j) K.col(j).tail(n - j) = p.alpha * E.col(j).tail(n - j);
  K.diagonal().array() += 1.0 / p.beta + jitter;
}

std::string jitter_failure(double jitter) {
  std::ostringstream s;
  s << "kernel matrix K is not positive definite even with diagonal jitter " << jitter
    << " (latent points nearly coincide and 1/beta is too small); check X and beta";
  return s.str();
}

}  // namespace

SgplvmObjective::SgplvmObjective(const MatrixRef& Y, Index latent_dim, JitterPolicy jitter)
    : latent_dim_(latent_dim), jitter_policy_(jitter) {
  check_data(Y, latent_dim);
  const Index n = Y.rows(), d = Y.cols();
  mean_ = Y.colwise().mean().transpose();
  Yc_ = Y.rowwise() - mean_.transpose();
  E_.resize(n, n);
  K_.resize(n, n);
  A_.resize(n, d);
  yc_dot_a_.resize(d);
  col_m_.resize(n);
  col_d2_.resize(n);
  col_diff_.resize(n);
}

void SgplvmObjective::check_arguments(const MatrixRef& X, const KernelParams& params, const VectorRef& w) const {
  if (X.rows() != num_points() || X.cols() != latent_dim_) {
    std::ostringstream s;
    s << "X must be [N, q] = [" << num_points() << ", " << latent_dim_ << "]; got " << detail::shape_of(X);
    detail::fail(s.str());
  }
  detail::require_finite("X", X);
  validate_kernel_params(params);
  if (w.size() != output_dim()) {
    std::ostringstream s;
    s << "w must have D = " << output_dim() << " entries; got " << w.size();
    detail::fail(s.str());
  }
  for (Index k = 0; k < w.size(); ++k) detail::require_positive("w[" + std::to_string(k) + "]", w[k]);
}

// Builds E and K, factorises K (with jitter retries), solves A = K^-1 Yc and
// returns L_GP. Leaves the factor L in K_ and A in A_.
double SgplvmObjective::factor_and_solve(const MatrixRef& X, const KernelParams& p, const VectorRef& w,
                                         double fixed_jitter) {
  check_arguments(X, p, w);
  const Index n = num_points(), d = output_dim();
  fill_rbf_lower(X, p.gamma, E_, col_d2_);

  const double scale = p.alpha + 1.0 / p.beta;
  double jitter = fixed_jitter >= 0 ? fixed_jitter : 0.0;
  for (;;) {
    fill_kernel_lower(E_, p, jitter, K_);
    if (detail::potrf_lower(K_) == 0) break;
    if (fixed_jitter >= 0) throw NumericalError(jitter_failure(jitter));
    jitter = jitter == 0.0 ? jitter_policy_.initial * scale : jitter * jitter_policy_.factor;
    if (jitter > jitter_policy_.max * scale * (1 + 1e-12)) throw NumericalError(jitter_failure(jitter / jitter_policy_.factor));
  }
  jitter_used_ = jitter;

  const double log_det = 2.0 * K_.diagonal().array().log().sum();
  A_ = Yc_;
  detail::potrs_lower(K_, A_);
  yc_dot_a_ = (Yc_.array() * A_.array()).colwise().sum().transpose();

  double value = 0.5 * static_cast<double>(d) * log_det;
  value += 0.5 * (w.array().square() * yc_dot_a_.array()).sum();
  value += 0.5 * X.squaredNorm();
  value += std::log(p.alpha) + std::log(p.beta) + std::log(p.gamma);
  value -= static_cast<double>(n) * w.array().log().sum();
  return value;
}

double SgplvmObjective::value(const MatrixRef& X, const KernelParams& params, const VectorRef& w) {
  return factor_and_solve(X, params, w, -1.0);
}

double SgplvmObjective::value_at_jitter(const MatrixRef& X, const KernelParams& params, const VectorRef& w,
                                        double jitter) {
  return factor_and_solve(X, params, w, jitter);
}

double SgplvmObjective::value_and_gradient(const MatrixRef& X, const KernelParams& p, const VectorRef& w,
                                           SgplvmGradient& grad) {
  const double value = factor_and_solve(X, p, w, -1.0);
  const Index n = num_points(), d = output_dim(), q = latent_dim_;
  grad.X.resize(n, q);
  grad.w.resize(d);

  // dL/dw_k = w_k Yc_k^T A_k - N / w_k.
  grad.w = w.array() * yc_dot_a_.array() - static_cast<double>(n) / w.array();

  // G = D/2 K^-1 - 1/2 (A W)(A W)^T, lower triangle, in place of L.
  detail::potri_lower(K_);
  A_ = A_ * w.asDiagonal();  // in place: a diagonal product does not alias
  detail::syrk_lower(-0.5, A_, 0.5 * static_cast<double>(d), K_);

  // Kernel and latent gradients over the lower triangle (G and E symmetric).
  double sum_ge = 0.0, sum_ge_d2 = 0.0, trace_g = 0.0;
  const double c = -2.0 * p.alpha * p.gamma;
  grad.X.setZero();
  for (Index j = 0; j < n; ++j) {
    const double gjj = K_(j, j);
    trace_g += gjj;
    sum_ge += gjj;
    const Index len = n - j - 1;
    if (len == 0) continue;
    auto m = col_m_.head(len);
    auto d2 = col_d2_.head(len);
    auto diff = col_diff_.head(len);
    m.array() = K_.col(j).tail(len).array() * E_.col(j).tail(len).array();
    sum_ge += 2.0 * m.sum();
    d2.setZero();
    for (Index k = 0; k < q; ++k) {
      diff.array() = X.col(k).tail(len).array() - X(j, k);
      d2.array() += diff.array().square();
      diff.array() *= m.array();
      grad.X.col(k).tail(len) += c * diff;
      grad.X(j, k) -= c * diff.sum();
    }
    sum_ge_d2 += 2.0 * m.dot(d2);
  }
  grad.X += X;
  grad.alpha = sum_ge + 1.0 / p.alpha;
  grad.gamma = -0.5 * p.alpha * sum_ge_d2 + 1.0 / p.gamma;
  grad.beta = -trace_g / (p.beta * p.beta) + 1.0 / p.beta;
  return value;
}

ObjectiveResult sgplvm_objective(const MatrixRef& Y, const MatrixRef& X, const KernelParams& params,
                                 const VectorRef& w) {
  if (X.cols() < 1) detail::fail("X must be [N, q] with q >= 1; got " + detail::shape_of(X));
  SgplvmObjective objective(Y, X.cols());
  ObjectiveResult result;
  result.value = objective.value_and_gradient(X, params, w, result.gradient);
  result.jitter = objective.last_jitter();
  return result;
}

ScaledGplvm::ScaledGplvm(const MatrixRef& Y, const MatrixRef& X, const KernelParams& kernel, const VectorRef& w,
                         double jitter)
    : Y_(Y), X_(X), kernel_(kernel), w_(w), jitter_(jitter) {
  if (!(std::isfinite(jitter) && jitter >= 0))
    detail::fail("jitter must be finite and >= 0; got " + std::to_string(jitter));
  if (X.cols() < 1) detail::fail("X must be [N, q] with q >= 1; got " + detail::shape_of(X));
  SgplvmObjective objective(Y, X.cols());
  // Exactly the jitter the fit settled on, no retries: the same numbers.
  objective_ = objective.value_at_jitter(X, kernel, w, jitter);
  mean_ = objective.mean();
  L_ = objective.cholesky_factor();
  L_.triangularView<Eigen::StrictlyUpper>().setZero();
  A_ = objective.solved_data();
  Kinv_ = L_;
  detail::potri_lower(Kinv_);
  Kinv_.triangularView<Eigen::StrictlyUpper>() = Kinv_.transpose();
}

Prediction ScaledGplvm::predict(const MatrixRef& Xnew) const {
  if (Xnew.cols() != latent_dim()) {
    std::ostringstream s;
    s << "Xnew must be [M, q] with q = " << latent_dim() << "; got " << detail::shape_of(Xnew);
    detail::fail(s.str());
  }
  detail::require_finite("Xnew", Xnew);
  const Matrix Kx = cross_kernel(Xnew, X_, kernel_);  // [M, N]
  Prediction out;
  out.mean = (Kx * A_).rowwise() + mean_.transpose();
  const Matrix V = L_.triangularView<Eigen::Lower>().solve(Kx.transpose());  // [N, M]
  const double kxx = kernel_.alpha + 1.0 / kernel_.beta;
  out.variance = (kxx - V.colwise().squaredNorm().array()).transpose();
  return out;
}

void ScaledGplvm::save(const std::string& path) const { save_model(*this, path); }
ScaledGplvm ScaledGplvm::load(const std::string& path) { return load_model(path); }

}  // namespace gplvm_ik
