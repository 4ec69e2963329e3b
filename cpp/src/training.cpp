#include "gplvm_ik/training.hpp"

#include <nlopt.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <optional>
#include <sstream>

#include "detail/random.hpp"
#include "detail/validate.hpp"
#include "gplvm_ik/errors.hpp"

namespace gplvm_ik {

const char* to_string(FitStatus status) {
  switch (status) {
    case FitStatus::Converged: return "converged";
    case FitStatus::MaxIterations: return "max_iterations";
    case FitStatus::Stopped: return "stopped";
  }
  return "unknown";
}

const char* to_string(Optimizer optimizer) { return optimizer == Optimizer::Scg ? "scg" : "lbfgs"; }

Optimizer optimizer_from_string(const std::string& name) {
  if (name == "scg") return Optimizer::Scg;
  if (name == "lbfgs" || name == "l-bfgs") return Optimizer::Lbfgs;
  detail::fail("optimizer must be 'scg' or 'lbfgs'; got '" + name + "'");
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

void check_minimize_options(const MinimizeOptions& o, Index n) {
  if (n < 1) detail::fail("the parameter vector must not be empty");
  if (o.max_iters < 0) detail::fail("max_iters must be >= 0; got " + std::to_string(o.max_iters));
  if (!(o.gtol >= 0) || !(o.xtol >= 0) || !(o.ftol >= 0)) detail::fail("gtol, xtol and ftol must be >= 0");
}

bool report(const IterationCallback& cb, int it, int max_it, double f, const Vector& g, int evals) {
  if (!cb) return true;
  IterationInfo info;
  info.iteration = it;
  info.max_iterations = max_it;
  info.objective = f;
  info.gradient_norm = g.size() ? g.cwiseAbs().maxCoeff() : 0.0;
  info.evaluations = evals;
  return cb(info);
}

}  // namespace

// Netlab's scg.m (Nabney), itself Moller (1993), with its stopping rules.
MinimizeResult scg_minimize(const ObjectiveFunction& f, const Vector& x0, const MinimizeOptions& options,
                            const IterationCallback& callback) {
  const Index n = x0.size();
  check_minimize_options(options, n);
  constexpr double sigma0 = 1e-4, lambda_min = 1e-15, lambda_max = 1e100;

  MinimizeResult r;
  Vector x = x0, xnew(n), xplus(n), gplus(n), grad_new(n), grad_old(n), d(n);
  double f_old = f(x, &grad_new);
  r.evaluations = 1;
  if (!std::isfinite(f_old)) detail::fail("the objective is not finite at the starting point");
  grad_old = grad_new;
  d = -grad_new;
  double f_now = f_old, lambda = 1.0, mu = 0, kappa = 0, curvature = 0;
  bool success = true;
  Index n_success = 0;
  r.status = MinimizeStatus::MaxIterations;

  if (grad_new.cwiseAbs().maxCoeff() <= options.gtol) r.status = MinimizeStatus::GradientTolerance;
  for (int it = 1; it <= options.max_iters && r.status == MinimizeStatus::MaxIterations; ++it) {
    if (success) {
      mu = d.dot(grad_new);
      if (mu >= 0) {  // not a descent direction: restart along -g
        d = -grad_new;
        mu = d.dot(grad_new);
      }
      kappa = d.squaredNorm();
      if (kappa < std::numeric_limits<double>::epsilon()) {
        r.status = MinimizeStatus::GradientTolerance;
        break;
      }
      const double sigma = sigma0 / std::sqrt(kappa);
      xplus = x + sigma * d;
      f(xplus, &gplus);
      ++r.evaluations;
      curvature = d.dot(gplus - grad_new) / sigma;
    }
    // Scale the curvature so the model Hessian is positive definite.
    double delta = curvature + lambda * kappa;
    if (delta <= 0) {
      delta = lambda * kappa;
      lambda = lambda - curvature / kappa;
    }
    const double step = -mu / delta;
    xnew = x + step * d;
    const double f_new = f(xnew, nullptr);
    ++r.evaluations;
    // Comparison ratio of actual to predicted decrease.
    const double Delta = std::isfinite(f_new) ? 2.0 * (f_new - f_old) / (step * mu) : -kInf;
    if (Delta >= 0) {
      success = true;
      ++n_success;
      x = xnew;
      f_now = f_new;
    } else {
      success = false;
      f_now = f_old;
    }
    r.iterations = it;
    r.history.push_back(f_now);

    if (success) {
      const double max_step = (step * d).cwiseAbs().maxCoeff();
      if (max_step <= options.xtol && std::abs(f_new - f_old) <= options.ftol * std::max(1.0, std::abs(f_old))) {
        r.status = MinimizeStatus::StepTolerance;
      } else {
        // Save the old gradient BEFORE recomputing: the other order zeroes
        // the conjugacy coefficient below and silently gives steepest descent.
        f_old = f_new;
        grad_old = grad_new;
        f(x, &grad_new);
        ++r.evaluations;
        if (grad_new.cwiseAbs().maxCoeff() <= options.gtol) r.status = MinimizeStatus::GradientTolerance;
      }
    }
    if (!report(callback, it, options.max_iters, f_now, grad_new, r.evaluations)) {
      if (r.status == MinimizeStatus::MaxIterations) r.status = MinimizeStatus::Stopped;
      break;
    }
    if (r.status != MinimizeStatus::MaxIterations) break;

    if (Delta < 0.25) lambda = std::min(4.0 * lambda, lambda_max);
    if (Delta > 0.75) lambda = std::max(0.5 * lambda, lambda_min);

    if (n_success == n) {  // restart every n successful steps
      d = -grad_new;
      n_success = 0;
    } else if (success) {
      const double beta_cg = (grad_old - grad_new).dot(grad_new) / mu;
      d = beta_cg * d - grad_new;
    }
  }
  r.x = x;
  r.f = f_now;
  return r;
}

namespace {

struct LbfgsContext {
  const ObjectiveFunction* f;
  const IterationCallback* callback;
  const MinimizeOptions* options;
  Vector x, g, best_x, best_g;
  double best_f = kInf;
  int evaluations = 0, iterations = 0;
  MinimizeStatus stop_reason = MinimizeStatus::MaxIterations;
  bool forced = false;
  std::exception_ptr error;
  std::vector<double> history;
  nlopt_opt opt = nullptr;
};

double lbfgs_objective(unsigned n, const double* x, double* grad, void* data) {
  auto* c = static_cast<LbfgsContext*>(data);
  try {
    c->x = Eigen::Map<const Vector>(x, n);
    const double v = (*c->f)(c->x, grad ? &c->g : nullptr);
    ++c->evaluations;
    if (grad) {
      if (std::isfinite(v)) Eigen::Map<Vector>(grad, n) = c->g;
      else Eigen::Map<Vector>(grad, n).setZero();
    }
    if (std::isfinite(v) && v < c->best_f && grad) {
      c->best_f = v;
      c->best_x = c->x;
      c->best_g = c->g;
      ++c->iterations;
      c->history.push_back(v);
      const bool go_on = report(*c->callback, c->iterations, c->options->max_iters, v, c->g, c->evaluations);
      if (c->g.cwiseAbs().maxCoeff() <= c->options->gtol) {
        c->stop_reason = MinimizeStatus::GradientTolerance;
        c->forced = true;
      } else if (!go_on) {
        c->stop_reason = MinimizeStatus::Stopped;
        c->forced = true;
      } else if (c->iterations >= c->options->max_iters) {
        c->stop_reason = MinimizeStatus::MaxIterations;
        c->forced = true;
      }
      if (c->forced) nlopt_force_stop(c->opt);
    }
    return std::isfinite(v) ? v : std::numeric_limits<double>::max();
  } catch (...) {
    c->error = std::current_exception();
    c->forced = true;
    nlopt_force_stop(c->opt);
    return std::numeric_limits<double>::max();
  }
}

}  // namespace

MinimizeResult lbfgs_minimize(const ObjectiveFunction& f, const Vector& x0, const MinimizeOptions& options,
                              const IterationCallback& callback) {
  const Index n = x0.size();
  check_minimize_options(options, n);
  MinimizeResult r;
  LbfgsContext c;
  c.f = &f;
  c.callback = &callback;
  c.options = &options;
  c.g.resize(n);
  c.best_x = x0;
  const double f0 = f(x0, &c.g);
  c.evaluations = 1;
  if (!std::isfinite(f0)) detail::fail("the objective is not finite at the starting point");
  c.best_f = f0;
  c.best_g = c.g;
  if (options.max_iters == 0 || c.g.cwiseAbs().maxCoeff() <= options.gtol) {
    r.x = x0;
    r.f = f0;
    r.evaluations = 1;
    r.status = options.max_iters == 0 ? MinimizeStatus::MaxIterations : MinimizeStatus::GradientTolerance;
    return r;
  }
  c.opt = nlopt_create(NLOPT_LD_LBFGS, static_cast<unsigned>(n));
  if (!c.opt) throw std::bad_alloc();
  nlopt_set_min_objective(c.opt, lbfgs_objective, &c);
  nlopt_set_ftol_rel(c.opt, options.ftol);
  nlopt_set_xtol_abs1(c.opt, options.xtol);
  nlopt_set_maxeval(c.opt, std::max(10, 20 * options.max_iters));
  nlopt_set_vector_storage(c.opt, 10);
  std::vector<double> x(x0.data(), x0.data() + n);
  double fmin = 0;
  const nlopt_result code = nlopt_optimize(c.opt, x.data(), &fmin);
  nlopt_destroy(c.opt);
  if (c.error) std::rethrow_exception(c.error);

  r.x = c.best_x;
  r.f = c.best_f;
  r.iterations = c.iterations;
  r.evaluations = c.evaluations;
  r.history = std::move(c.history);
  if (c.forced) r.status = c.stop_reason;
  else if (code == NLOPT_MAXEVAL_REACHED) r.status = MinimizeStatus::MaxIterations;
  else r.status = MinimizeStatus::StepTolerance;  // ftol/xtol reached, or no further progress possible
  return r;
}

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

const char* to_string(BackConstraintKind kind) { return kind == BackConstraintKind::Rbf ? "rbf" : "none"; }

BackConstraintKind back_constraint_from_string(const std::string& name) {
  if (name == "none" || name.empty()) return BackConstraintKind::None;
  if (name == "rbf") return BackConstraintKind::Rbf;
  detail::fail("back_constraints must be None or 'rbf'; got '" + name + "'");
}

namespace {

Matrix active_part(const MatrixRef& Y, const std::vector<Index>& active) {
  Matrix Ya(Y.rows(), static_cast<Index>(active.size()));
  for (size_t k = 0; k < active.size(); ++k) Ya.col(static_cast<Index>(k)) = Y.col(active[k]);
  return Ya;
}

Matrix checked_data(const MatrixRef& Y, const FitOptions& options) {
  const Index q = options.latent_dim;
  if (q < 1) detail::fail("latent_dim must be >= 1; got " + std::to_string(q));
  if (Y.cols() < 1) detail::fail("Y must be [N, D] with D >= 1; got " + detail::shape_of(Y));
  if (Y.rows() <= q) {
    std::ostringstream s;
    s << "Y must be [N, D] with N > latent_dim = " << q << "; got " << detail::shape_of(Y);
    detail::fail(s.str());
  }
  detail::require_finite("Y", Y);
  validate_kernel_params(options.initial_kernel);
  check_minimize_options(options.minimize, 1);
  if (options.dynamics != DynamicsKind::None) {
    if (options.dynamics_order != 1 && options.dynamics_order != 2)
      detail::fail("dynamics order must be 1 or 2; got " + std::to_string(options.dynamics_order));
    validate_dynamics_kernel(options.initial_dynamics);
  }
  if (!(std::isfinite(options.back_constraint_gamma) && options.back_constraint_gamma >= 0))
    detail::fail("the back-constraint width must be finite and >= 0 (0: from the data)");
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
  if (options.inducing < 0) detail::fail("inducing must be >= 0 (0: the exact model)");
  if (options.inducing > 0) {
    if (options.approximation == Approximation::Exact)
      detail::fail("a sparse model needs an approximation: 'vfe', 'dtc' or 'fitc'");
    if (dynamic_ || constrained_)
      detail::fail("inducing points cannot be combined with dynamics or back constraints (their N x N kernels); "
                   "use one or the other");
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
    start = Eigen::LLT<Matrix>(R).solve(X0);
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

FitResult fit_scaled_gplvm(const MatrixRef& Y, const FitOptions& options, const IterationCallback& callback) {
  TrainingObjective objective(Y, options);
  bool first = true;
  const ObjectiveFunction f = [&](const Vector& t, Vector* g) -> double {
    try {
      const double v = objective(t, g);
      if (g && std::isfinite(v)) first = false;
      return v;
    } catch (const NumericalError&) {
      if (first) throw;  // the starting point itself cannot be factorised
      return kInf;       // a trial step too far: the optimiser rejects it
    }
  };
  const Vector& theta = objective.initial_theta();
  const MinimizeResult m = options.optimizer == Optimizer::Scg ? scg_minimize(f, theta, options.minimize, callback)
                                                               : lbfgs_minimize(f, theta, options.minimize, callback);
  FitStatus status = FitStatus::MaxIterations;
  if (m.status == MinimizeStatus::Stopped) status = FitStatus::Stopped;
  else if (m.status == MinimizeStatus::GradientTolerance || m.status == MinimizeStatus::StepTolerance)
    status = FitStatus::Converged;
  return FitResult{objective.model(m.x), status, m.iterations, m.evaluations, m.history};
}

}  // namespace gplvm_ik
