// The optimisers: Moller's SCG (after Netlab's scg.m) and L-BFGS through NLopt.
#include "gplvm_ik/optimizers.hpp"

#include <nlopt.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <new>
#include <string>

#include "detail/validate.hpp"

namespace gplvm_ik {

void validate_minimize_options(const MinimizeOptions& o) {
  if (o.max_iters < 0) detail::fail("max_iters must be >= 0; got " + std::to_string(o.max_iters));
  if (!(o.gtol >= 0) || !(o.xtol >= 0) || !(o.ftol >= 0)) detail::fail("gtol, xtol and ftol must be >= 0");
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

void check_minimize_options(const MinimizeOptions& o, Index n) {
  if (n < 1) detail::fail("the parameter vector must not be empty");
  validate_minimize_options(o);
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

}  // namespace gplvm_ik
