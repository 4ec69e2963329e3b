// The joint formulation (method.md section 4 as written): SLSQP over
// z = [x, u] (the latent point and the whitened varying pose entries) with
// the hard goals as equality constraints and the soft ones as penalties.
#include <algorithm>
#include <vector>

#include "detail/ik_nlopt.hpp"
#include "detail/ik_workspace.hpp"

namespace gplvm_ik {

namespace {

using detail::Clock;
using detail::GoalEval;
using detail::Impl;
using detail::evaluate_goals;
using detail::scatter;
using detail::since;

// L_IK(x, y) (+ the prior and the soft goals), scaled, and its gradient over z.
double joint_objective(unsigned n, const double* z, double* grad, void* data) {
  auto* w = static_cast<Impl*>(data);
  try {
    const IkSolver& s = *w->solver;
    const Index q = s.prior().latent_dim(), da = s.prior().active_dim();
    const auto& active = s.prior().active();
    const Vector& wk = s.prior().pose_scale();
    scatter(s, z, w->y_full);
    detail::couple_full(s, *w, w->y_full);  // a path's velocity entries follow the pose: not free
    for (Index k = 0; k < da; ++k) w->ya[k] = w->y_full[active[static_cast<size_t>(k)]];
    // z starts with xi = sqrt(gamma) x: latent steps in units of the kernel's length scale.
    const Vector& rx = s.latent_scales();
    for (Index a = 0; a < q; ++a) w->x[a] = z[a] / rx[a];
    const Vector& x = w->x;
    ++w->evaluations;
    const double c = s.objective_scale();
    double value;
    const Clock::time_point t0 = Clock::now();
    if (grad) value = s.prior().value_and_gradient(x, w->ya, *w->prior_ws, w->gx, w->gy);
    else value = s.prior().value(x, w->ya, *w->prior_ws);
    value += latent_prior_value(w->prior, x, grad ? &w->gx : nullptr);
    w->model_seconds += since(t0);
    value *= c;
    if (grad) {
      detail::fold_gradient(s, *w, w->gy);
      Eigen::Map<Vector>(grad, q) = c * w->gx.cwiseQuotient(rx);
      for (Index k = 0; k < da; ++k) grad[q + k] = c * w->gy[k] / wk[active[static_cast<size_t>(k)]];
    }
    // Soft goals: weight * |residual|^2 (positions and orientations).
    bool any_soft = false;
    for (const IkGoal& g : *w->goals)
      any_soft = any_soft || (g.has_position && g.weight > 0) || (g.has_orientation && g.orientation_weight > 0);
    if (any_soft) {
      const Clock::time_point t1 = Clock::now();
      const GoalEval ev = evaluate_goals(s, *w, grad != nullptr);
      w->kinematics_seconds += since(t1);
      value += c * ev.soft;
      if (grad)
        for (Index k = 0; k < da; ++k)
          grad[q + k] += c * 2 * w->Js.col(k).head(ev.ns).dot(w->omega.head(ev.ns).cwiseProduct(w->rs.head(ev.ns))) /
                         wk[active[static_cast<size_t>(k)]];
    }
    (void)n;
    if (w->opt && detail::past_deadline(*w)) nlopt_force_stop(w->opt);
    return value;
  } catch (...) {
    w->error = std::current_exception();
    nlopt_force_stop(w->opt);
    return 0.0;
  }
}

// Hard goals: residual = 0, three rows per position or orientation goal.
void joint_constraints(unsigned m, double* result, unsigned n, const double* z, double* grad, void* data) {
  auto* w = static_cast<Impl*>(data);
  try {
    const IkSolver& s = *w->solver;
    const Index q = s.prior().latent_dim();
    const auto& active = s.prior().active();
    const Vector& wk = s.prior().pose_scale();
    scatter(s, z, w->y_full);
    const Clock::time_point t0 = Clock::now();
    const GoalEval ev = evaluate_goals(s, *w, grad != nullptr);
    w->kinematics_seconds += since(t0);
    for (Index row = 0; row < ev.nh; ++row) {
      result[row] = -w->ch[row];
      if (grad) {
        double* gr = grad + static_cast<size_t>(row) * n;
        std::fill(gr, gr + q, 0.0);
        for (size_t k = 0; k < active.size(); ++k)
          gr[q + static_cast<Index>(k)] = w->Jh(row, static_cast<Index>(k)) / wk[active[k]];
      }
    }
    if (ev.hard < w->best_violation) {
      w->best_violation = ev.hard;
      std::copy(z, z + n, w->best_z.begin());
    }
    (void)m;
  } catch (...) {
    w->error = std::current_exception();
    nlopt_force_stop(w->opt);
  }
}

}  // namespace

IkResult IkSolver::solve_joint(const std::vector<IkGoal>& goals, const VectorRef& x0, const VectorRef& y0,
                               IkWorkspace& workspace) const {
  const Index q = prior_->latent_dim(), da = prior_->active_dim(), n = q + da;
  const Vector& scales = prior_->latent_scales();
  Impl& w = *workspace.impl_;
  detail::begin_solve(w, *this, goals);
  for (Index c = 0; c < q; ++c)
    w.z[static_cast<size_t>(c)] = std::clamp(x0[c] * scales[c], w.lower[c], w.upper[c]);
  for (Index k = 0; k < da; ++k) {
    const Index col = prior_->active()[static_cast<size_t>(k)];
    w.z[static_cast<size_t>(q + k)] = std::clamp((y0[col] - prior_->pose_mean()[col]) * prior_->pose_scale()[col],
                                                 w.lower[q + k], w.upper[q + k]);
  }
  w.best_z = w.z;

  unsigned hard = 0;
  for (const IkGoal& g : goals)
    hard += (g.has_position && g.weight <= 0 ? 3 : 0) + (g.has_orientation && g.orientation_weight <= 0 ? 3 : 0);
  nlopt_opt opt = detail::make_slsqp(static_cast<unsigned>(n), joint_objective, w, w.lower.data(), w.upper.data(),
                                     options_);
  if (hard > 0) {
    // Position rows in file units, orientation rows in (half-angle) radians.
    std::vector<double> tol;
    for (const IkGoal& g : goals) {
      if (g.has_position && g.weight <= 0) tol.insert(tol.end(), 3, options_.constraint_tol * scale_);
      if (g.has_orientation && g.orientation_weight <= 0) tol.insert(tol.end(), 3, options_.constraint_tol);
    }
    nlopt_add_equality_mconstraint(opt, hard, joint_constraints, &w, tol.data());
  }
  const nlopt_result code = detail::run(opt, w.z.data(), w);

  // Measure the answer; an infeasible end falls back to the closest point seen.
  auto hard_at = [&](const std::vector<double>& z) {
    scatter(*this, z.data(), w.y_full);
    return evaluate_goals(*this, w, false).hard;
  };
  IkResult r;
  if (hard_at(w.z) > options_.feasible_tol && hard_at(w.best_z) < hard_at(w.z)) w.z = w.best_z;
  scatter(*this, w.z.data(), w.y_full);
  detail::couple_full(*this, w, w.y_full);
  const GoalEval ev = evaluate_goals(*this, w, false);
  r.status = detail::status_of(code, ev.hard > options_.feasible_tol, w.cut);
  r.error = ev.position_error;
  r.orientation_error = ev.orientation_error;
  r.x = Eigen::Map<const Vector>(w.z.data(), q).cwiseQuotient(scales);
  r.y = w.y_full;
  for (Index k = 0; k < da; ++k) w.ya[k] = w.y_full[prior_->active()[static_cast<size_t>(k)]];
  r.objective = prior_->value(r.x, w.ya, *w.prior_ws) + ev.soft + latent_prior_value(w.prior, r.x);
  r.iterations = w.evaluations;
  return r;
}

}  // namespace gplvm_ik
