// Effector goals of the IK: a frame's goals built from a path's arrays (the
// one place that builds them: paths, streams, the bindings), their checks,
// and their residuals and Jacobians over the varying pose entries.
#include <algorithm>
#include <cmath>
#include <sstream>

#include "detail/ik_workspace.hpp"
#include "detail/validate.hpp"

namespace gplvm_ik::detail {

void scatter(const IkSolver& s, const double* z, Vector& y_full) {
  const Index q = s.prior().latent_dim();
  const auto& active = s.prior().active();
  const Vector& mean = s.prior().pose_mean();
  const Vector& w = s.prior().pose_scale();
  for (size_t k = 0; k < active.size(); ++k) {
    const Index c = active[k];
    y_full[c] = mean[c] + z[q + static_cast<Index>(k)] / w[c];
  }
}


// The orientation residual of a goal and its Jacobian (3 x D into w.Jo);
// needs w.skeleton filled for the effector. Returns the angle.
namespace {

double orientation_rows(const IkSolver& s, Impl& w, Index e, const IkGoal& g, Eigen::Vector3d& c, bool jacobian) {
  const Effector& eff = s.skeleton().effectors()[static_cast<size_t>(e)];
  const Eigen::Matrix3d& R = w.skeleton.rotation[static_cast<size_t>(eff.joint)];
  const Eigen::Quaterniond qr = g.orientation.conjugate() * Eigen::Quaterniond(R);
  const double sign = qr.w() < 0 ? -1.0 : 1.0;
  c = sign * qr.vec();
  if (jacobian) {
    s.skeleton().effector_angular_jacobian(w.y_full, e, w.skeleton, w.Jw);
    Eigen::Matrix3d Rv;
    Rv << 0, -qr.z(), qr.y(), qr.z(), 0, -qr.x(), -qr.y(), qr.x(), 0;
    // d vec(q_t^-1 q_e) = 1/2 (w_r I - [v_r]x) R_t^T omega.
    w.Jo.noalias() = (sign * 0.5) * (qr.w() * Eigen::Matrix3d::Identity() - Rv) *
                     g.orientation.toRotationMatrix().transpose() * w.Jw;
  }
  return 2.0 * std::atan2(qr.vec().norm(), std::abs(qr.w()));
}

}  // namespace

GoalEval evaluate_goals(const IkSolver& s, Impl& w, bool jacobians) {
  const auto& goals = *w.goals;
  const auto& active = s.prior().active();
  const Index da = s.prior().active_dim();
  GoalEval out;
  auto add_rows = [&](const auto& J, const Eigen::Vector3d& r, double weight) {
    for (int a = 0; a < 3; ++a) {
      if (weight > 0) {
        if (jacobians)
          for (Index k = 0; k < da; ++k) w.Js(out.ns, k) = J(a, active[static_cast<size_t>(k)]);
        w.rs[out.ns] = r[a];
        w.omega[out.ns++] = weight;
      } else {
        if (jacobians)
          for (Index k = 0; k < da; ++k) w.Jh(out.nh, k) = J(a, active[static_cast<size_t>(k)]);
        w.ch[out.nh++] = -r[a];
      }
    }
    if (weight > 0) out.soft += weight * r.squaredNorm();
  };
  for (size_t e = 0; e < goals.size(); ++e) {
    const IkGoal& g = goals[e];
    const Index eff = s.effectors()[e];
    if (g.has_position) {
      const Eigen::Vector3d p = jacobians ? s.skeleton().effector_jacobian(w.y_full, eff, w.skeleton, w.J)
                                          : s.skeleton().effector_position(w.y_full, eff, w.skeleton);
      const Eigen::Vector3d r = p - g.target;
      add_rows(w.J, r, g.weight);
      out.position_error = std::max(out.position_error, r.norm());
      if (g.weight <= 0) out.hard = std::max(out.hard, r.norm() / s.scale());
    } else {
      s.skeleton().effector_position(w.y_full, eff, w.skeleton);  // the chain's frames, for the orientation
    }
    if (g.has_orientation) {
      Eigen::Vector3d c;
      const double angle = orientation_rows(s, w, eff, g, c, jacobians);
      add_rows(w.Jo, c, g.orientation_weight);
      out.orientation_error = std::max(out.orientation_error, angle);
      if (g.orientation_weight <= 0) out.hard = std::max(out.hard, angle);
    }
  }
  return out;
}

// The reach of an effector chain: its bone lengths from the root (the
// root's own offset, its place in the world, is not part of it).
double chain_length(const Skeleton& s, Index joint) {
  double len = 0;
  for (Index j = joint; s.parents()[static_cast<size_t>(j)] >= 0; j = s.parents()[static_cast<size_t>(j)])
    len += s.offsets().row(j).norm();
  return len;
}

}  // namespace gplvm_ik::detail

