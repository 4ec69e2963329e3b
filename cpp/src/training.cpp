// The fit driver: TrainingObjective (training_objective.cpp) minimised by
// SCG or L-BFGS (optimizers.cpp), and the names of the options.
#include "gplvm_ik/training.hpp"

#include <cmath>
#include <sstream>

#include "detail/training_run.hpp"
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

const char* to_string(BackConstraintKind kind) { return kind == BackConstraintKind::Rbf ? "rbf" : "none"; }

BackConstraintKind back_constraint_from_string(const std::string& name) {
  if (name == "none" || name.empty()) return BackConstraintKind::None;
  if (name == "rbf") return BackConstraintKind::Rbf;
  detail::fail("back_constraints must be None or 'rbf'; got '" + name + "'");
}

void validate_fit_options(const FitOptions& o) {
  if (o.latent_dim < 1) detail::fail("latent_dim must be >= 1; got " + std::to_string(o.latent_dim));
  validate_minimize_options(o.minimize);
  validate_kernel_params(o.initial_kernel);
  if (o.dynamics_order != 1 && o.dynamics_order != 2)
    detail::fail("dynamics_order must be 1 or 2; got " + std::to_string(o.dynamics_order));
  if (o.dynamics != DynamicsKind::None) validate_dynamics_kernel(o.initial_dynamics);
  if (!(std::isfinite(o.back_constraint_gamma) && o.back_constraint_gamma >= 0)) {
    std::ostringstream s;
    s << "back_constraint_gamma must be finite and >= 0 (0: from the data); got " << o.back_constraint_gamma;
    detail::fail(s.str());
  }
  if (o.inducing < 0)
    detail::fail("inducing must be >= 0 (0: the exact model); got " + std::to_string(o.inducing));
  // The exact model is inducing = 0, whatever the approximation says.
  if (o.approximation == Approximation::Exact)
    detail::fail("approximation must be one of 'vfe', 'dtc', 'fitc'; got 'exact'");
  if (o.inducing > 0 && (o.dynamics != DynamicsKind::None || o.back_constraints != BackConstraintKind::None))
    detail::fail("inducing points cannot be combined with dynamics or back constraints (their N x N kernels); "
                 "use one or the other");
  validate_inducing_init(o.inducing_init);
  if (o.topology_neighbors < 1)
    detail::fail("topology_neighbors must be >= 1; got " + std::to_string(o.topology_neighbors));
  if (o.topology_weight && !(std::isfinite(*o.topology_weight) && *o.topology_weight >= 0)) {
    std::ostringstream s;
    s << "topology_weight must be finite and >= 0 (None: D_a / q); got " << *o.topology_weight;
    detail::fail(s.str());
  }
}

FitResult fit_scaled_gplvm(const MatrixRef& Y, const FitOptions& options, const IterationCallback& callback) {
  TrainingObjective objective(Y, options);
  const detail::TrainingRun run = detail::run_training([&](const Vector& t, Vector* g) { return objective(t, g); },
                                                       objective.initial_theta(), options.optimizer,
                                                       options.minimize, callback);
  const MinimizeResult& m = run.result;
  return FitResult{objective.model(m.x), run.status, m.iterations, m.evaluations, m.history};
}

}  // namespace gplvm_ik
