// The reach stage (IkOptions::reach_margin): a frame whose learned search
// misses a hard goal beyond the pose bounds is carried to the goals by
// damped least squares from its best answer, the least change from it that
// meets them (status Reached), where the body can meet them.
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "detail/ik_workspace.hpp"

namespace gplvm_ik {

void IkSolver::make_reach() {
  // Classical IK for goals beyond the pose bounds (see reach): from the
  // learned answer, toward the least change from it.
  std::vector<std::string> names;
  for (const Index e : effectors_) names.push_back(skeleton_->effectors()[static_cast<size_t>(e)].name);
  reach_ = std::make_shared<const DlsSolver>(*skeleton_, prior_->fixed_pose(), std::move(names));
  // The translation columns come first in the pose; a constant one's
  // bounds are its value, a varying one's the search's.
  const Index R = 3 * static_cast<Index>(skeleton_->translated_joints().size()), D = skeleton_->feature_dim();
  reach_lower_ = y_fixed_.head(R);
  reach_upper_ = y_fixed_.head(R);
  for (Index k = 0; k < prior_->active_dim(); ++k) {
    const Index col = prior_->active()[static_cast<size_t>(k)];
    if (col < R && col < D) {
      reach_lower_[col] = pose_lower_[k];
      reach_upper_[col] = pose_upper_[k];
    }
  }
  reach_home_ = predicted_pose(home_latent());
  reach_lower_.array() -= options_.reach_margin * scale_;
  reach_upper_.array() += options_.reach_margin * scale_;
}

void IkSolver::reach(const std::vector<IkGoal>& goals, const Vector& y0, IkResult& best,
                     IkWorkspace::Impl& w) const {
  // The hard goals only, in DlsSolver's rows (NaN: none); soft goals stay
  // in the objective.
  const Index E = static_cast<Index>(goals.size());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  w.reach_targets.setConstant(nan);
  w.reach_orientations.setConstant(nan);
  bool oriented = false;
  for (Index e = 0; e < E; ++e) {
    const IkGoal& g = goals[static_cast<size_t>(e)];
    if (g.has_position && g.weight <= 0) w.reach_targets.block<1, 3>(0, 3 * e) = g.target.transpose();
    if (g.has_orientation && g.orientation_weight <= 0) {
      w.reach_orientations.block<1, 4>(0, 4 * e) << g.orientation.w(), g.orientation.x(), g.orientation.y(),
          g.orientation.z();
      oriented = true;
    }
  }
  // From the best answer first; DLS can stall there (an arm stretched
  // against a bound is near-singular), so then from the frame's warm start
  // (the previous answer along a path, where the DLS baseline starts) and
  // from the home pose. Each converges to the least change from the best
  // answer; the first that meets the goals with the root within its margin
  // wins.
  const Index R = reach_lower_.size();
  const Vector* starts[] = {&best.y, &y0, &reach_home_};
  detail::GoalEval ev;
  bool met = false;
  const auto start = detail::Clock::now();
  // DLS moves every entry, the model's constant ones too; the workspace's
  // pose keeps those at their values for the solves that follow.
  w.reach_saved = w.y_full;
  const bool free = options_.root == RootMode::Free, boxed = !boxed_columns_.empty();
  for (const Vector* from : starts) {
    // A Bounded or Fixed root and limited joints stay in their box; a Free
    // root may not leave the search's bounds by more than the margin: such
    // a reach is no reach of the body.
    const Matrix none;
    const IkResult r = reach_->solve_within(w.reach_targets, *from, best.y, w.skeleton,
                                            oriented ? MatrixRef(w.reach_orientations) : MatrixRef(none),
                                            boxed ? w.reach_lower : Vector(), boxed ? w.reach_upper : Vector());
    if (free && ((r.y.head(R).array() < reach_lower_.array()).any() || (r.y.head(R).array() > reach_upper_.array()).any()))
      continue;
    w.y_full = r.y;
    detail::couple_full(*this, w, w.y_full);
    ev = detail::evaluate_goals(*this, w, false);
    if ((met = ev.hard <= options_.feasible_tol)) break;
  }
  w.kinematics_seconds += detail::since(start);
  std::swap(w.y_full, w.reach_saved);  // the met pose, if any, in reach_saved
  if (!met) return;  // out of the body's reach too: the learned answer stands
  best.y = w.reach_saved;
  best.error = ev.position_error;
  best.orientation_error = ev.orientation_error;
  for (Index k = 0; k < prior_->active_dim(); ++k) w.ya[k] = best.y[prior_->active()[static_cast<size_t>(k)]];
  best.objective = prior_->value(best.x, w.ya, *w.prior_ws) + ev.soft + latent_prior_value(w.prior, best.x);
  best.status = IkStatus::Reached;
}

}  // namespace gplvm_ik
