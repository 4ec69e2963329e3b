#pragma once
// Learning a scaled GPLVM (method.md section 2): PCA initialisation,
// Moller's Scaled Conjugate Gradients (SCG) and L-BFGS over the parameter
// vector theta = [vec(X) (column-major), log alpha, log beta, log gamma, log w].
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "gplvm_ik/scaled_gplvm.hpp"

namespace gplvm_ik {

enum class Optimizer { Scg, Lbfgs };

enum class FitStatus {
  Converged,      // a gradient, step or objective-change tolerance was met
  MaxIterations,  // max_iters reached first
  Stopped,        // the callback asked to stop
};

const char* to_string(FitStatus status);
const char* to_string(Optimizer optimizer);
Optimizer optimizer_from_string(const std::string& name);  // "scg" | "lbfgs"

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

struct FitOptions {
  Index latent_dim = 2;
  Optimizer optimizer = Optimizer::Scg;
  MinimizeOptions minimize;
  KernelParams initial_kernel{1.0, 100.0, 1.0};
  std::uint64_t seed = 0;  // fills latent dimensions PCA cannot (rank < q)
};

struct FitResult {
  ScaledGplvm model;
  FitStatus status;
  int iterations;
  int evaluations;
  std::vector<double> history;  // L_GP after each iteration
};

// PCA of Y - mean onto q dimensions, each scaled to unit variance; a
// component's sign is chosen so its largest-magnitude loading is positive.
// Dimensions beyond the data's rank are filled with seeded noise of
// variance 1e-2.
Matrix pca_latent(const MatrixRef& Y, Index latent_dim, std::uint64_t seed = 0);

// Fits the model. Y[N, D] must be finite with N > q and at least one varying
// column; constant columns are left out of L_GP and predicted exactly.
// Throws std::invalid_argument on bad input, NumericalError if K cannot be
// factorised. Exceptions thrown by the callback propagate unchanged.
FitResult fit_scaled_gplvm(const MatrixRef& Y, const FitOptions& options = {},
                           const IterationCallback& callback = {});

}  // namespace gplvm_ik
