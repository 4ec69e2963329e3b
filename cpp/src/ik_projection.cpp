// The reduced formulation's pose: the exact weighted projection of f(x)
// onto the goals, by Anderson-accelerated Gauss-Newton on the KKT
// conditions of min_y L_IK(x, y) subject to the hard goals.
#include <algorithm>
#include <cmath>

#include "detail/ik_workspace.hpp"

namespace gplvm_ik::detail {

namespace {

// H^-1 v for H = C + 2 Js^T Omega Js (C = diag(c), the prior's precision),
// by Woodbury: H^-1 = P - P Js^T (Omega^-1 / 2 + Js P Js^T)^-1 Js P with
// P = C^-1.
void apply_h_inverse(Impl& w, Index ns, const Eigen::LDLT<Matrix>* soft, const Vector& v, Eigen::Ref<Vector> out) {
  out = w.P.cwiseProduct(v);
  if (ns == 0) return;
  auto t = w.tmp.head(ns);
  t.noalias() = w.Js.topRows(ns) * out;
  t = soft->solve(t);
  out -= w.P.cwiseProduct(w.Js.topRows(ns).transpose() * t);
}

// Anderson acceleration (type II, depth 3) of the Gauss-Newton map G:
// w.col holds the iterate y_k, w.ya holds G(y_k); on return w.ya is the
// next iterate, G(y_k) - dG gamma with gamma the least-squares fit of the
// residual F_k = G(y_k) - y_k by its recent differences dF (whitened
// norm). Gauss-Newton ignores the goals' curvature and so converges only
// linearly; the fit recovers the slow directions from the iterates.
void anderson(Impl& w, const Vector& prec, int it, const Vector& lower, const Vector& upper) {
  constexpr int depth = Impl::kAndersonDepth;
  if (it == 0) w.aa_count = 0;
  w.aa_f = w.ya - w.col;
  if (it > 0) {
    const int slot = w.aa_next;
    w.aa_dF.col(slot) = w.aa_f - w.aa_fprev;
    w.aa_dG.col(slot) = w.ya - w.aa_gprev;
    w.aa_next = (slot + 1) % depth;
    w.aa_count = std::min(w.aa_count + 1, depth);
  } else {
    w.aa_next = 0;
  }
  w.aa_fprev = w.aa_f;
  w.aa_gprev = w.ya;
  const int m = w.aa_count;
  if (m == 0) return;
  // Normal equations in the whitened metric, a little ridge for rank loss.
  Eigen::Matrix3d N = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (int i = 0; i < m; ++i) {
    b[i] = w.aa_dF.col(i).dot(prec.cwiseProduct(w.aa_f));
    for (int j = 0; j <= i; ++j) N(i, j) = N(j, i) = w.aa_dF.col(i).dot(prec.cwiseProduct(w.aa_dF.col(j)));
  }
  const double ridge = 1e-10 * N.trace() + 1e-300;
  for (int i = 0; i < m; ++i) N(i, i) += ridge;
  for (int i = m; i < 3; ++i) N(i, i) = 1.0;
  const Eigen::Vector3d gamma = N.ldlt().solve(b);
  for (int i = 0; i < m; ++i) w.ya.noalias() -= gamma[i] * w.aa_dG.col(i);
  for (Index k = 0; k < w.ya.size(); ++k) w.ya[k] = std::clamp(w.ya[k], lower[k], upper[k]);
}

}  // namespace

// The pose that minimises L(x, y) over y for the goals, starting from the
// prior's centre m(x): Gauss-Newton on the KKT conditions C (y - m) + (soft
// terms) = Jh^T lambda, Jh-constraints met (C = diag(c), the prior's
// precision). Fixed points are exact KKT points.
// Leaves the pose (varying entries) in w.ya and returns the largest hard
// goal residual; w.last_soft holds the soft penalty.
double project(const IkSolver& s, Impl& w) {
  const auto& active = s.prior().active();
  const Index da = s.prior().active_dim();
  const Vector& prec = w.prior_ws->prec;
  const Vector& f = w.prior_ws->f;
  // Poses stay inside the solver's box (the data's range, widened). Near
  // the last met projection of this solve (within a fifth of a kernel
  // length) the start is f(x) plus its correction y* - f: the same
  // solution, a few Gauss-Newton iterations sooner.
  const bool near = w.have_offset && s.prior().distance2(w.x, w.offset_x) < 0.04;
  if (near) w.ya = (f + w.offset).cwiseMax(w.pose_lower).cwiseMin(w.pose_upper);
  else w.ya = f.cwiseMax(w.pose_lower).cwiseMin(w.pose_upper);
  couple_velocities(s, w, w.ya);  // a path's velocity entries follow the pose (ik_velocity.cpp)
  double best_hard = std::numeric_limits<double>::infinity(), best_phi = 0;
  w.best_ya = w.ya;
  // Which iterate to keep: while the hard goals are unmet, the one nearest
  // them; once met (to kMet), the latest met one, as the iteration stops
  // only where its steps vanish (a lower phi among met iterates is only a
  // slightly violated goal); without hard goals, the lowest phi.
  constexpr double kMet = 1e-11;
  auto improves = [&](double hard, double phi, bool any_hard) {
    if (!any_hard) return phi < best_phi || best_hard == std::numeric_limits<double>::infinity();
    if (hard <= kMet) return true;
    if (best_hard <= kMet) return false;
    return hard < best_hard * (1 - 1e-12) || (hard <= best_hard * (1 + 1e-12) && phi < best_phi);
  };
  bool any_hard = false;
  double previous_hard = std::numeric_limits<double>::infinity(), best_hard_seen = previous_hard;
  int best_at = 0;
  for (int it = 0; it < 60; ++it) {
    ++w.projection_iterations;
    for (Index k = 0; k < da; ++k) w.y_full[active[static_cast<size_t>(k)]] = w.ya[k];
    const GoalEval ev = evaluate_goals(s, w, true);
    const Index nh = ev.nh, ns = ev.ns;
    const double hard = ev.hard, soft = ev.soft;
    const double phi = 0.5 * (w.ya - f).dot(prec.cwiseProduct(w.ya - f)) + soft;
    any_hard = nh > 0;
    if (improves(hard, phi, any_hard)) {
      best_hard = hard;
      best_phi = phi;
      w.best_ya = w.ya;
      w.last_soft = soft;
    }
    // g = C (y - m) + 2 Js^T Omega rs.
    w.g = prec.cwiseProduct(w.ya - f);
    if (ns > 0) w.g.noalias() += 2.0 * w.Js.topRows(ns).transpose() * w.omega.head(ns).cwiseProduct(w.rs.head(ns));
    fold_gradient(s, w, w.g);
    // Entries at a bound whose step points outward are held this iteration
    // (P_k = 0 removes them from H^-1); the step is then solved again.
    coupled_inverse_metric(s, w, w.P);
    for (int pass = 0; pass < 2; ++pass) {
      // The factorisations reuse the workspace's storage (no allocation once
      // the goal count is fixed).
      if (ns > 0) {
        auto Sref = w.S.topLeftCorner(ns, ns);
        Sref.noalias() = (w.Js.topRows(ns) * w.P.asDiagonal()).lazyProduct(w.Js.topRows(ns).transpose());
        Sref.diagonal() += (0.5 * w.omega.head(ns).cwiseInverse());
        w.soft_ldlt.compute(Sref);
      }
      const Eigen::LDLT<Matrix>* soft_ldlt = ns > 0 ? &w.soft_ldlt : nullptr;
      w.dfree = -w.g;
      w.col = w.dfree;
      apply_h_inverse(w, ns, soft_ldlt, w.col, w.dfree);
      w.step = w.dfree;
      if (nh > 0) {
        for (Index c = 0; c < nh; ++c) {
          w.col = w.Jh.row(c).transpose();
          apply_h_inverse(w, ns, soft_ldlt, w.col, w.B.col(c));
        }
        auto Cref = w.C.topLeftCorner(nh, nh);
        Cref.noalias() = w.Jh.topRows(nh).lazyProduct(w.B.leftCols(nh));  // tiny: no GEMM packing
        // A little damping keeps unreachable goals (a singular arm) finite.
        Cref.diagonal().array() += 1e-12 * Cref.diagonal().cwiseAbs().maxCoeff() + 1e-300;
        w.hard_ldlt.compute(Cref);
        auto rhs = w.tmp.head(nh);
        rhs = w.ch.head(nh);
        rhs.noalias() -= w.Jh.topRows(nh) * w.dfree;
        rhs = w.hard_ldlt.solve(rhs);
        w.step.noalias() += w.B.leftCols(nh) * rhs;
      }
      bool held = false;
      for (Index k = 0; k < da; ++k) {
        const bool low = w.ya[k] <= w.pose_lower[k] && w.step[k] < 0, high = w.ya[k] >= w.pose_upper[k] && w.step[k] > 0;
        if ((low || high) && w.P[k] != 0.0) {
          w.P[k] = 0.0;
          held = true;
        }
      }
      if (!held) break;
    }
    couple_step(s, w, w.step);
    // Full Gauss-Newton steps (the box keeps them in range). Converged
    // when the step is small next to the correction y - f (both in
    // whitened units, where L_IK's curvature is about 1) or down to the
    // rounding of y: the last step is plain, every other one accelerated.
    const double size = std::sqrt(w.step.dot(prec.cwiseProduct(w.step)));
    const double rounding = 1e-15 * std::sqrt(w.ya.dot(prec.cwiseProduct(w.ya)));
    const double tol = w.final_projection ? 1e-9 : 1e-6;
    // Met: to kMet, or to the tolerance at which a goal counts as met once
    // the goals' residual stops falling: several goals of different kinds
    // (positions in file units, orientations in radians) leave a floor of
    // 1e-9 to 1e-7 from the damping of their ill-scaled normal matrix C,
    // where the iteration would otherwise run to its cap every time.
    const bool met = hard <= kMet || (hard <= s.options().feasible_tol && hard >= 0.5 * previous_hard);
    previous_hard = hard;
    // Far from the goals full Gauss-Newton steps can cycle without getting
    // nearer (seen with three goals on an unseen trial: the residual
    // wandering between 0.05 and 0.2 for all 60 iterations): with no new
    // best in kStall iterations (twice the Anderson depth) while the best is
    // still far (kFar: 1% of the effectors' reach, or 0.01 rad), this x is
    // left as it is, unmet, and SLSQP's line search steps back from it.
    // Nearer than that, many goals converge slowly but do converge (twenty
    // observed joints' orientations), so the iteration goes on. The final
    // projection of an answer (and project()) runs to the end, and so does
    // every projection of a frame's second search (IkSolver::solve) when
    // all its starts ended unmet after one gave up.
    constexpr int kStall = 2 * Impl::kAndersonDepth;
    constexpr double kFar = 1e-2;
    if (hard < best_hard_seen) {
      best_hard_seen = hard;
      best_at = it;
    }
    if (!w.final_projection && !w.patient && best_hard_seen > kFar && it - best_at >= kStall) {
      w.gave_up = true;
      break;
    }
    const bool done = (nh == 0 || met) && size <= tol * std::sqrt(2.0 * phi) + rounding;
    w.col = w.ya;  // this iterate
    w.ya += w.step;
    for (Index k = 0; k < da; ++k) w.ya[k] = std::clamp(w.ya[k], w.pose_lower[k], w.pose_upper[k]);
    couple_velocities(s, w, w.ya);
    if (done) break;
    anderson(w, prec, it, w.pose_lower, w.pose_upper);
    couple_velocities(s, w, w.ya);
  }
  // The final iterate's goals were not measured yet: measure once more.
  for (Index k = 0; k < da; ++k) w.y_full[active[static_cast<size_t>(k)]] = w.ya[k];
  const GoalEval last = evaluate_goals(s, w, false);
  const double hard = last.hard, soft = last.soft;
  const double phi = 0.5 * (w.ya - f).dot(prec.cwiseProduct(w.ya - f)) + soft;
  if (improves(hard, phi, any_hard) || (!any_hard && phi <= best_phi)) {
    best_hard = hard;
    w.last_soft = soft;
  } else {
    w.ya = w.best_ya;
  }
  for (Index k = 0; k < da; ++k) w.y_full[active[static_cast<size_t>(k)]] = w.ya[k];
  w.last_hard = best_hard;
  if (best_hard <= s.options().constraint_tol) {
    w.offset = w.ya - f;
    w.offset_x = w.x;
    w.have_offset = true;
  }
  return best_hard;
}

}  // namespace gplvm_ik::detail
