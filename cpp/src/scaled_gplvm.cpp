#include "gplvm_ik/scaled_gplvm.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <utility>

#include "detail/binary_io.hpp"
#include "detail/lapack.hpp"
#include "detail/blas_threads.hpp"
#include "detail/rbf.hpp"
#include "detail/validate.hpp"
#include "gplvm_ik/errors.hpp"
#include "gplvm_ik/io.hpp"
#include "gplvm_ik/sparse.hpp"

namespace gplvm_ik {

namespace {

void check_data(const MatrixRef& Y, Index latent_dim) {
  if (latent_dim < 1) detail::fail("latent_dim must be >= 1; got " + std::to_string(latent_dim));
  if (Y.rows() < 1 || Y.cols() < 1) detail::fail("Y must be [N, D] with N >= 1 and D >= 1; got " + detail::shape_of(Y));
  detail::require_finite("Y", Y);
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
  if (latent_dim < 1) detail::fail("latent_dim must be >= 1; got " + std::to_string(latent_dim));
  set_data(Y);
}

void SgplvmObjective::set_data(const MatrixRef& Y) {
  check_data(Y, latent_dim_);
  const Index n = Y.rows(), d = Y.cols();
  mean_ = Y.colwise().mean().transpose();
  Yc_ = Y.rowwise() - mean_.transpose();
  E_.resize(n, n);  // no-ops when the shape is unchanged
  K_.resize(n, n);
  A_.resize(n, d);
  yc_dot_a_.resize(d);
  col_m_.resize(n);
  col_d2_.resize(n);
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

// Builds E and K and factorises K (retrying with jitter unless fixed_jitter
// >= 0). Leaves L in the lower triangle of K_ and returns log|K|.
double SgplvmObjective::factorize(const MatrixRef& X, const KernelParams& p, const VectorRef& w,
                                  double fixed_jitter) {
  check_arguments(X, p, w);
  detail::rbf_lower(X, p.gamma, E_.data(), E_.outerStride(), col_d2_.data());
  const double scale = p.alpha + 1.0 / p.beta;
  double jitter = fixed_jitter >= 0 ? fixed_jitter : 0.0;
  for (;;) {
    fill_kernel_lower(E_, p, jitter, K_);
    const detail::SmallProblemBlasThreads serial(num_points(), detail::kSerialPotrfMax);
    if (detail::potrf_lower(K_) == 0) break;
    if (fixed_jitter >= 0) throw NumericalError(jitter_failure(jitter));
    jitter = jitter == 0.0 ? jitter_policy_.initial * scale : jitter * jitter_policy_.factor;
    if (jitter > jitter_policy_.max * scale * (1 + 1e-12))
      throw NumericalError(jitter_failure(jitter / jitter_policy_.factor));
  }
  jitter_used_ = jitter;
  return 2.0 * K_.diagonal().array().log().sum();
}

// L_GP from log|K| and yc_dot_a_ (Yc_k^T A_k).
double SgplvmObjective::assemble(const MatrixRef& X, const KernelParams& p, const VectorRef& w,
                                 double log_det) const {
  const double n = static_cast<double>(num_points()), d = static_cast<double>(output_dim());
  return 0.5 * d * log_det + 0.5 * (w.array().square() * yc_dot_a_.array()).sum() + 0.5 * X.squaredNorm() +
         std::log(p.alpha) + std::log(p.beta) + std::log(p.gamma) - n * w.array().log().sum();
}

double SgplvmObjective::value_at_jitter(const MatrixRef& X, const KernelParams& params, const VectorRef& w,
                                        double jitter) {
  const detail::SmallProblemBlasThreads serial(num_points(), detail::kSerialMax);
  const double log_det = factorize(X, params, w, jitter);
  A_ = Yc_;
  detail::potrs_lower(K_, A_);
  yc_dot_a_ = (Yc_.array() * A_.array()).colwise().sum().transpose();
  return assemble(X, params, w, log_det);
}

double SgplvmObjective::value(const MatrixRef& X, const KernelParams& params, const VectorRef& w) {
  return value_at_jitter(X, params, w, -1.0);
}

double SgplvmObjective::value_and_gradient(const MatrixRef& X, const KernelParams& p, const VectorRef& w,
                                           SgplvmGradient& grad) {
  const detail::SmallProblemBlasThreads serial(num_points(), detail::kSerialMax);
  const double log_det = factorize(X, p, w, -1.0);
  const Index n = num_points(), d = output_dim(), q = latent_dim_;
  grad.X.resize(n, q);
  grad.w.resize(d);

  // K^-1 (lower triangle, in place of L), then A = K^-1 Yc as a symmetric
  // product: at gemm speed, unlike two triangular solves.
  detail::potri_lower(K_);
  detail::symm_lower(K_, Yc_, A_);
  yc_dot_a_ = (Yc_.array() * A_.array()).colwise().sum().transpose();
  const double value = assemble(X, p, w, log_det);

  // dL/dw_k = w_k Yc_k^T A_k - N / w_k.
  grad.w = w.array() * yc_dot_a_.array() - static_cast<double>(n) / w.array();

  // G = D/2 K^-1 - 1/2 (A W)(A W)^T, lower triangle, in place of K^-1.
  A_ = A_ * w.asDiagonal();  // in place: a diagonal product does not alias
  detail::syrk_lower(-0.5, A_, 0.5 * static_cast<double>(d), K_);

  // Kernel and latent gradients: one pass over the lower triangle of G and E.
  const detail::RbfGradientSums sums =
      detail::rbf_gradient_lower(K_.data(), E_.data(), n, X, p.alpha * p.gamma, grad.X.data(), col_m_.data());
  grad.X += X;
  grad.alpha = sums.sum_ge + 1.0 / p.alpha;
  grad.gamma = -0.5 * p.alpha * sums.sum_ge_d2 + 1.0 / p.gamma;
  grad.beta = -sums.trace_g / (p.beta * p.beta) + 1.0 / p.beta;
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

std::vector<Index> varying_columns(const MatrixRef& Y) {
  std::vector<Index> out;
  for (Index k = 0; k < Y.cols(); ++k) {
    const double lo = Y.col(k).minCoeff(), hi = Y.col(k).maxCoeff();
    const double scale = 1.0 + std::max(std::abs(lo), std::abs(hi));
    if (hi - lo > 1e-12 * scale) out.push_back(k);
  }
  return out;
}

// Validates a model's parameters and returns its varying columns of Y and
// their scales (what L_GP and prediction use).
void ScaledGplvm::prepare(const MatrixRef& Z, Matrix& Ya, Vector& wa) {
  if (!(std::isfinite(jitter_) && jitter_ >= 0))
    detail::fail("jitter must be finite and >= 0; got " + std::to_string(jitter_));
  if (X_.cols() < 1) detail::fail("X must be [N, q] with q >= 1; got " + detail::shape_of(X_));
  check_data(Y_, X_.cols());
  if (w_.size() != Y_.cols())
    detail::fail("w must have D = " + std::to_string(Y_.cols()) + " entries; got " + std::to_string(w_.size()));
  // Past this size squares and sums overflow (a corrupt file, not data).
  constexpr double kLargest = 1e100;
  for (const auto& [name, largest] :
       {std::pair<const char*, double>{"Y", Y_.cwiseAbs().maxCoeff()},
        {"X", X_.cwiseAbs().maxCoeff()},
        {"Z", Z.size() ? Z.cwiseAbs().maxCoeff() : 0.0},
        {"w", w_.cwiseAbs().maxCoeff()},
        {"kernel parameter", std::max({kernel_.alpha, kernel_.beta, kernel_.gamma})}}) {
    if (!(largest <= kLargest)) {
      std::ostringstream s;
      s << name << " entries must be at most 1e100 in magnitude; got " << largest;
      detail::fail(s.str());
    }
  }
  active_ = varying_columns(Y_);
  if (active_.empty()) detail::fail("Y has no varying column: every column is constant");
  const Index n = Y_.rows(), da = static_cast<Index>(active_.size());
  Ya.resize(n, da);
  wa.resize(da);
  for (Index k = 0; k < da; ++k) {
    Ya.col(k) = Y_.col(active_[static_cast<size_t>(k)]);
    wa[k] = w_[active_[static_cast<size_t>(k)]];
  }
  mean_ = Y_.colwise().mean().transpose();
  sequences_ = {{0, n}};
}

ScaledGplvm::ScaledGplvm(const MatrixRef& Y, const MatrixRef& X, const KernelParams& kernel, const VectorRef& w,
                         double jitter)
    : Y_(Y), X_(X), kernel_(kernel), w_(w), jitter_(jitter) {
  Matrix Ya;
  Vector wa;
  prepare(Matrix(), Ya, wa);
  const SerialBlas serial;  // the same K^-1 in every process
  SgplvmObjective objective(Ya, X.cols());
  // Exactly the jitter the fit settled on, no retries: the same numbers.
  objective_ = objective.value_at_jitter(X, kernel, wa, jitter);
  L_ = objective.cholesky_factor();
  L_.triangularView<Eigen::StrictlyUpper>().setZero();
  A_ = Matrix::Zero(Y.rows(), Y.cols());
  for (Index k = 0; k < Ya.cols(); ++k) A_.col(active_[static_cast<size_t>(k)]) = objective.solved_data().col(k);
  Kinv_ = L_;
  detail::potri_lower(Kinv_);
  Kinv_.triangularView<Eigen::StrictlyUpper>() = Kinv_.transpose();
  if (!std::isfinite(objective_) || !A_.allFinite() || !Kinv_.allFinite())
    detail::fail("the model's numbers overflow (L_GP, K^-1 or K^-1 (Y - mean) is not finite): check Y, X, w and the "
                 "kernel parameters");
}

ScaledGplvm::ScaledGplvm(const MatrixRef& Y, const MatrixRef& X, const KernelParams& kernel, const VectorRef& w,
                         double jitter, const MatrixRef& Z, Approximation approximation)
    : Y_(Y), X_(X), kernel_(kernel), w_(w), jitter_(jitter), approximation_(approximation), Z_(Z) {
  if (approximation == Approximation::Exact) {
    *this = ScaledGplvm(Y, X, kernel, w, jitter);
    return;
  }
  Matrix Ya;
  Vector wa;
  prepare(Z, Ya, wa);
  const SerialBlas serial;  // the same prediction terms in every process
  SparseObjective objective(Ya, X.cols(), Z.rows(), approximation);
  objective_ = objective.value_at_jitter(X, Z, kernel, wa, jitter);
  Matrix Aa;
  objective.prediction_terms(Aa, Kinv_);
  A_ = Matrix::Zero(Z.rows(), Y.cols());
  for (Index k = 0; k < Ya.cols(); ++k) A_.col(active_[static_cast<size_t>(k)]) = Aa.col(k);
  if (!std::isfinite(objective_) || !A_.allFinite() || !Kinv_.allFinite())
    detail::fail("the model's numbers overflow (the objective or its inducing-point terms are not finite): check Y, "
                 "X, Z, w and the kernel parameters");
}

void ScaledGplvm::set_trial_starts(std::vector<Index> starts) {
  if (starts.empty() || starts.front() != 0) detail::fail("trial starts must begin with 0");
  for (size_t i = 0; i < starts.size(); ++i) {
    if (starts[i] < 0 || starts[i] >= num_points())
      detail::fail("trial start " + std::to_string(starts[i]) + " is outside [0, N = " + std::to_string(num_points()) + ")");
    if (i > 0 && starts[i] <= starts[i - 1]) detail::fail("trial starts must be strictly increasing");
  }
  trial_starts_ = std::move(starts);
  sequences_.clear();
  for (size_t i = 0; i < trial_starts_.size(); ++i)
    sequences_.emplace_back(trial_starts_[i], i + 1 < trial_starts_.size() ? trial_starts_[i + 1] : num_points());
}

void ScaledGplvm::set_sequences(std::vector<Sequence> sequences) {
  if (sequences.empty()) detail::fail("a model needs at least one sequence");
  validate_sequences(sequences, num_points(), 1);
  if (dynamics_.enabled()) validate_sequences(sequences, num_points(), dynamics_.order + 1);
  std::vector<Index> starts;
  for (const auto& s : sequences) starts.push_back(s.first);
  trial_starts_ = std::move(starts);
  sequences_ = std::move(sequences);
}

void ScaledGplvm::set_dynamics(const DynamicsSpec& spec) {
  if (spec.enabled()) {
    if (is_sparse()) detail::fail("dynamics are not available for sparse models (their N x N dynamics kernel)");
    if (spec.order != 1 && spec.order != 2) detail::fail("dynamics order must be 1 or 2");
    validate_dynamics_kernel(spec.kernel);
    detail::require_positive("dynamics weight", spec.weight);
    validate_sequences(sequences_, num_points(), spec.order + 1);
  }
  dynamics_ = spec;
}

void ScaledGplvm::set_topology(const TopologySpec& spec) {
  validate_topology(spec, num_points());
  topology_ = spec.enabled() ? spec : TopologySpec{};
}

void ScaledGplvm::set_rig_json(std::string description) {
  if (!detail::valid_utf8(description)) detail::fail("the rig description must be UTF-8 text");
  rig_json_ = std::move(description);
}

void ScaledGplvm::set_back_constraints(BackConstraints bc) {
  if (!(bc.gamma == 0.0 || (std::isfinite(bc.gamma) && bc.gamma > 0)))
    detail::fail("the back-constraint width gamma must be 0 (none) or finite and > 0");
  if (bc.enabled()) {
    if (is_sparse()) detail::fail("back constraints are not available for sparse models (their N x N kernel)");
    if (!std::isfinite(bc.gamma)) detail::fail("the back-constraint width gamma must be finite and > 0");
    if (bc.A.rows() != num_points() || bc.A.cols() != latent_dim()) {
      std::ostringstream s;
      s << "back-constraint weights A must be [N, q] = [" << num_points() << ", " << latent_dim() << "]; got "
        << detail::shape_of(bc.A);
      detail::fail(s.str());
    }
    if (bc.weights.size() != output_dim()) detail::fail("back-constraint pose weights must have D entries");
    detail::require_finite("back-constraint A", bc.A);
    detail::require_finite("back-constraint pose weights", bc.weights);
  }
  back_constraints_ = std::move(bc);
}

Matrix ScaledGplvm::back_project(const MatrixRef& Y) const {
  if (!back_constraints_.enabled()) detail::fail("this model has no back constraints (fit with back_constraints='rbf')");
  if (Y.cols() != output_dim()) {
    std::ostringstream s;
    s << "Y must be [M, D] with D = " << output_dim() << "; got " << detail::shape_of(Y);
    detail::fail(s.str());
  }
  detail::require_finite("Y", Y);
  const BackConstraints& bc = back_constraints_;
  return back_constraint_kernel(Y, Y_, bc.weights, bc.gamma) * bc.A;
}

Prediction ScaledGplvm::predict(const MatrixRef& Xnew) const {
  if (Xnew.cols() != latent_dim()) {
    std::ostringstream s;
    s << "Xnew must be [M, q] with q = " << latent_dim() << "; got " << detail::shape_of(Xnew);
    detail::fail(s.str());
  }
  detail::require_finite("Xnew", Xnew);
  const Matrix Kx = cross_kernel(Xnew, support_points(), kernel_);  // [M, S]
  Prediction out;
  out.mean = (Kx * A_).rowwise() + mean_.transpose();
  if (is_sparse()) {  // sigma^2 = kxx - k^T P k, guarded like the IK's
    const double kxx = kernel_.alpha + 1.0 / kernel_.beta;
    out.variance = (kxx - ((Kx * Kinv_).array() * Kx.array()).rowwise().sum()).max(1e-12 * kxx).matrix();
    return out;
  }
  const Matrix V = L_.triangularView<Eigen::Lower>().solve(Kx.transpose());  // [N, M]
  const double kxx = kernel_.alpha + 1.0 / kernel_.beta;
  out.variance = (kxx - V.colwise().squaredNorm().array()).transpose();
  return out;
}

void ScaledGplvm::save(const std::string& path) const { save_model(*this, path); }
ScaledGplvm ScaledGplvm::load(const std::string& path) { return load_model(path); }

}  // namespace gplvm_ik
