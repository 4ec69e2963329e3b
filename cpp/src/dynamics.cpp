#include "gplvm_ik/dynamics.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "detail/blas_threads.hpp"
#include "detail/lapack.hpp"
#include "detail/rbf.hpp"
#include "detail/validate.hpp"
#include "gplvm_ik/errors.hpp"

namespace gplvm_ik {

void validate_sequences(const std::vector<Sequence>& sequences, Index num_points, Index min_length) {
  Index end = 0;
  for (size_t i = 0; i < sequences.size(); ++i) {
    const auto [a, b] = sequences[i];
    std::ostringstream s;
    s << "sequence " << i << " (" << a << ", " << b << ")";
    if (a < 0 || b > num_points) detail::fail(s.str() + " runs outside the data's " + std::to_string(num_points) + " frames");
    // b < a first: with a >= 0 and b <= N, b - a cannot overflow after it.
    if (b < a || b - a < min_length)
      detail::fail(s.str() + " has " + std::to_string(b < a ? Index{0} : b - a) + " frame(s); it needs at least " +
                   std::to_string(min_length));
    if (a < end) detail::fail(s.str() + " overlaps the one before it or is out of order");
    end = b;
  }
}

void validate_dynamics_kernel(const DynamicsKernel& k) {
  for (const auto& [name, v] : {std::pair<const char*, double>{"dynamics alpha", k.alpha}, {"dynamics gamma", k.gamma},
                                {"dynamics linear", k.linear}, {"dynamics beta", k.beta}})
    detail::require_positive(name, v);
}

const char* to_string(DynamicsKind kind) {
  switch (kind) {
    case DynamicsKind::None: return "none";
    case DynamicsKind::Gpdm: return "gpdm";
    case DynamicsKind::Balanced: return "balanced";
  }
  return "unknown";
}

DynamicsKind dynamics_from_string(const std::string& name) {
  if (name == "none" || name.empty()) return DynamicsKind::None;
  if (name == "gpdm") return DynamicsKind::Gpdm;
  if (name == "balanced") return DynamicsKind::Balanced;
  detail::fail("dynamics must be None, 'gpdm' or 'balanced'; got '" + name + "'");
}

// ------------------------------------------------------------ GPDM prior ---

GpdmPrior::GpdmPrior(std::vector<Sequence> sequences, Index num_points, Index latent_dim, int order)
    : sequences_(std::move(sequences)), n_(num_points), q_(latent_dim), order_(order) {
  if (order != 1 && order != 2) detail::fail("dynamics order must be 1 or 2; got " + std::to_string(order));
  if (latent_dim < 1) detail::fail("latent_dim must be >= 1");
  if (sequences_.empty()) detail::fail("dynamics need at least one sequence");
  validate_sequences(sequences_, num_points, order + 1);
  for (const auto& [a, b] : sequences_)
    for (Index t = a + order; t < b; ++t) out_.push_back(t);
  const Index m = num_transitions(), p = order * q_;
  U_.resize(m, p);
  Xout_.resize(m, q_);
  E_.resize(m, m);
  K_.resize(m, m);
  B_.resize(m, q_);
  dU_.resize(m, p);
}

void GpdmPrior::gather_inputs(const MatrixRef& X, Matrix& U, Matrix& Xout) const {
  const Index m = num_transitions();
  U.resize(m, order_ * q_);
  Xout.resize(m, q_);
  for (Index i = 0; i < m; ++i) {
    const Index t = out_[static_cast<size_t>(i)];
    Xout.row(i) = X.row(t);
    for (int o = 0; o < order_; ++o) U.row(i).segment(o * q_, q_) = X.row(t - 1 - o);
  }
}

// Builds K_X (lower triangle) and factorises it, retrying with a little
// jitter (as the GPLVM's K); returns log|K_X|, leaves L in K_.
double GpdmPrior::factorize(const MatrixRef& X, const DynamicsKernel& k) {
  if (X.rows() != n_ || X.cols() != q_) {
    std::ostringstream s;
    s << "X must be [N, q] = [" << n_ << ", " << q_ << "]; got " << detail::shape_of(X);
    detail::fail(s.str());
  }
  detail::require_finite("X", X);
  validate_dynamics_kernel(k);
  gather_inputs(X, U_, Xout_);
  const Index m = num_transitions();
  Vector d2(m);
  detail::rbf_lower(U_, k.gamma, E_.data(), E_.outerStride(), d2.data());
  const double scale = k.alpha + 1.0 / k.beta;
  for (double jitter = 0.0;;) {
    K_.noalias() = k.linear * U_ * U_.transpose();
    for (Index j = 0; j < m; ++j) K_.col(j).tail(m - j) += k.alpha * E_.col(j).tail(m - j);
    K_.diagonal().array() += 1.0 / k.beta + jitter;
    if (detail::potrf_lower(K_) == 0) break;
    jitter = jitter == 0.0 ? 1e-10 * scale : 10.0 * jitter;
    if (jitter > 1e-4 * scale * (1 + 1e-12))
      throw NumericalError("the dynamics kernel matrix K_X is not positive definite even with jitter; check X");
  }
  return 2.0 * K_.diagonal().array().log().sum();
}

double GpdmPrior::value(const MatrixRef& X, const DynamicsKernel& k, double weight) {
  log_det_ = factorize(X, k);
  B_ = Xout_;
  detail::potrs_lower(K_, B_);
  const double q = static_cast<double>(q_);
  return weight * (0.5 * q * log_det_ + 0.5 * (Xout_.array() * B_.array()).sum()) + std::log(k.alpha) +
         std::log(k.gamma) + std::log(k.linear) + std::log(k.beta);
}

double GpdmPrior::value_and_gradient(const MatrixRef& X, const DynamicsKernel& k, double weight,
                                     DynamicsGradient& grad) {
  const double value = this->value(X, k, weight);
  const Index m = num_transitions();
  // G = dL/dK_X = weight (q/2 K_X^-1 - 1/2 B B^T), B = K_X^-1 X_out; full
  // symmetric (the linear part needs both triangles).
  detail::potri_lower(K_);
  K_.triangularView<Eigen::StrictlyUpper>() = K_.transpose();
  K_ *= 0.5 * weight * static_cast<double>(q_);
  K_.noalias() -= (0.5 * weight) * B_ * B_.transpose();
  const Matrix& G = K_;

  Vector scratch(m);
  dU_.setZero();
  const detail::RbfGradientSums sums =
      detail::rbf_gradient_lower(G.data(), E_.data(), m, U_, k.alpha * k.gamma, dU_.data(), scratch.data());
  dU_.noalias() += (2.0 * k.linear) * G * U_;
  grad.alpha = sums.sum_ge + 1.0 / k.alpha;
  grad.gamma = -0.5 * k.alpha * sums.sum_ge_d2 + 1.0 / k.gamma;
  grad.linear = (U_.transpose() * G * U_).trace() + 1.0 / k.linear;
  grad.beta = -sums.trace_g / (k.beta * k.beta) + 1.0 / k.beta;

  // d/dX_out of weight/2 tr(X_out^T K^-1 X_out) is weight B; the inputs'
  // gradients go back to the frames they were taken from.
  grad.X = Matrix::Zero(n_, q_);
  for (Index i = 0; i < m; ++i) {
    const Index t = out_[static_cast<size_t>(i)];
    grad.X.row(t) += weight * B_.row(i);
    for (int o = 0; o < order_; ++o) grad.X.row(t - 1 - o) += dU_.row(i).segment(o * q_, q_);
  }
  return value;
}

// ------------------------------------------------------ prediction (IK) ---

void GpdmPrior::posterior(Matrix& Kinv, Matrix& B) const {
  Kinv = K_;
  detail::potri_lower(Kinv);
  Kinv.triangularView<Eigen::StrictlyUpper>() = Kinv.transpose();
  B = B_;
}

DynamicsPredictor::DynamicsPredictor(const MatrixRef& X, const std::vector<Sequence>& sequences,
                                     const DynamicsSpec& spec)
    : spec_(spec) {
  // The training posterior through the prior's own factorisation (the same
  // kernel matrix and jitter rule as learning), single-threaded: the same
  // numbers in every process, whatever its BLAS thread count.
  const SerialBlas serial;
  GpdmPrior prior(sequences, X.rows(), X.cols(), spec.order);
  prior.value(X, spec.kernel, 1.0);
  prior.posterior(Kinv_, B_);
  Matrix Xout;
  prior.gather_inputs(X, U_, Xout);
}

double DynamicsPredictor::predict(const MatrixRef& recent, Eigen::Ref<Vector> mean, Vector& scratch) const {
  const Index q = B_.cols(), m = U_.rows();
  if (recent.rows() < spec_.order || recent.cols() != q) detail::fail("dynamics prediction needs the last order latent points");
  if (scratch.size() != 2 * m) scratch.resize(2 * m);
  auto k_u = scratch.head(m);
  auto v = scratch.tail(m);
  const DynamicsKernel& k = spec_.kernel;
  double uu = 0;
  for (int o = 0; o < spec_.order; ++o) uu += recent.row(o).squaredNorm();
  for (Index i = 0; i < m; ++i) {
    double d2 = 0, dot = 0;
    for (int o = 0; o < spec_.order; ++o)
      for (Index a = 0; a < q; ++a) {
        const double ui = U_(i, o * q + a), r = recent(o, a);
        d2 += (ui - r) * (ui - r);
        dot += ui * r;
      }
    k_u[i] = k.alpha * std::exp(-0.5 * k.gamma * d2) + k.linear * dot;
  }
  mean.noalias() = B_.transpose() * k_u;
  v.noalias() = Kinv_ * k_u;
  const double kuu = k.alpha + k.linear * uu + 1.0 / k.beta;
  return std::max(kuu - k_u.dot(v), 1.0 / k.beta);
}

// ------------------------------------------------------ back constraints ---

Matrix back_constraint_kernel(const MatrixRef& Ya, const MatrixRef& Yb, const VectorRef& weights, double gamma) {
  if (Ya.cols() != weights.size() || Yb.cols() != weights.size()) {
    std::ostringstream s;
    s << "poses must be [*, D] with D = " << weights.size() << "; got " << detail::shape_of(Ya) << " and "
      << detail::shape_of(Yb);
    detail::fail(s.str());
  }
  // Distances are the same about any centre; about Yb's mean the expansion
  // |a|^2 + |b|^2 - 2 a.b below has no cancellation to speak of. About the
  // origin it has: a column that barely varies (a hinge's off-axis
  // quaternion entry, std 1e-9 about a mean near 1) weighted by 1/std gives
  // entries of 1e9 whose squares (1e18) swamp the distances (~D) by
  // rounding, and K_bc stops being positive semi-definite.
  const Eigen::RowVectorXd centre = Yb.rows() > 0 ? Eigen::RowVectorXd(Yb.colwise().mean())
                                                  : Eigen::RowVectorXd::Zero(Yb.cols());
  const Matrix A = (Ya.rowwise() - centre) * weights.asDiagonal(), B = (Yb.rowwise() - centre) * weights.asDiagonal();
  Matrix K = -2.0 * A * B.transpose();
  K.colwise() += A.rowwise().squaredNorm();
  K.rowwise() += B.rowwise().squaredNorm().transpose();
  return (-0.5 * gamma * K.array().max(0.0)).exp().matrix();
}

double default_back_constraint_gamma(const MatrixRef& Y, const VectorRef& weights) {
  const Index n = Y.rows(), m = std::min<Index>(n, 1000);
  Matrix S(m, Y.cols());
  for (Index i = 0; i < m; ++i) S.row(i) = Y.row(m > 1 ? i * (n - 1) / (m - 1) : 0);
  const Matrix V = S * weights.asDiagonal();
  std::vector<double> d2;
  d2.reserve(static_cast<size_t>(m * (m - 1) / 2));
  for (Index j = 0; j < m; ++j)
    for (Index i = j + 1; i < m; ++i) d2.push_back((V.row(i) - V.row(j)).squaredNorm());
  if (d2.empty()) return 1.0;
  std::nth_element(d2.begin(), d2.begin() + static_cast<std::ptrdiff_t>(d2.size() / 2), d2.end());
  const double med = d2[d2.size() / 2];
  return med > 0 ? 1.0 / med : 1.0;
}

}  // namespace gplvm_ik
