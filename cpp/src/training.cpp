#include "gplvm_ik/training.hpp"

#include <nlopt.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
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

FitResult fit_scaled_gplvm(const MatrixRef& Y, const FitOptions& options, const IterationCallback& callback) {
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
  const Index n = Y.rows(), d = Y.cols();

  // Constant columns are left out of L_GP (see varying_columns).
  const std::vector<Index> active = varying_columns(Y);
  if (active.empty()) detail::fail("Y has no varying column: every column is constant");
  Matrix Ya(n, static_cast<Index>(active.size()));
  for (size_t k = 0; k < active.size(); ++k) Ya.col(static_cast<Index>(k)) = Y.col(active[k]);
  const Index da = Ya.cols();
  const Vector stdev = ((Ya.rowwise() - Ya.colwise().mean()).array().square().colwise().mean()).sqrt().transpose();

  SgplvmObjective objective(Ya, q);
  SgplvmGradient grad;
  const Index nx = n * q;
  Vector theta(nx + 3 + da);
  const Matrix X0 = pca_latent(Ya, q, options.seed);
  theta.head(nx) = Eigen::Map<const Vector>(X0.data(), nx);
  theta[nx] = std::log(options.initial_kernel.alpha);
  theta[nx + 1] = std::log(options.initial_kernel.beta);
  theta[nx + 2] = std::log(options.initial_kernel.gamma);
  theta.tail(da) = (1.0 / stdev.array()).log();

  auto unpack = [&](const Vector& t, KernelParams& p, Vector& w) {
    p.alpha = std::exp(t[nx]);
    p.beta = std::exp(t[nx + 1]);
    p.gamma = std::exp(t[nx + 2]);
    w = t.tail(da).array().exp();
  };
  Vector w(da);
  bool first = true;
  const ObjectiveFunction f = [&](const Vector& t, Vector* g) -> double {
    KernelParams p;
    unpack(t, p, w);
    const bool finite = t.allFinite() && std::isfinite(p.alpha) && std::isfinite(p.beta) && std::isfinite(p.gamma) &&
                        w.allFinite() && p.alpha > 0 && p.beta > 0 && p.gamma > 0 && (w.array() > 0).all();
    if (!finite) return kInf;
    const Eigen::Map<const Matrix> X(t.data(), n, q);
    try {
      if (!g) return objective.value(X, p, w);
      const double v = objective.value_and_gradient(X, p, w, grad);
      g->resize(t.size());
      g->head(nx) = Eigen::Map<const Vector>(grad.X.data(), nx);
      (*g)[nx] = grad.alpha * p.alpha;  // d/dlog t = t d/dt
      (*g)[nx + 1] = grad.beta * p.beta;
      (*g)[nx + 2] = grad.gamma * p.gamma;
      g->tail(da) = grad.w.array() * w.array();
      first = false;
      return v;
    } catch (const NumericalError&) {
      if (first) throw;  // the starting point itself cannot be factorised
      return kInf;       // a trial step too far: the optimiser rejects it
    }
  };

  const MinimizeResult m = options.optimizer == Optimizer::Scg ? scg_minimize(f, theta, options.minimize, callback)
                                                               : lbfgs_minimize(f, theta, options.minimize, callback);
  KernelParams p;
  unpack(m.x, p, w);
  const Eigen::Map<const Matrix> X(m.x.data(), n, q);
  objective.value(X, p, w);  // find the jitter the final point needs
  FitStatus status = FitStatus::MaxIterations;
  if (m.status == MinimizeStatus::Stopped) status = FitStatus::Stopped;
  else if (m.status == MinimizeStatus::GradientTolerance || m.status == MinimizeStatus::StepTolerance)
    status = FitStatus::Converged;
  Vector w_full = Vector::Ones(d);  // constant columns keep w = 1 (unused)
  for (size_t k = 0; k < active.size(); ++k) w_full[active[k]] = w[static_cast<Index>(k)];
  return FitResult{ScaledGplvm(Y, X, p, w_full, objective.last_jitter()), status, m.iterations, m.evaluations,
                   m.history};
}

}  // namespace gplvm_ik
