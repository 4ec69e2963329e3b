// The reduced formulation: SLSQP over the latent point alone, each x's pose
// the exact projection of f(x) onto the goals (ik_projection.cpp); and
// IkSolver::project, that projection at one fixed x.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "detail/ik_nlopt.hpp"
#include "detail/ik_workspace.hpp"
#include "detail/validate.hpp"

namespace gplvm_ik {

namespace {

using detail::Clock;
using detail::GoalEval;
using detail::Impl;
using detail::evaluate_goals;
using detail::since;

// The reduced objective: L(x, y*(x)) (+ soft penalties), scaled, over
// z = sqrt(gamma) x (each entry by its GP's gamma); its gradient is dL/dx at
// (x, y*) (envelope theorem).
double reduced_objective(unsigned n, const double* z, double* grad, void* data) {
  auto* w = static_cast<Impl*>(data);
  try {
    const IkSolver& s = *w->solver;
    const Index q = static_cast<Index>(n);
    const Vector& rx = s.latent_scales();
    const double c = s.objective_scale();
    for (Index a = 0; a < q; ++a) w->x[a] = z[a] / rx[a];
    ++w->evaluations;
    const Clock::time_point t0 = Clock::now();
    // The answer's final projection is usually at SLSQP's last point: its
    // prediction is still in the workspace.
    const bool again = w->have_last_z && std::equal(z, z + n, w->last_z.begin());
    if (!again) s.prior().predict(w->x, *w->prior_ws);
    std::copy(z, z + n, w->last_z.begin());
    w->have_last_z = true;
    const Clock::time_point t1 = Clock::now();
    const double hard = detail::project(s, *w);
    const Clock::time_point t2 = Clock::now();
    const double value = s.prior().finish(w->x, w->ya, *w->prior_ws, w->gx, w->gy) + w->last_soft +
                         latent_prior_value(w->prior, w->x, &w->gx);
    w->last_value = value;
    w->model_seconds += std::chrono::duration<double>(t1 - t0).count() + since(t2);
    w->kinematics_seconds += std::chrono::duration<double>(t2 - t1).count();
    if (grad)
      for (Index a = 0; a < q; ++a) grad[a] = c * w->gx[a] / rx[a];
    if (hard < w->best_violation) {
      w->best_violation = hard;
      std::copy(z, z + n, w->best_z.begin());
    }
    if (w->opt && detail::past_deadline(*w)) nlopt_force_stop(w->opt);
    // Where the projection cannot meet a hard goal, L(x, y*) is not on the
    // feasible set and would look falsely good: a steep penalty keeps the
    // line search away from such x.
    const double excess = hard - s.options().constraint_tol;
    return c * value + (excess > 0 ? 1e6 * excess * (1.0 + std::abs(c * value)) : 0.0);
  } catch (...) {
    w->error = std::current_exception();
    nlopt_force_stop(w->opt);
    return 0.0;
  }
}

}  // namespace

IkResult IkSolver::solve_reduced(const std::vector<IkGoal>& goals, const VectorRef& x0, IkWorkspace& workspace) const {
  const Index q = prior_->latent_dim();
  const Vector& scales = prior_->latent_scales();
  Impl& w = *workspace.impl_;
  detail::begin_solve(w, *this, goals);
  double z[detail::kMaxReducedLatent];  // q is small (the model's latent dimension, or a few of them)
  for (Index c = 0; c < q; ++c) z[c] = std::clamp(x0[c] * scales[c], w.lower[c], w.upper[c]);
  std::copy(z, z + q, w.best_z.begin());
  const nlopt_result code = detail::run(
      detail::make_slsqp(static_cast<unsigned>(q), reduced_objective, w, w.lower.data(), w.upper.data(),
                         w.start_options),
      z, w);
  // The pose at the answer; an infeasible end falls back to the closest point seen.
  const int evaluations = w.evaluations;
  w.final_projection = true;
  reduced_objective(static_cast<unsigned>(q), z, nullptr, &w);
  if (w.last_hard > options_.feasible_tol) {
    const double here = w.last_hard;
    std::vector<double> best(w.best_z.begin(), w.best_z.begin() + q);
    reduced_objective(static_cast<unsigned>(q), best.data(), nullptr, &w);
    if (w.last_hard < here) std::copy(best.begin(), best.end(), z);
    else reduced_objective(static_cast<unsigned>(q), z, nullptr, &w);
  }
  IkResult r;
  r.x = Eigen::Map<const Vector>(z, q).cwiseQuotient(scales);
  r.y = w.y_full;
  const GoalEval ev = evaluate_goals(*this, w, false);
  r.error = ev.position_error;
  r.orientation_error = ev.orientation_error;
  r.status = detail::status_of(code, ev.hard > options_.feasible_tol, w.cut);
  r.objective = w.last_value;  // L_IK + soft terms at (x, y*), from the last evaluation (at z)
  r.iterations = evaluations;
  return r;
}

IkResult IkSolver::project(const std::vector<IkGoal>& goals, const VectorRef& x, IkWorkspace& workspace,
                           const Vector* previous) const {
  check_goals(goals);
  Impl& w = *workspace.impl_;
  w.model_seconds = w.kinematics_seconds = 0;
  w.projection_iterations = 0;
  w.has_deadline = false;
  w.prior.weight = 0;  // a lone latent point: no path, no dynamics
  set_previous(w, previous);
  // No start pose: a Fixed root is the model's (within the solver's
  // bounds). (solve's quick projection under a budget keeps its frame's.)
  w.lower = lower_;
  w.upper = upper_;
  w.pose_lower = pose_lower_;
  w.pose_upper = pose_upper_;
  return project_impl(goals, x, w);
}

IkResult IkSolver::project_impl(const std::vector<IkGoal>& goals, const VectorRef& x, IkWorkspace::Impl& w) const {
  const auto start = std::chrono::steady_clock::now();
  const Index q = prior_->latent_dim();
  if (x.size() != q) detail::fail("x must have q = " + std::to_string(q) + " entries; got " + std::to_string(x.size()));
  detail::require_finite("x", x);
  detail::begin_solve(w, *this, goals);
  w.final_projection = true;
  std::vector<double> z(static_cast<size_t>(q));
  for (Index a = 0; a < q; ++a) z[static_cast<size_t>(a)] = x[a] * prior_->latent_scales()[a];
  reduced_objective(static_cast<unsigned>(q), z.data(), nullptr, &w);
  if (w.error) std::rethrow_exception(w.error);
  IkResult r;
  r.x = x;
  r.y = w.y_full;
  const GoalEval ev = evaluate_goals(*this, w, false);
  r.error = ev.position_error;
  r.orientation_error = ev.orientation_error;
  // No search, so no SLSQP end to map: met or not.
  r.status = ev.hard > options_.feasible_tol ? IkStatus::Infeasible : IkStatus::Converged;
  r.objective = w.last_value;
  r.iterations = 1;
  detail::record_costs(r, w, start);
  return r;
}

}  // namespace gplvm_ik
