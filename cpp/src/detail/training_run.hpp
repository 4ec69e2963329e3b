#pragma once
// A fit's run of its optimiser, shared by the flat and the hierarchical fits:
// a trial step where a kernel matrix cannot be factorised is rejected (+inf),
// while the starting point's own failure propagates; the optimiser's end
// becomes the fit's status.
#include <cmath>
#include <functional>
#include <limits>

#include "gplvm_ik/errors.hpp"
#include "gplvm_ik/optimizers.hpp"
#include "gplvm_ik/training.hpp"

namespace gplvm_ik::detail {

struct TrainingRun {
  MinimizeResult result;
  FitStatus status = FitStatus::MaxIterations;
};

// objective(theta, grad): the value (and, with grad, its gradient), or
// NumericalError. Minimised from theta0 by the optimiser with options.
inline TrainingRun run_training(const std::function<double(const Vector&, Vector*)>& objective, const Vector& theta0,
                                Optimizer optimizer, const MinimizeOptions& options,
                                const IterationCallback& callback) {
  bool first = true;
  const ObjectiveFunction f = [&](const Vector& t, Vector* g) -> double {
    try {
      const double v = objective(t, g);
      if (g && std::isfinite(v)) first = false;
      return v;
    } catch (const NumericalError&) {
      if (first) throw;  // the starting point itself cannot be factorised
      return std::numeric_limits<double>::infinity();  // a trial step too far: the optimiser rejects it
    }
  };
  TrainingRun run;
  run.result = optimizer == Optimizer::Scg ? scg_minimize(f, theta0, options, callback)
                                           : lbfgs_minimize(f, theta0, options, callback);
  if (run.result.status == MinimizeStatus::Stopped) run.status = FitStatus::Stopped;
  else if (run.result.status == MinimizeStatus::GradientTolerance || run.result.status == MinimizeStatus::StepTolerance)
    run.status = FitStatus::Converged;
  return run;
}

}  // namespace gplvm_ik::detail
