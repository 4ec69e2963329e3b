// Effector goals of the IK: positions and orientations, their residuals and
// Jacobians over the varying pose entries.
#include <algorithm>
#include <cmath>

#include "detail/ik_workspace.hpp"

namespace gplvm_ik::detail {

void scatter(const IkSolver& s, const double* z, Vector& y_full) {
  const Index q = s.likelihood().latent_dim();
  const auto& active = s.likelihood().active();
  const Vector& mean = s.model().mean();
  const Vector& w = s.model().w();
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
  const auto& active = s.likelihood().active();
  const Index da = s.likelihood().active_dim();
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
