// The objective a fit minimises (TrainingObjective) and its start: the PCA
// latent points, the starting scales, the LLE weights of a topology prior.
#include "gplvm_ik/training.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>

#include "detail/random.hpp"
#include "detail/validate.hpp"
#include "gplvm_ik/errors.hpp"

namespace gplvm_ik {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

}  // namespace

Matrix pca_latent(const MatrixRef& Y, Index latent_dim, std::uint64_t seed) {
  if (latent_dim < 1) detail::fail("latent_dim must be >= 1; got " + std::to_string(latent_dim));
  if (Y.rows() < 2 || Y.cols() < 1) detail::fail("Y must be [N, D] with N >= 2 and D >= 1; got " + detail::shape_of(Y));
  detail::require_finite("Y", Y);
  const Index n = Y.rows(), d = Y.cols();
  const Matrix Yc = Y.rowwise() - Y.colwise().mean();
  const Matrix cov = (Yc.transpose() * Yc) / static_cast<double>(n);
  Eigen::SelfAdjointEigenSolver<Matrix> eig(cov);
  const Vector& values = eig.eigenvalues();  // ascending
  const double top = std::max(values[d - 1], 0.0);
  Matrix X(n, latent_dim);
  detail::SplitMix64 rng(seed);
  for (Index k = 0; k < latent_dim; ++k) {
    const Index idx = d - 1 - k;
    if (idx >= 0 && values[idx] > 1e-12 * top && top > 0) {
      Vector v = eig.eigenvectors().col(idx);
      Index arg = 0;
      v.cwiseAbs().maxCoeff(&arg);
      if (v[arg] < 0) v = -v;
      X.col(k) = Yc * v / std::sqrt(values[idx]);
    } else {
      for (Index i = 0; i < n; ++i) X(i, k) = 0.1 * rng.normal();
    }
  }
  return X;
}

namespace {

Matrix active_part(const MatrixRef& Y, const std::vector<Index>& active) {
  Matrix Ya(Y.rows(), static_cast<Index>(active.size()));
  for (size_t k = 0; k < active.size(); ++k) Ya.col(static_cast<Index>(k)) = Y.col(active[k]);
  return Ya;
}

Matrix checked_data(const MatrixRef& Y, const FitOptions& options) {
  validate_fit_options(options);
  const Index q = options.latent_dim;
  if (Y.cols() < 1) detail::fail("Y must be [N, D] with D >= 1; got " + detail::shape_of(Y));
  if (Y.rows() <= q) {
    std::ostringstream s;
    s << "Y must be [N, D] with N > latent_dim = " << q << "; got " << detail::shape_of(Y);
    detail::fail(s.str());
  }
  detail::require_finite("Y", Y);
  return Y;
}

std::vector<Index> checked_active(const MatrixRef& Y) {
  // Constant columns are left out of L_GP (see varying_columns).
  std::vector<Index> active = varying_columns(Y);
  if (active.empty()) detail::fail("Y has no varying column: every column is constant");
  return active;
}

// The scales a fit starts from, w = 1/std, on the active columns [D_a].
Vector starting_scales(const MatrixRef& Y, const std::vector<Index>& active) {
  const Matrix Ya = active_part(Y, active);
  const Eigen::ArrayXd var = (Ya.rowwise() - Ya.colwise().mean()).array().square().colwise().mean().transpose();
  return var.sqrt().inverse().matrix();
}

// The same over every column [D], 0 on the constant ones: the pose metric
// of back constraints and of the topology prior.
Vector pose_metric(Index d, const std::vector<Index>& active, const Vector& scales) {
  Vector full = Vector::Zero(d);
  for (size_t k = 0; k < active.size(); ++k) full[active[k]] = scales[static_cast<Index>(k)];
  return full;
}

}  // namespace

double default_topology_weight(Index active_dims, Index latent_dim) {
  if (active_dims < 1 || latent_dim < 1) detail::fail("default_topology_weight needs D_a >= 1 and q >= 1");
  return static_cast<double>(active_dims) / static_cast<double>(latent_dim);
}

LleWeights topology_prior_weights(const MatrixRef& Y, Index k) {
  detail::require_finite("Y", Y);
  const std::vector<Index> active = checked_active(Y);
  return lle_weights(Y, k, pose_metric(Y.cols(), active, starting_scales(Y, active)));
}

