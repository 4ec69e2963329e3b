#include "gplvm_ik/dls.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

#include "detail/ik_workspace.hpp"
#include "detail/validate.hpp"

namespace gplvm_ik {

using detail::chain_length;

DlsSolver::DlsSolver(const Skeleton& skeleton, const VectorRef& home_pose, std::vector<std::string> effectors)
    : DlsSolver(skeleton, home_pose, std::move(effectors), Options{}) {}

DlsSolver::DlsSolver(const Skeleton& skeleton, const VectorRef& home_pose, std::vector<std::string> effectors,
                     Options options)
    : skeleton_(&skeleton), home_(home_pose), options_(options) {
  if (home_.size() != skeleton.feature_dim())
    detail::fail("home_pose must have D = " + std::to_string(skeleton.feature_dim()) + " entries; got " +
                 std::to_string(home_.size()));
  detail::require_finite("home_pose", home_);
  const Index D = skeleton.feature_dim();
  if (options_.lower.size() != options_.upper.size() || (options_.lower.size() != 0 && options_.lower.size() != D))
    detail::fail("the pose box (lower, upper) must be empty or have D = " + std::to_string(D) + " entries each");
  if (options_.lower.size() > 0) {
    if (options_.lower.array().isNaN().any() || options_.upper.array().isNaN().any())
      detail::fail("the pose box must not hold NaN (use +-infinity for a free side)");
    if ((options_.lower.array() > options_.upper.array()).any())
      detail::fail("the pose box must have lower <= upper in every entry");
  }
  if (effectors.empty()) detail::fail("IK needs at least one effector");
  for (const std::string& name : effectors) {
    effectors_.push_back(skeleton.effector_index(name));
    const Effector& e = skeleton.effectors()[static_cast<size_t>(effectors_.back())];
    scale_ = std::max(scale_, chain_length(skeleton, e.joint) + e.offset.norm());
  }
}

IkResult DlsSolver::solve(const MatrixRef& target_row, const VectorRef& y0, SkeletonWorkspace& ws) const {
  return solve(target_row, y0, home_, ws);
}

IkResult DlsSolver::solve(const MatrixRef& target_row, const VectorRef& y0, const VectorRef& home,
                          SkeletonWorkspace& ws, const MatrixRef& orientation_row) const {
  return solve_within(target_row, y0, home, ws, orientation_row, options_.lower, options_.upper);
}

IkResult DlsSolver::solve_within(const MatrixRef& target_row, const VectorRef& y0, const VectorRef& home,
                                 SkeletonWorkspace& ws, const MatrixRef& orientation_row, const VectorRef& lower,
                                 const VectorRef& upper) const {
  const auto start = std::chrono::steady_clock::now();
  const Index E = static_cast<Index>(effectors_.size()), D = skeleton_->feature_dim();
  // Which effectors carry an orientation goal this frame (all four entries NaN: none).
  std::vector<Eigen::Quaterniond> goal_q;
  std::vector<Index> oriented;
  if (orientation_row.size() > 0) {
    for (Index e = 0; e < E; ++e) {
      const Eigen::Vector4d o = orientation_row.row(0).segment<4>(4 * e).transpose();
      if (o.array().isNaN().all()) continue;
      oriented.push_back(e);
      goal_q.emplace_back(o[0], o[1], o[2], o[3]);
    }
  }
  const Index O = static_cast<Index>(oriented.size()), rows = 3 * (E + O);
  const bool boxed = lower.size() > 0;
  Vector y = boxed ? Vector(Vector(y0).cwiseMax(lower).cwiseMin(upper)) : Vector(y0), err(rows), step(D);
  Matrix J(rows, D), Je(3, D), Jw(3, D);
  const double lambda2 = std::pow(options_.damping * scale_, 2);
  // Orientation rows in length units (angle times the skeleton's size), so
  // that one damping serves both kinds of row.
  auto angle_error = [&](Index k) -> Eigen::Vector3d {
    const Index e = oriented[static_cast<size_t>(k)];
    const Eigen::Quaterniond qe(ws.rotation[static_cast<size_t>(
        skeleton_->effectors()[static_cast<size_t>(effectors_[static_cast<size_t>(e)])].joint)]);
    // The world-frame rotation still to go; Eigen takes the short way (angle in [0, pi]).
    const Eigen::AngleAxisd d(goal_q[static_cast<size_t>(k)] * qe.conjugate());
    return d.angle() * d.axis();
  };
  // The goals' residual at y [3(E + O)] (orientation rows scaled) and, with
  // jac, their Jacobian into J; returns the largest position error and angle.
  auto residual = [&](const Vector& at, Vector& res, bool jac) -> std::pair<double, double> {
    double worst_p = 0, worst_a = 0;
    Index k = 0;
    for (Index e = 0; e < E; ++e) {
      const Index eff = effectors_[static_cast<size_t>(e)];
      const Eigen::Vector3d target = target_row.row(0).segment<3>(3 * e).transpose();
      const bool positioned = !target.array().isNaN().all();  // three NaN: no position goal (rows of zeros)
      const Eigen::Vector3d p = jac && positioned ? skeleton_->effector_jacobian(at, eff, ws, Je)
                                                  : skeleton_->effector_position(at, eff, ws);
      if (jac) {
        if (positioned) J.middleRows<3>(3 * e) = Je;
        else J.middleRows<3>(3 * e).setZero();
      }
      res.segment<3>(3 * e) = positioned ? Eigen::Vector3d(target - p) : Eigen::Vector3d::Zero();
      worst_p = std::max(worst_p, res.segment<3>(3 * e).norm());
      if (k < O && oriented[static_cast<size_t>(k)] == e) {
        if (jac) {
          skeleton_->effector_angular_jacobian(at, eff, ws, Jw);
          J.middleRows<3>(3 * (E + k)) = scale_ * Jw;
        }
        const Eigen::Vector3d a = angle_error(k);
        res.segment<3>(3 * (E + k)) = scale_ * a;
        worst_a = std::max(worst_a, a.norm());
        ++k;
      }
    }
    return {worst_p, worst_a};
  };
  // Levenberg-Marquardt on the goals: the damped pseudo-inverse step toward
  // the targets plus, once they are met, the null-space part of a step
  // toward home (which converges to the least-change solution). A step that
  // would leave the goals farther away (or, met, no longer met) is retried
  // with 10x the damping and without the pull home. With several goals the
  // Jacobian can be nearly singular (a head straight above the spine moves
  // up only by bending), where a fixed small damping overshoots; a single
  // hand's steps are all accepted, at the configured damping.
  Vector trial(D), trial_err(rows), to_home(D);
  const double met_sq = std::pow(options_.tol * scale_, 2);
  double mu = lambda2;
  bool pulled_before = false;
  int it = 0;
  for (; it < options_.max_iterations; ++it) {
    const auto [worst, worst_angle] = residual(y, err, true);
    const bool met = worst <= options_.tol * scale_ && worst_angle <= options_.tol;
    const double current = err.squaredNorm();
    // The pull home from the start while a single effector's plain DLS
    // converges anyway; with a step rejected once, only at the goals.
    const bool pull = met || !pulled_before;
    to_home = pull ? Vector(options_.home_gain * (home - y)) : Vector::Zero(D);
    bool accepted = false;
    for (int attempt = 0; attempt < 30 && !accepted; ++attempt) {
      const Matrix JJt = J * J.transpose() + mu * Matrix::Identity(rows, rows);
      const Eigen::LDLT<Matrix> ldlt(JJt);
      step = J.transpose() * ldlt.solve(err) + to_home - J.transpose() * ldlt.solve(J * to_home);
      trial = y + step;
      if (boxed) {
        trial = trial.cwiseMax(lower).cwiseMin(upper);
        step = trial - y;
      }
      residual(trial, trial_err, false);
      const double next = trial_err.squaredNorm();
      accepted = next <= current || (met && next <= met_sq);
      if (accepted) {
        mu = std::max(lambda2, mu / 10);
      } else {
        mu *= 10;
        if (!met) pulled_before = true;
        to_home.setZero();  // heavily damped, the pull's projection is no longer onto the null space
      }
    }
    if (!accepted) break;  // no step makes progress: a local minimum of the residual
    y = trial;
    if (met && step.norm() <= options_.step_tol * scale_ * 1e3) break;
    if (step.norm() <= options_.step_tol * scale_) {
      // Stalled short of the goals with the pull on: the damping lets the
      // pull leak into the goals' rows (about mu |J^+ J h| where a goal's
      // Jacobian is of order one, as a root position's is); go on without it.
      if (!met && pull && !pulled_before) {
        pulled_before = true;
        continue;
      }
      break;
    }
  }
  IkResult r;
  r.y = y;
  r.x = Vector(0);
  r.error = 0;
  r.orientation_error = 0;
  for (Index e = 0; e < E; ++e) {
    const Eigen::Vector3d target = target_row.row(0).segment<3>(3 * e).transpose();
    if (target.array().isNaN().all()) continue;
    r.error = std::max(r.error, (skeleton_->effector_position(y, effectors_[static_cast<size_t>(e)], ws) - target).norm());
  }
  for (Index k = 0; k < O; ++k) {
    skeleton_->effector_position(y, effectors_[static_cast<size_t>(oriented[static_cast<size_t>(k)])], ws);
    r.orientation_error = std::max(r.orientation_error, angle_error(k).norm());
  }
  const bool feasible = r.error <= 1e-5 * scale_ && r.orientation_error <= 1e-5;
  r.status = feasible ? (it < options_.max_iterations ? IkStatus::Converged : IkStatus::MaxIterations)
                      : IkStatus::Infeasible;
  r.iterations = it + 1;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

TrajectoryResult DlsSolver::solve_trajectory(const MatrixRef& targets) const {
  return solve_trajectory(targets, Matrix());
}

TrajectoryResult DlsSolver::solve_trajectory(const MatrixRef& targets, const MatrixRef& homes,
                                             const MatrixRef& orientations) const {
  const Index E = static_cast<Index>(effectors_.size()), T = targets.rows(), D = skeleton_->feature_dim();
  if (targets.cols() != 3 * E) {
    std::ostringstream s;
    s << "targets must be [T, 3 E] = [T, " << 3 * E << "]; got " << detail::shape_of(targets);
    detail::fail(s.str());
  }
  detail::check_position_goals(targets, E);
  const bool oriented = orientations.size() > 0;
  if (oriented) detail::check_orientation_goals(orientations, T, E);
  TrajectoryResult out;
  out.X.resize(T, 0);
  out.Y.resize(T, D);
  out.errors.resize(T);
  out.orientation_errors = Vector::Zero(T);
  out.objectives = Vector::Constant(T, std::numeric_limits<double>::quiet_NaN());
  out.seconds.resize(T);
  out.model_seconds = Vector::Zero(T);  // no learned model: all its time is kinematics
  out.projection_iterations.assign(static_cast<size_t>(T), 0);
  const bool per_frame = homes.size() > 0;
  if (per_frame && (homes.rows() != T || homes.cols() != D)) {
    std::ostringstream s;
    s << "homes must be [T, D] = [" << T << ", " << D << "]; got " << detail::shape_of(homes);
    detail::fail(s.str());
  }
  if (per_frame) detail::require_finite("homes", homes);
  SkeletonWorkspace ws(*skeleton_);
  Vector y = home_;
  for (Index t = 0; t < T; ++t) {
    if (per_frame) y = homes.row(t).transpose();
    const IkResult r = oriented ? solve(targets.row(t), y, per_frame ? y : home_, ws, orientations.row(t))
                       : per_frame ? solve(targets.row(t), y, y, ws) : solve(targets.row(t), y, ws);
    out.Y.row(t) = r.y.transpose();
    out.errors[t] = r.error;
    out.orientation_errors[t] = r.orientation_error;
    out.statuses.push_back(r.status);
    out.iterations.push_back(r.iterations);
    out.seconds[t] = r.seconds;
    y = r.y;
  }
  out.kinematics_seconds = out.seconds;
  return out;
}


}  // namespace gplvm_ik
