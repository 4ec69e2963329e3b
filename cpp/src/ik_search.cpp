// A frame's search: the warm start and the other starts (the dynamics'
// mean, the back projection, the restarts from the training poses nearest
// the targets), the best answer among them, the second search, the joint
// formulation as the reduced one's fallback, and the reach stage last.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <vector>

#include "detail/ik_workspace.hpp"
#include "detail/validate.hpp"

namespace gplvm_ik {

namespace {
using detail::Clock;
using detail::Impl;
}  // namespace

void IkSolver::make_restart_candidates() {
  const Matrix& poses = prior_->candidate_poses();
  const Index E = static_cast<Index>(effectors_.size());
  train_effectors_.resize(poses.rows(), 3 * E);
  for (Index e = 0; e < E; ++e)
    train_effectors_.middleCols<3>(3 * e) = skeleton_->effector_positions(poses, effectors_[static_cast<size_t>(e)]);
}

bool IkSolver::better(const IkResult& a, const IkResult& b) const {
  const bool fa = a.status != IkStatus::Infeasible, fb = b.status != IkStatus::Infeasible;
  if (fa != fb) return fa;
  // Both unmet: the nearer, orientation goals counted as the hard rule does.
  if (!fa) return std::max(a.error / scale_, a.orientation_error) < std::max(b.error / scale_, b.orientation_error);
  return a.objective < b.objective;
}

IkResult IkSolver::solve_from(const std::vector<IkGoal>& goals, const VectorRef& x0, const VectorRef& y0,
                              IkWorkspace& workspace) const {
  const Index q = prior_->latent_dim(), da = prior_->active_dim(), n = q + da;
  if (x0.size() != q) detail::fail("x0 must have q = " + std::to_string(q) + " entries; got " + std::to_string(x0.size()));
  if (y0.size() != skeleton_->feature_dim())
    detail::fail("y0 must have D = " + std::to_string(skeleton_->feature_dim()) + " entries; got " + std::to_string(y0.size()));
  detail::require_finite("x0", x0);
  detail::require_finite("y0", y0);
  Impl& w = *workspace.impl_;
  if (static_cast<Index>(w.z.size()) != n) detail::fail("the workspace belongs to another solver");
  if (options_.formulation == IkFormulation::Reduced) return solve_reduced(goals, x0, workspace);
  return solve_joint(goals, x0, y0, workspace);
}

IkResult IkSolver::solve(const std::vector<IkGoal>& goals, const VectorRef& x0, const VectorRef& y0,
                         IkWorkspace& workspace, const LatentPrior& prior, const Vector* previous) const {
  const auto start = std::chrono::steady_clock::now();
  check_goals(goals);
  frame_bounds(y0, *workspace.impl_);
  Impl& w = *workspace.impl_;
  set_previous(w, previous);
  const Index q = prior_->latent_dim();
  if (prior.active()) {
    if (prior.mean.size() != q || !prior.mean.allFinite() || !(std::isfinite(prior.variance) && prior.variance > 0) ||
        !std::isfinite(prior.weight))
      detail::fail("a latent prior needs a finite mean[q], variance > 0 and weight >= 0");
    w.prior.mean = prior.mean;
    w.prior.variance = prior.variance;
    w.prior.weight = prior.weight;
  } else {
    w.prior.weight = 0;
  }
  w.model_seconds = w.kinematics_seconds = 0;
  w.projection_iterations = 0;
  w.start_options = options_;
  w.cut = false;
  w.patient = w.gave_up = false;
  w.has_deadline = std::isfinite(options_.max_seconds);
  if (w.has_deadline)
    w.deadline = start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.max_seconds));
  // With a budget, the anytime answer first: the warm start's latent point
  // with f(x0) projected onto the goals (one GP evaluation).
  IkResult best;
  int evaluations = 0;
  if (w.has_deadline) {
    best = project_impl(goals, x0, w);  // its objective includes the frame's prior
    evaluations = 1;
  }
  auto time_left = [&] { return !w.has_deadline || !detail::past_deadline(w); };
  const bool joint = options_.formulation == IkFormulation::Joint;
  // The starts: the warm one, then the dynamics' mean, the back projection
  // and the restarts.
  auto search = [&](bool second) {
    w.start_options.max_evaluations = options_.max_evaluations;
    int warm_evaluations = 0;
    if (time_left()) {
      IkResult r = solve_from(goals, x0, y0, workspace);
      evaluations += r.iterations;
      warm_evaluations = r.iterations;
      // The anytime answer is only the fallback: a search that met the goals
      // replaces it (so a budget that is never reached changes nothing).
      // On a second search the warm start competes like any other.
      if (second ? better(r, best) : (!w.has_deadline || r.status != IkStatus::Infeasible || better(r, best)))
        best = std::move(r);
    }
    // Every start after the warm one: skipped within sqrt(min_d2) kernel
    // lengths of the answer so far, capped at restart_evaluations, and with
    // shared_restart_budget all of them together at restart_evaluations or
    // the warm start's own count if that was more. Two restarts of 15 each
    // make a frame cost up to four warm solves on unseen paths (a restart's
    // evaluation projects f(x) from scratch, so it costs more than a warm
    // one), and the frames where the restarts run (answers away from the
    // seeds) are the tail; a shared budget keeps a frame within about twice
    // its warm start.
    const int restart_budget = options_.shared_restart_budget
                                   ? std::max(options_.restart_evaluations, warm_evaluations)
                                   : std::numeric_limits<int>::max();
    int restart_used = 0;
    auto try_start = [&](const VectorRef& xs, const VectorRef& ys, double min_d2) {
      if (prior_->distance2(xs, best.x) < min_d2 || !time_left()) return;
      const int cap = std::min({options_.max_evaluations, options_.restart_evaluations, restart_budget - restart_used});
      if (cap < 1) return;
      const int trial = options_.screen_evaluations;
      w.start_options.max_evaluations = trial > 0 ? std::min(trial, cap) : cap;
      IkResult r = solve_from(goals, xs, ys, workspace);
      restart_used += r.iterations;
      evaluations += r.iterations;
      if (!better(r, best)) return;  // (a trial that does not beat the answer so far ends here)
      if (trial > 0 && trial < cap && r.status == IkStatus::MaxIterations && time_left()) {
        // A promising trial: its search goes on from where it stopped.
        w.start_options.max_evaluations = cap - r.iterations;
        IkResult more = solve_from(goals, r.x, r.y, workspace);
        restart_used += more.iterations;
        evaluations += more.iterations;
        if (better(more, r)) r = std::move(more);
      }
      best = std::move(r);
    };
    // Where the motion would go next (the dynamics' mean) and where the
    // learned pose-to-latent map puts the previous pose: starts that know
    // the path, not only the last point of it.
    // The reduced formulation starts from x alone; only the joint one needs a
    // start pose (f(x), one more GP prediction).
    if (prior.active()) try_start(prior.mean, joint ? predicted_pose(prior.mean) : Vector(y0), 1e-2);
    if (model_ && model_->back_constraints().enabled()) {
      const Vector xs = model_->back_project(y0.transpose()).row(0).transpose();
      try_start(xs, joint ? predicted_pose(xs) : Vector(y0), 1e-2);
    }
    if (options_.restarts > 0) {
      // Also start from the training poses whose effectors lie nearest the
      // targets, and keep the best answer: a warm start alone cannot cross
      // between distant parts of the latent space.
      const Index n = num_candidates(), E = static_cast<Index>(goals.size());
      for (Index i = 0; i < n; ++i) {
        double d = 0;
        for (Index e = 0; e < E; ++e)  // position goals only
          if (goals[static_cast<size_t>(e)].has_position)
            d += (train_effectors_.row(i).segment<3>(3 * e).transpose() - goals[static_cast<size_t>(e)].target)
                     .squaredNorm();
        w.distance[static_cast<size_t>(i)] = {d, i};
      }
      const size_t k = std::min<size_t>(static_cast<size_t>(options_.restarts), static_cast<size_t>(n));
      std::partial_sort(w.distance.begin(), w.distance.begin() + static_cast<std::ptrdiff_t>(k), w.distance.end());
      for (size_t c = 0; c < k; ++c) {
        // A seed within one kernel length of the answer so far adds nothing.
        const Index i = w.distance[c].second;
        try_start(prior_->candidate_latent().row(i).transpose(), prior_->candidate_poses().row(i).transpose(), 1.0);
      }
    }
  };
  search(false);
  if (best.status == IkStatus::Infeasible && w.gave_up && time_left()) {
    // The search's projections gave up on cycling far from the goals, and
    // every start ended unmet: the starts once more, with every projection
    // let run (many slowly converging goals need it).
    w.patient = true;
    search(true);
    w.patient = false;
  }
  if (best.status == IkStatus::Infeasible && options_.formulation == IkFormulation::Reduced && time_left()) {
    // The projection of f(x) onto the goals is Gauss-Newton and can stall
    // (a near-singular arm, a bound); the joint problem then decides.
    IkResult r = solve_joint(goals, x0, y0, workspace);
    evaluations += r.iterations;
    if (better(r, best)) best = std::move(r);
  }
  if (w.cut && best.status != IkStatus::Infeasible) best.status = IkStatus::Deadline;
  // The prior shapes the pose; it must not make a goal the body can reach
  // unreachable. The searches stay within the pose bounds (the training
  // range widened by itself), so a goal beyond them (the hips of an unseen
  // jump above any training frame) ends unmet: carry the best answer to the
  // goals as classical IK would, the least change from it that meets them.
  if (best.status == IkStatus::Infeasible && options_.reach_margin > 0 && time_left()) reach(goals, y0, best, w);
  best.iterations = evaluations;
  detail::record_costs(best, w, start);
  return best;
}

}  // namespace gplvm_ik
