// Velocity columns in IK (a skeleton with velocity_fps > 0): at a path's
// frame after the first each varying velocity entry is fps (y_p - y_prev_p)
// of its pose entry p, an equality eliminated by substitution. L_IK's terms
// c_p (y_p - m_p)^2 + c_v (fps (y_p - y_prev_p) - m_v)^2 are then one
// quadratic in y_p of curvature c_p + fps^2 c_v, so the projection's
// metric stays diagonal and its Gauss-Newton step exact. Also the
// solver's side of it: the rule made from the skeleton, a frame's previous
// pose, and with_velocities.
#include <string>
#include <vector>

#include "detail/ik_workspace.hpp"
#include "detail/validate.hpp"

namespace gplvm_ik::detail {

bool coupled(const IkSolver& s, const Impl& w) { return w.has_previous && !s.velocity_coupling().empty(); }

void couple_velocities(const IkSolver& s, const Impl& w, Eigen::Ref<Vector> ya) {
  if (!coupled(s, w)) return;
  const VelocityCoupling& c = s.velocity_coupling();
  const Vector& fixed = s.prior().fixed_pose();  // a constant column's value
  for (size_t i = 0; i < c.velocity.size(); ++i) {
    const Index p = c.pose[i], col = c.pose_column[i];
    const double y = p >= 0 ? ya[p] : fixed[col];
    ya[c.velocity[i]] = c.fps * (y - w.previous[col]);
  }
}

void couple_full(const IkSolver& s, const Impl& w, Vector& y_full) {
  if (!coupled(s, w)) return;
  const VelocityCoupling& c = s.velocity_coupling();
  const auto& active = s.prior().active();
  for (size_t i = 0; i < c.velocity.size(); ++i) {
    const Index col = c.pose_column[i];
    y_full[active[static_cast<size_t>(c.velocity[i])]] = c.fps * (y_full[col] - w.previous[col]);
  }
}

void couple_step(const IkSolver& s, const Impl& w, Eigen::Ref<Vector> step) {
  if (!coupled(s, w)) return;
  const VelocityCoupling& c = s.velocity_coupling();
  for (size_t i = 0; i < c.velocity.size(); ++i)
    step[c.velocity[i]] = c.pose[i] >= 0 ? c.fps * step[c.pose[i]] : 0.0;
}

void fold_gradient(const IkSolver& s, const Impl& w, Eigen::Ref<Vector> g) {
  if (!coupled(s, w)) return;
  const VelocityCoupling& c = s.velocity_coupling();
  for (size_t i = 0; i < c.velocity.size(); ++i) {
    if (c.pose[i] >= 0) g[c.pose[i]] += c.fps * g[c.velocity[i]];
    g[c.velocity[i]] = 0.0;
  }
}

void coupled_inverse_metric(const IkSolver& s, const Impl& w, Eigen::Ref<Vector> P) {
  const Vector& c2 = w.prior_ws->prec;
  P = c2.cwiseInverse();
  if (!coupled(s, w)) return;
  const VelocityCoupling& c = s.velocity_coupling();
  for (size_t i = 0; i < c.velocity.size(); ++i) {
    const Index v = c.velocity[i], p = c.pose[i];
    if (p >= 0) P[p] = 1.0 / (c2[p] + c.fps * c.fps * c2[v]);
    P[v] = 0.0;
  }
}

}  // namespace gplvm_ik::detail

namespace gplvm_ik {

void IkSolver::make_velocity_coupling() {
  if (!skeleton_->has_velocities()) return;
  const Index P = skeleton_->pose_dim(), da = prior_->active_dim();
  std::vector<Index> active_of(static_cast<size_t>(skeleton_->feature_dim()), -1);
  for (Index k = 0; k < da; ++k) active_of[static_cast<size_t>(prior_->active()[static_cast<size_t>(k)])] = k;
  velocity_.fps = skeleton_->velocity_fps();
  for (Index k = 0; k < da; ++k) {
    const Index col = prior_->active()[static_cast<size_t>(k)];
    if (col < P) continue;
    velocity_.velocity.push_back(k);
    velocity_.pose_column.push_back(col - P);
    velocity_.pose.push_back(active_of[static_cast<size_t>(col - P)]);
  }
}

void IkSolver::set_previous(IkWorkspace::Impl& w, const Vector* previous) const {
  w.has_previous = previous != nullptr;
  if (!previous) return;
  if (previous->size() != skeleton_->feature_dim())
    detail::fail("the previous pose must have D = " + std::to_string(skeleton_->feature_dim()) + " entries; got " +
                 std::to_string(previous->size()));
  detail::require_finite("the previous pose", *previous);
  w.previous = *previous;
}

Vector IkSolver::with_velocities(const VectorRef& y, const VectorRef& previous) const {
  if (y.size() != skeleton_->feature_dim() || previous.size() != skeleton_->feature_dim())
    detail::fail("y and previous must have D = " + std::to_string(skeleton_->feature_dim()) + " entries");
  IkWorkspace::Impl w(*this);
  const Vector prev = previous;
  set_previous(w, &prev);
  Vector out = y;
  detail::couple_full(*this, w, out);
  return out;
}

}  // namespace gplvm_ik
