#pragma once
// The optimisers a fit uses (training.hpp): Moller's Scaled Conjugate
// Gradients (SCG) and L-BFGS, for any smooth objective of a parameter vector.
#include <functional>
#include <vector>

#include "gplvm_ik/types.hpp"

namespace gplvm_ik {

struct IterationInfo {
  int iteration = 0;       // 1-based
  int max_iterations = 0;
  double objective = 0;    // current best objective
  double gradient_norm = 0;  // infinity norm of the gradient at the current point
  int evaluations = 0;     // objective evaluations so far
};

// Return false to stop the optimisation after this iteration.
using IterationCallback = std::function<bool(const IterationInfo&)>;

struct MinimizeOptions {
  int max_iters = 1000;
  double gtol = 1e-6;   // stop when max |g_i| <= gtol
  double xtol = 1e-10;  // stop when max |step_i| <= xtol and the objective change <= ftol
  double ftol = 1e-10;  // relative: |f_new - f_old| <= ftol * max(1, |f_old|)
};

// Throws std::invalid_argument unless max_iters >= 0 and gtol, xtol, ftol >= 0.
void validate_minimize_options(const MinimizeOptions& options);

enum class MinimizeStatus { GradientTolerance, StepTolerance, MaxIterations, Stopped };

struct MinimizeResult {
  Vector x;
  double f = 0;
  int iterations = 0;
  int evaluations = 0;
  MinimizeStatus status = MinimizeStatus::MaxIterations;
  std::vector<double> history;  // objective after each iteration
};

// f(x, grad): returns the objective at x; fills *grad when grad is not null.
// May return +inf for a point where the objective is undefined.
using ObjectiveFunction = std::function<double(const Vector& x, Vector* grad)>;

// Moller (1993) Scaled Conjugate Gradients, as in Netlab's scg.m.
MinimizeResult scg_minimize(const ObjectiveFunction& f, const Vector& x0, const MinimizeOptions& options,
                            const IterationCallback& callback = {});

// L-BFGS (NLopt's NLOPT_LD_LBFGS); the callback sees one "iteration" per
// objective evaluation that improves the best value.
MinimizeResult lbfgs_minimize(const ObjectiveFunction& f, const Vector& x0, const MinimizeOptions& options,
                              const IterationCallback& callback = {});

}  // namespace gplvm_ik