TrainingObjective::TrainingObjective(const MatrixRef& Y, const FitOptions& options)
    : options_(options),
      Y_(checked_data(Y, options)),
      sequences_(options.sequences),
      active_(checked_active(Y_)),
      n_(Y.rows()),
      q_(options.latent_dim),
      da_(static_cast<Index>(active_.size())),
      nx_(n_ * q_),
      nk_(nx_ + 3 + da_),
      dynamic_(options.dynamics != DynamicsKind::None),
      constrained_(options.back_constraints == BackConstraintKind::Rbf) {
  if (options.inducing > 0) {
    if (options.inducing > n_) {
      std::ostringstream s;
      s << "inducing = " << options.inducing << " is more than the N = " << n_ << " training frames";
      detail::fail(s.str());
    }
    nz_ = options.inducing * q_;
    sparse_.emplace(active_part(Y_, active_), q_, options.inducing, options.approximation);
  } else {
    dense_.emplace(active_part(Y_, active_), q_);
  }
  if (sequences_.empty()) sequences_ = {{0, n_}};
  validate_sequences(sequences_, n_, dynamic_ ? options.dynamics_order + 1 : 1);
  const Matrix Ya = active_part(Y_, active_);
  const Vector scales0 = starting_scales(Y_, active_);
  if (options.dynamics == DynamicsKind::Balanced) dyn_weight_ = static_cast<double>(da_) / static_cast<double>(q_);
  if (dynamic_) prior_.emplace(sequences_, n_, q_, options.dynamics_order);
  if (options.topology != TopologyKind::None) {
    topology_spec_.kind = options.topology;
    topology_spec_.neighbors = options.topology_neighbors;
    topology_spec_.weight = options.topology_weight ? *options.topology_weight : default_topology_weight(da_, q_);
    validate_topology(topology_spec_, n_);
    topology_.emplace(lle_weights(Y_, topology_spec_.neighbors, pose_metric(Y_.cols(), active_, scales0)));
  }

  const Matrix X0 = pca_latent(Ya, q_, options.seed);
  Matrix start = X0;
  if (constrained_) {
    // Back constraints: X = K_bc A over the poses weighted by 1/std, A the
    // (ridge-regularised) solution of K_bc A = the PCA start.
    bc_.weights = pose_metric(Y_.cols(), active_, scales0);
    bc_.gamma = options.back_constraint_gamma > 0 ? options.back_constraint_gamma
                                                  : default_back_constraint_gamma(Y_, bc_.weights);
    Kbc_ = back_constraint_kernel(Y_, Y_, bc_.weights, bc_.gamma);
    Matrix R = Kbc_;
    R.diagonal().array() += 1e-3;
    // K_bc is positive semi-definite, so this cannot fail unless the kernel
    // is wrong; a failed factor would hand the optimiser a garbage start.
    const Eigen::LLT<Matrix> llt(R);
    if (llt.info() != Eigen::Success)
      throw NumericalError("the back-constraint kernel K_bc + 1e-3 I is not positive definite");
    start = llt.solve(X0);
  }
  theta0_.resize(nk_ + (dynamic_ ? 4 : 0) + nz_);
  theta0_.head(nx_) = Eigen::Map<const Vector>(start.data(), nx_);
  theta0_[nx_] = std::log(options.initial_kernel.alpha);
  theta0_[nx_ + 1] = std::log(options.initial_kernel.beta);
  theta0_[nx_ + 2] = std::log(options.initial_kernel.gamma);
  theta0_.segment(nx_ + 3, da_) = scales0.array().log();
  if (dynamic_) {
    const DynamicsKernel& k0 = options.initial_dynamics;
    theta0_.segment(nk_, 4) << std::log(k0.alpha), std::log(k0.gamma), std::log(k0.linear), std::log(k0.beta);
  }
  if (nz_ > 0) {
    const Matrix Z0 = initial_inducing(X0, options.inducing, options.inducing_init, options.seed);
    theta0_.tail(nz_) = Eigen::Map<const Vector>(Z0.data(), nz_);
  }
  w_.resize(da_);
  X_.resize(n_, q_);
}

void TrainingObjective::unpack(const Vector& t, KernelParams& p, Vector& w, DynamicsKernel& dk) const {
  p.alpha = std::exp(t[nx_]);
  p.beta = std::exp(t[nx_ + 1]);
  p.gamma = std::exp(t[nx_ + 2]);
  w = t.segment(nx_ + 3, da_).array().exp();
  dk = options_.initial_dynamics;
  if (dynamic_) {
    dk.alpha = std::exp(t[nk_]);
    dk.gamma = std::exp(t[nk_ + 1]);
    dk.linear = std::exp(t[nk_ + 2]);
    dk.beta = std::exp(t[nk_ + 3]);
  }
}

Matrix TrainingObjective::latent(const Vector& t) const {
  if (t.size() != theta0_.size())
    detail::fail("theta must have " + std::to_string(theta0_.size()) + " entries; got " + std::to_string(t.size()));
  const Eigen::Map<const Matrix> P(t.data(), n_, q_);
  if (constrained_) return Kbc_ * P;
  return P;
}