namespace gplvm_ik {

void check_path_goals(const MatrixRef& targets, const VectorRef& weights, const MatrixRef& orientations,
                      const VectorRef& orientation_weights, Index E) {
  if (targets.cols() != 3 * E) {
    std::ostringstream s;
    s << "targets must be [T, 3 E] = [T, " << 3 * E << "] for " << E << " effector(s); got " << detail::shape_of(targets);
    detail::fail(s.str());
  }
  if (weights.size() != E) detail::fail("weights must have one entry per effector");
  detail::check_position_goals(targets, E);
  if (orientations.size() > 0) {
    detail::check_orientation_goals(orientations, targets.rows(), E);
    if (orientation_weights.size() != E) detail::fail("orientation_weights must have one entry per effector");
  }
}

void frame_goals(const MatrixRef& targets, Index t, const VectorRef& weights, const MatrixRef& orientations,
                 const VectorRef& orientation_weights, std::vector<IkGoal>& goals) {
  const Index E = weights.size();
  goals.resize(static_cast<size_t>(E));
  const bool oriented = orientations.size() > 0;
  for (Index e = 0; e < E; ++e) {
    IkGoal& g = goals[static_cast<size_t>(e)];
    g.target = targets.row(t).segment<3>(3 * e).transpose();
    g.has_position = !g.target.array().isNaN().all();
    g.weight = weights[e];
    g.has_orientation = oriented && !orientations.row(t).segment<4>(4 * e).array().isNaN().all();
    g.orientation = Eigen::Quaterniond::Identity();
    g.orientation_weight = 0.0;
    if (g.has_orientation) {
      const auto o = orientations.row(t).segment<4>(4 * e);
      g.orientation = Eigen::Quaterniond(o[0], o[1], o[2], o[3]);
      g.orientation_weight = orientation_weights[e];
    }
  }
}

void IkSolver::check_goals(const std::vector<IkGoal>& goals) const {
  if (goals.size() != effectors_.size()) {
    std::ostringstream s;
    s << "expected " << effectors_.size() << " effector target(s); got " << goals.size();
    detail::fail(s.str());
  }
  for (const IkGoal& g : goals) {
    if (g.has_position && !g.target.allFinite()) detail::fail("IK targets must be finite");
    if (!g.has_position && !g.has_orientation)
      detail::fail("a goal without a position (a target of three NaN) needs an orientation goal");
    if (!(std::isfinite(g.weight) && g.weight >= 0)) detail::fail("goal weights must be finite and >= 0");
    if (g.has_orientation) {
      if (!g.orientation.coeffs().allFinite() || !(std::abs(g.orientation.norm() - 1.0) < 1e-6))
        detail::fail("orientation goals must be finite unit quaternions (w, x, y, z)");
      if (!(std::isfinite(g.orientation_weight) && g.orientation_weight >= 0))
        detail::fail("orientation weights must be finite and >= 0");
    }
  }
}

}  // namespace gplvm_ik
