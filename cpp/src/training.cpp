// The fit driver: TrainingObjective (training_objective.cpp) minimised by
// SCG or L-BFGS (optimizers.cpp), and the names of the options.
#include "gplvm_ik/training.hpp"

#include <cmath>
#include <limits>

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

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

}  // namespace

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