double TrainingObjective::operator()(const Vector& t, Vector* g) {
  KernelParams p;
  DynamicsKernel dk;
  if (t.size() != theta0_.size())
    detail::fail("theta must have " + std::to_string(theta0_.size()) + " entries; got " + std::to_string(t.size()));
  if (!t.allFinite()) return kInf;
  unpack(t, p, w_, dk);
  if (!w_.allFinite() || !(w_.array() > 0).all()) return kInf;
  for (double v : {p.alpha, p.beta, p.gamma, dk.alpha, dk.gamma, dk.linear, dk.beta})
    if (!(std::isfinite(v) && v > 0)) return kInf;
  X_ = latent(t);
  const Eigen::Map<const Matrix> Z(t.data() + t.size() - nz_, nz_ > 0 ? options_.inducing : 0, q_);
  if (!g) {
    double v = sparse_ ? sparse_->value(X_, Z, p, w_) : dense_->value(X_, p, w_);
    if (dynamic_) v += prior_->value(X_, dk, dyn_weight_);
    if (topology_) v += topology_->value(X_, topology_spec_.weight);
    return v;
  }
  g->resize(t.size());
  double v = 0;
  if (sparse_) {
    v = sparse_->value_and_gradient(X_, Z, p, w_, sgrad_);
    grad_.alpha = sgrad_.base.alpha;
    grad_.beta = sgrad_.base.beta;
    grad_.gamma = sgrad_.base.gamma;
    grad_.w = sgrad_.base.w;
    gX_ = sgrad_.base.X;
    g->tail(nz_) = Eigen::Map<const Vector>(sgrad_.Z.data(), nz_);
  } else {
    v = dense_->value_and_gradient(X_, p, w_, grad_);
    gX_ = grad_.X;
  }
  if (dynamic_) {
    v += prior_->value_and_gradient(X_, dk, dyn_weight_, dgrad_);
    gX_ += dgrad_.X;
    g->segment(nk_, 4) << dgrad_.alpha * dk.alpha, dgrad_.gamma * dk.gamma, dgrad_.linear * dk.linear, dgrad_.beta * dk.beta;
  }
  if (topology_) {
    v += topology_->value_and_gradient(X_, topology_spec_.weight, gTopo_);
    gX_ += gTopo_;
  }
  if (constrained_) {
    Eigen::Map<Matrix> gA(g->data(), n_, q_);
    gA.noalias() = Kbc_.transpose() * gX_;  // dL/dA = K_bc^T dL/dX
  } else {
    g->head(nx_) = Eigen::Map<const Vector>(gX_.data(), nx_);
  }
  (*g)[nx_] = grad_.alpha * p.alpha;  // d/dlog t = t d/dt
  (*g)[nx_ + 1] = grad_.beta * p.beta;
  (*g)[nx_ + 2] = grad_.gamma * p.gamma;
  g->segment(nx_ + 3, da_) = grad_.w.array() * w_.array();
  return v;
}

ScaledGplvm TrainingObjective::model(const Vector& t) {
  KernelParams p;
  DynamicsKernel dk;
  unpack(t, p, w_, dk);
  X_ = latent(t);
  Vector w_full = Vector::Ones(Y_.cols());  // constant columns keep w = 1 (unused)
  for (size_t k = 0; k < active_.size(); ++k) w_full[active_[k]] = w_[static_cast<Index>(k)];
  if (sparse_) {
    const Matrix Z = Eigen::Map<const Matrix>(t.data() + t.size() - nz_, options_.inducing, q_);
    sparse_->value(X_, Z, p, w_);  // find the jitter this point needs
    ScaledGplvm model(Y_, X_, p, w_full, sparse_->last_jitter(), Z, options_.approximation);
    model.set_sequences(sequences_);
    model.set_topology(topology_spec_);
    return model;
  }
  dense_->value(X_, p, w_);  // find the jitter this point needs
  ScaledGplvm model(Y_, X_, p, w_full, dense_->last_jitter());
  model.set_sequences(sequences_);
  model.set_topology(topology_spec_);
  if (dynamic_) {
    DynamicsSpec spec;
    spec.kind = options_.dynamics;
    spec.order = options_.dynamics_order;
    spec.weight = dyn_weight_;
    spec.kernel = dk;
    model.set_dynamics(spec);
  }
  if (constrained_) {
    BackConstraints bc = bc_;
    bc.A = Eigen::Map<const Matrix>(t.data(), n_, q_);
    model.set_back_constraints(std::move(bc));
  }
  return model;
}

}  // namespace gplvm_ik
