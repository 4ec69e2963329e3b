#include "gplvm_ik/ik.hpp"

#include <nlopt.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <limits>
#include <sstream>
#include <thread>

#include "detail/cross_product.hpp"
#include "detail/packed_symmetric.hpp"
#include "detail/rbf.hpp"
#include "detail/validate.hpp"

namespace gplvm_ik {

const char* to_string(IkStatus status) {
  switch (status) {
    case IkStatus::Converged: return "converged";
    case IkStatus::Roundoff: return "roundoff";
    case IkStatus::MaxIterations: return "max_iterations";
    case IkStatus::Infeasible: return "infeasible";
  }
  return "unknown";
}

// ---------------------------------------------------------------- L_IK -----

PoseLikelihood::PoseLikelihood(const ScaledGplvm& model)
    : model_(&model), active_(model.active_columns()), X_(model.X()) {
  const Index n = model.num_points(), da = static_cast<Index>(active_.size());
  A_.resize(n, da);
  mean_.resize(da);
  w2_.resize(da);
  for (Index k = 0; k < da; ++k) {
    const Index c = active_[static_cast<size_t>(k)];
    A_.col(k) = model.alpha_matrix().col(c);
    mean_[k] = model.mean()[c];
    w2_[k] = model.w()[c] * model.w()[c];
  }
  alpha_ = model.kernel().alpha;
  gamma_ = model.kernel().gamma;
  kxx_ = alpha_ + 1.0 / model.kernel().beta;
  kinv_ = std::make_shared<const detail::PackedSymmetric>(model.kernel_inverse());
}

PoseLikelihood::Workspace::Workspace(const PoseLikelihood& p) {
  const Index n = p.X_.rows(), da = p.active_dim();
  k = Vector::Zero(p.kinv_->padded_size());
  v = Vector::Zero(p.kinv_->padded_size());
  kx.resize(n, p.latent_dim() + 1);  // [k, k . X_1, ..., k . X_q]
  moments.resize(da, p.latent_dim() + 1);
  f.resize(da);
  d.resize(da);
  r.resize(da);
}

double PoseLikelihood::predict(const VectorRef& x, Workspace& ws) const {
  const Index n = X_.rows(), q = X_.cols(), da = active_dim();
  detail::rbf_column(X_, x.data(), gamma_, alpha_, ws.k.data());  // k(x) [N]
  kinv_->multiply(ws.k.data(), ws.v.data());  // K^-1 k(x): N^2 / 2 reads
  // One pass over A for f(x) = mu + A^T k and the moments A^T (k . X_a)
  // that make df/dx = -gamma (A^T k x^T - A^T (k . X)).
  ws.kx.col(0) = ws.k.head(n);
  for (Index a = 0; a < q; ++a) ws.kx.col(1 + a) = ws.k.head(n).cwiseProduct(X_.col(a));
  detail::cross_product(A_.data(), n, da, ws.kx.data(), q + 1, ws.moments.data());
  ws.f = mean_ + ws.moments.col(0);
  // sigma^2 >= 1/beta in exact arithmetic; guard the rounding.
  return std::max(kxx_ - ws.k.dot(ws.v), 1e-12 * kxx_);
}

double PoseLikelihood::core(const VectorRef& x, const VectorRef& ya, Workspace& ws, bool gradient,
                            Eigen::Ref<Vector> gx, Eigen::Ref<Vector> gya) const {
  const double s2 = predict(x, ws);
  if (gradient) return finish(x, ya, ws, s2, gx, gya);
  ws.d = ya - ws.f;
  const double s = ws.d.dot(w2_.cwiseProduct(ws.d));
  return s / (2 * s2) + 0.5 * static_cast<double>(active_dim()) * std::log(s2) + 0.5 * x.squaredNorm();
}

double PoseLikelihood::finish(const VectorRef& x, const VectorRef& ya, Workspace& ws, double s2,
                              Eigen::Ref<Vector> gx, Eigen::Ref<Vector> gya) const {
  const double da = static_cast<double>(active_dim());
  ws.d = ya - ws.f;
  ws.r = w2_.cwiseProduct(ws.d);  // r = W^2 (y - f)
  const double s = ws.d.dot(ws.r);
  const double value = s / (2 * s2) + 0.5 * da * std::log(s2) + 0.5 * x.squaredNorm();
  gya = ws.r / s2;
  const double dL_ds2 = -s / (2 * s2 * s2) + da / (2 * s2);
  // dk_i/dx = -gamma k_i (x - x_i): (df/dx)^T r = -gamma (x (A^T k).r - (A^T (k . X))^T r)
  // from predict's moments, and -2 (dk/dx)^T K^-1 k = 2 gamma (x sum(k.v) - X^T (k.v)).
  const Index n = X_.rows(), q = X_.cols();
  const double kr = ws.moments.col(0).dot(ws.r), kv = ws.k.dot(ws.v);
  for (Index a = 0; a < q; ++a) {
    const double dfx_r = -gamma_ * (x[a] * kr - ws.moments.col(1 + a).dot(ws.r));
    double xkv = 0;
    for (Index i = 0; i < n; ++i) xkv += X_(i, a) * ws.k[i] * ws.v[i];
    const double ds2 = 2.0 * gamma_ * (x[a] * kv - xkv);
    gx[a] = -dfx_r / s2 + dL_ds2 * ds2 + x[a];
  }
  return value;
}

double PoseLikelihood::value_and_gradient(const VectorRef& x, const VectorRef& ya, Workspace& ws,
                                          Eigen::Ref<Vector> gx, Eigen::Ref<Vector> gya) const {
  if (x.size() != latent_dim() || ya.size() != active_dim())
    detail::fail("L_IK needs x[" + std::to_string(latent_dim()) + "] and y[" + std::to_string(active_dim()) + "]");
  return core(x, ya, ws, true, gx, gya);
}

double PoseLikelihood::value(const VectorRef& x, const VectorRef& ya, Workspace& ws) const {
  if (x.size() != latent_dim() || ya.size() != active_dim())
    detail::fail("L_IK needs x[" + std::to_string(latent_dim()) + "] and y[" + std::to_string(active_dim()) + "]");
  Vector gx(0), gy(0);
  return core(x, ya, ws, false, gx, gy);
}

// ------------------------------------------------------------ workspace ----

struct IkWorkspace::Impl {
  explicit Impl(const IkSolver& s)
      : likelihood(s.likelihood()),
        skeleton(s.skeleton()),
        y_full(s.y_fixed_),
        J(3, s.skeleton().feature_dim()),
        gx(s.likelihood().latent_dim()),
        gy(s.likelihood().active_dim()),
        ya(s.likelihood().active_dim()),
        x(s.likelihood().latent_dim()),
        z(static_cast<size_t>(s.likelihood().latent_dim() + s.likelihood().active_dim())),
        best_z(z.size()),
        distance(static_cast<size_t>(s.model().num_points())) {
    // Up to 6 rows per effector: its position and its orientation.
    const Index da = s.likelihood().active_dim(), e3 = 6 * static_cast<Index>(s.effectors().size());
    Jh.resize(e3, da);
    Js.resize(e3, da);
    B.resize(da, e3);
    ch.resize(e3);
    rs.resize(e3);
    omega.resize(e3);
    P.resize(da);
    g.resize(da);
    dfree.resize(da);
    step.resize(da);
    tmp.resize(e3);
    best_ya.resize(da);
    col.resize(da);
    Jw.resize(3, s.skeleton().feature_dim());
    Jo.resize(3, s.skeleton().feature_dim());
    S.resize(e3, e3);
    soft_ldlt = Eigen::LDLT<Matrix>(e3);
    hard_ldlt = Eigen::LDLT<Matrix>(e3);
    C.resize(e3, e3);
    offset.resize(da);
    last_z.resize(static_cast<size_t>(s.likelihood().latent_dim()));
    aa_dF.resize(da, kAndersonDepth);
    aa_dG.resize(da, kAndersonDepth);
    aa_f.resize(da);
    aa_fprev.resize(da);
    aa_gprev.resize(da);
    offset_x.resize(s.likelihood().latent_dim());
  }
  PoseLikelihood::Workspace likelihood;
  SkeletonWorkspace skeleton;
  Vector y_full;  // [D]
  Matrix J;       // [3, D]
  Vector gx, gy, ya, x;
  std::vector<double> z, best_z;
  std::vector<std::pair<double, Index>> distance;  // restart candidates
  // Reduced formulation: the projection of f(x) onto the goals.
  Matrix Jh, Js, B;       // [3H, Da], [3S, Da], [Da, 3H]
  Vector ch, rs, omega, P, g, dfree, step, tmp, best_ya, col;  // goal residuals, weights, H^-1 pieces
  Matrix S, C;            // [3S, 3S], [3H, 3H]
  Matrix Jw, Jo;          // [3, D] angular and orientation-residual Jacobians
  Eigen::LDLT<Matrix> soft_ldlt, hard_ldlt;
  double last_hard = 0, last_soft = 0, last_value = 0;
  // The last projection that met its goals, within this solve: its x and
  // y* - f(x). The correction varies smoothly with x, so the next
  // projection nearby starts from f(x) plus it (see project()).
  Vector offset, offset_x;
  bool have_offset = false;
  // The projection's stopping rule: during the search, a step 1e-6 of the
  // correction (L changes by its square; dL/dx to 1e-6, below what SLSQP's
  // tolerances resolve); at the answer, 1e-9.
  bool final_projection = false;
  // The point of the last reduced evaluation and its sigma^2 (its
  // prediction fills the likelihood workspace).
  std::vector<double> last_z;
  double last_s2 = 0;
  bool have_last_z = false;
  // Anderson acceleration of the projection: recent differences.
  static constexpr int kAndersonDepth = 3;
  Matrix aa_dF, aa_dG;  // [Da, depth]
  Vector aa_f, aa_fprev, aa_gprev;
  int aa_count = 0, aa_next = 0;
  // Where one solve's time goes (all its starts; see IkResult).
  double model_seconds = 0, kinematics_seconds = 0;
  int projection_iterations = 0;
  // Per-solve state read by the NLopt callbacks.
  const IkSolver* solver = nullptr;
  const std::vector<IkGoal>* goals = nullptr;
  int evaluations = 0;
  double best_violation = std::numeric_limits<double>::infinity();
  std::exception_ptr error;
  nlopt_opt opt = nullptr;
};

IkWorkspace::IkWorkspace(const IkSolver& solver) : impl_(std::make_unique<Impl>(solver)) {}
IkWorkspace::~IkWorkspace() = default;

// --------------------------------------------------------------- solver ----

namespace {

using Impl = IkWorkspace::Impl;
using Clock = std::chrono::steady_clock;

double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// The optimiser works on z = [x, u] with y_k = mean_k + u_k / w_k for the
// varying entries: whitened poses, in which L_IK's curvature is about the
// same (1 / sigma^2) in every direction. Writes the full pose.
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

struct GoalEval {
  Index nh = 0, ns = 0;       // hard and soft rows filled
  double hard = 0;            // largest hard residual, relative: distance / scale, or angle
  double soft = 0;            // sum of weight * |residual|^2 over soft goals
  double position_error = 0;  // largest effector distance (file units), all goals
  double orientation_error = 0;  // largest angle to an orientation goal (radians)
};

// The orientation residual of a goal and its Jacobian (3 x D into w.Jo);
// needs w.skeleton filled for the effector. Returns the angle.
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

// Evaluates every goal at the pose in w.y_full. With jacobians, fills the
// hard rows (w.Jh over the varying entries, w.ch = -residual) and the soft
// rows (w.Js, w.rs = residual, w.omega = weight).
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
    const Eigen::Vector3d p = jacobians ? s.skeleton().effector_jacobian(w.y_full, eff, w.skeleton, w.J)
                                        : s.skeleton().effector_position(w.y_full, eff, w.skeleton);
    const Eigen::Vector3d r = p - g.target;
    add_rows(w.J, r, g.weight);
    out.position_error = std::max(out.position_error, r.norm());
    if (g.weight <= 0) out.hard = std::max(out.hard, r.norm() / s.scale());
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

double objective(unsigned n, const double* z, double* grad, void* data) {
  auto* w = static_cast<Impl*>(data);
  try {
    const IkSolver& s = *w->solver;
    const Index q = s.likelihood().latent_dim(), da = s.likelihood().active_dim();
    const auto& active = s.likelihood().active();
    const Vector& wk = s.model().w();
    scatter(s, z, w->y_full);
    for (Index k = 0; k < da; ++k) w->ya[k] = w->y_full[active[static_cast<size_t>(k)]];
    // z starts with xi = sqrt(gamma) x: latent steps in units of the kernel's length scale.
    const double rx = s.latent_scale();
    for (Index a = 0; a < q; ++a) w->x[a] = z[a] / rx;
    const Vector& x = w->x;
    ++w->evaluations;
    const double c = s.objective_scale();
    double value;
    const Clock::time_point t0 = Clock::now();
    if (grad) value = s.likelihood().value_and_gradient(x, w->ya, w->likelihood, w->gx, w->gy);
    else value = s.likelihood().value(x, w->ya, w->likelihood);
    w->model_seconds += since(t0);
    value *= c;
    if (grad) {
      Eigen::Map<Vector>(grad, q) = (c / rx) * w->gx;
      for (Index k = 0; k < da; ++k) grad[q + k] = c * w->gy[k] / wk[active[static_cast<size_t>(k)]];
    }
    // Soft goals: weight * |residual|^2 (positions and orientations).
    bool any_soft = false;
    for (const IkGoal& g : *w->goals) any_soft = any_soft || g.weight > 0 || (g.has_orientation && g.orientation_weight > 0);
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
    return value;
  } catch (...) {
    w->error = std::current_exception();
    nlopt_force_stop(w->opt);
    return 0.0;
  }
}

// Hard goals: residual = 0, three rows per position or orientation goal.
void constraints(unsigned m, double* result, unsigned n, const double* z, double* grad, void* data) {
  auto* w = static_cast<Impl*>(data);
  try {
    const IkSolver& s = *w->solver;
    const Index q = s.likelihood().latent_dim();
    const auto& active = s.likelihood().active();
    const Vector& wk = s.model().w();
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

// H^-1 v for H = M / s2 + 2 Js^T Omega Js (M = W^2 diagonal), by Woodbury:
// H^-1 = P - P Js^T (Omega^-1 / 2 + Js P Js^T)^-1 Js P with P = s2 M^-1.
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
void anderson(Impl& w, const Vector& w2, double s2, int it, const Vector& lower, const Vector& upper) {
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
    b[i] = w.aa_dF.col(i).dot(w2.cwiseProduct(w.aa_f)) / s2;
    for (int j = 0; j <= i; ++j) N(i, j) = N(j, i) = w.aa_dF.col(i).dot(w2.cwiseProduct(w.aa_dF.col(j))) / s2;
  }
  const double ridge = 1e-10 * N.trace() + 1e-300;
  for (int i = 0; i < m; ++i) N(i, i) += ridge;
  for (int i = m; i < 3; ++i) N(i, i) = 1.0;
  const Eigen::Vector3d gamma = N.ldlt().solve(b);
  for (int i = 0; i < m; ++i) w.ya.noalias() -= gamma[i] * w.aa_dG.col(i);
  for (Index k = 0; k < w.ya.size(); ++k) w.ya[k] = std::clamp(w.ya[k], lower[k], upper[k]);
}

// The pose that minimises L_IK(x, y) over y for the goals, starting from
// f(x): Gauss-Newton on the KKT conditions M (y - f) / s2 + (soft terms) =
// Jh^T lambda, Jh-constraints met. Fixed points are exact KKT points.
// Leaves the pose (varying entries) in w.ya and returns the largest hard
// goal residual; w.last_soft holds the soft penalty.
double project(const IkSolver& s, Impl& w, double s2) {
  const auto& active = s.likelihood().active();
  const Index da = s.likelihood().active_dim();
  const Vector& w2 = s.likelihood().weights_squared();
  // Poses stay inside the solver's box (the data's range, widened). Near
  // the last met projection of this solve (within a fifth of a kernel
  // length) the start is f(x) plus its correction y* - f: the same
  // solution, a few Gauss-Newton iterations sooner.
  const bool near = w.have_offset && s.model().kernel().gamma * (w.x - w.offset_x).squaredNorm() < 0.04;
  if (near) w.ya = (w.likelihood.f + w.offset).cwiseMax(s.pose_lower()).cwiseMin(s.pose_upper());
  else w.ya = w.likelihood.f.cwiseMax(s.pose_lower()).cwiseMin(s.pose_upper());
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
  for (int it = 0; it < 60; ++it) {
    ++w.projection_iterations;
    for (Index k = 0; k < da; ++k) w.y_full[active[static_cast<size_t>(k)]] = w.ya[k];
    const GoalEval ev = evaluate_goals(s, w, true);
    const Index nh = ev.nh, ns = ev.ns;
    const double hard = ev.hard, soft = ev.soft;
    const double phi = (w.ya - w.likelihood.f).dot(w2.cwiseProduct(w.ya - w.likelihood.f)) / (2 * s2) + soft;
    any_hard = nh > 0;
    if (improves(hard, phi, any_hard)) {
      best_hard = hard;
      best_phi = phi;
      w.best_ya = w.ya;
      w.last_soft = soft;
    }
    // g = M (y - f) / s2 + 2 Js^T Omega rs.
    w.g = w2.cwiseProduct(w.ya - w.likelihood.f) / s2;
    if (ns > 0) w.g.noalias() += 2.0 * w.Js.topRows(ns).transpose() * w.omega.head(ns).cwiseProduct(w.rs.head(ns));
    // Entries at a bound whose step points outward are held this iteration
    // (P_k = 0 removes them from H^-1); the step is then solved again.
    w.P = s2 * w2.cwiseInverse();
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
        const bool low = w.ya[k] <= s.pose_lower()[k] && w.step[k] < 0, high = w.ya[k] >= s.pose_upper()[k] && w.step[k] > 0;
        if ((low || high) && w.P[k] != 0.0) {
          w.P[k] = 0.0;
          held = true;
        }
      }
      if (!held) break;
    }
    // Full Gauss-Newton steps (the box keeps them in range). Converged
    // when the step is small next to the correction y - f (both in
    // whitened units, where L_IK's curvature is about 1) or down to the
    // rounding of y: the last step is plain, every other one accelerated.
    const double size = std::sqrt(w.step.dot(w2.cwiseProduct(w.step)) / s2);
    const double rounding = 1e-15 * std::sqrt(w.ya.dot(w2.cwiseProduct(w.ya)) / s2);
    const double tol = w.final_projection ? 1e-9 : 1e-6;
    const bool done = (nh == 0 || hard <= kMet) && size <= tol * std::sqrt(2.0 * phi) + rounding;
    w.col = w.ya;  // this iterate
    w.ya += w.step;
    for (Index k = 0; k < da; ++k) w.ya[k] = std::clamp(w.ya[k], s.pose_lower()[k], s.pose_upper()[k]);
    if (done) break;
    anderson(w, w2, s2, it, s.pose_lower(), s.pose_upper());
  }
  // The final iterate's goals were not measured yet: measure once more.
  for (Index k = 0; k < da; ++k) w.y_full[active[static_cast<size_t>(k)]] = w.ya[k];
  const GoalEval last = evaluate_goals(s, w, false);
  const double hard = last.hard, soft = last.soft;
  const double phi = (w.ya - w.likelihood.f).dot(w2.cwiseProduct(w.ya - w.likelihood.f)) / (2 * s2) + soft;
  if (improves(hard, phi, any_hard) || (!any_hard && phi <= best_phi)) {
    best_hard = hard;
    w.last_soft = soft;
  } else {
    w.ya = w.best_ya;
  }
  for (Index k = 0; k < da; ++k) w.y_full[active[static_cast<size_t>(k)]] = w.ya[k];
  w.last_hard = best_hard;
  if (best_hard <= s.options().constraint_tol) {
    w.offset = w.ya - w.likelihood.f;
    w.offset_x = w.x;
    w.have_offset = true;
  }
  return best_hard;
}

// The reduced objective: L_IK(x, y*(x)) (+ soft penalties), scaled, over
// z = sqrt(gamma) x; its gradient is dL_IK/dx at (x, y*) (envelope theorem).
double reduced_objective(unsigned n, const double* z, double* grad, void* data) {
  auto* w = static_cast<Impl*>(data);
  try {
    const IkSolver& s = *w->solver;
    const Index q = static_cast<Index>(n);
    const double rx = s.latent_scale(), c = s.objective_scale();
    for (Index a = 0; a < q; ++a) w->x[a] = z[a] / rx;
    ++w->evaluations;
    const Clock::time_point t0 = Clock::now();
    // The answer's final projection is usually at SLSQP's last point: its
    // prediction is still in the workspace.
    const bool again = w->have_last_z && std::equal(z, z + n, w->last_z.begin());
    const double s2 = again ? w->last_s2 : s.likelihood().predict(w->x, w->likelihood);
    std::copy(z, z + n, w->last_z.begin());
    w->last_s2 = s2;
    w->have_last_z = true;
    const Clock::time_point t1 = Clock::now();
    const double hard = project(s, *w, s2);
    const Clock::time_point t2 = Clock::now();
    const double value = s.likelihood().finish(w->x, w->ya, w->likelihood, s2, w->gx, w->gy) + w->last_soft;
    w->last_value = value;
    w->model_seconds += std::chrono::duration<double>(t1 - t0).count() + since(t2);
    w->kinematics_seconds += std::chrono::duration<double>(t2 - t1).count();
    if (grad)
      for (Index a = 0; a < q; ++a) grad[a] = c * w->gx[a] / rx;
    if (hard < w->best_violation) {
      w->best_violation = hard;
      std::copy(z, z + n, w->best_z.begin());
    }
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

// Per-solve state of the workspace, before each solve.
void reset(Impl& w, const IkSolver& solver, const std::vector<IkGoal>& goals) {
  w.solver = &solver;
  w.goals = &goals;
  w.evaluations = 0;
  w.have_offset = false;
  w.final_projection = false;
  w.have_last_z = false;
  w.best_violation = std::numeric_limits<double>::infinity();
  w.error = nullptr;
}

// NLopt's SLSQP on n variables with bounds and the stopping rules; run()
// then optimises z in place, destroys it, and rethrows what a callback threw.
nlopt_opt make_slsqp(unsigned n, nlopt_func f, Impl& w, const double* lower, const double* upper,
                     const IkOptions& o) {
  nlopt_opt opt = nlopt_create(NLOPT_LD_SLSQP, n);
  if (!opt) throw std::bad_alloc();
  w.opt = opt;
  nlopt_set_min_objective(opt, f, &w);
  nlopt_set_lower_bounds(opt, lower);
  nlopt_set_upper_bounds(opt, upper);
  nlopt_set_ftol_rel(opt, o.ftol_rel);
  nlopt_set_xtol_rel(opt, o.xtol_rel);
  nlopt_set_maxeval(opt, o.max_evaluations);
  nlopt_set_maxtime(opt, o.max_seconds);
  return opt;
}

nlopt_result run(nlopt_opt opt, double* z, Impl& w) {
  double fmin = 0;
  const nlopt_result code = nlopt_optimize(opt, z, &fmin);
  nlopt_destroy(opt);
  w.opt = nullptr;
  if (w.error) std::rethrow_exception(w.error);
  return code;
}

// The reach of an effector chain: its bone lengths from the root (the
// root's own offset, its place in the world, is not part of it).
double chain_length(const Skeleton& s, Index joint) {
  double len = 0;
  for (Index j = joint; s.parents()[static_cast<size_t>(j)] >= 0; j = s.parents()[static_cast<size_t>(j)])
    len += s.offsets().row(j).norm();
  return len;
}

}  // namespace

IkSolver::IkSolver(const ScaledGplvm& model, const Skeleton& skeleton, std::vector<std::string> effectors,
                   IkOptions options)
    : model_(&model), skeleton_(&skeleton), likelihood_(model), options_(options) {
  if (model.output_dim() != skeleton.feature_dim()) {
    std::ostringstream s;
    s << "the model's poses have D = " << model.output_dim() << " entries but the skeleton's layout has "
      << skeleton.feature_dim() << ": they do not describe the same features";
    detail::fail(s.str());
  }
  if (effectors.empty()) detail::fail("IK needs at least one effector");
  for (const std::string& name : effectors) {
    effectors_.push_back(skeleton.effector_index(name));
    const Index joint = skeleton.effectors()[static_cast<size_t>(effectors_.back())].joint;
    scale_ = std::max(scale_, chain_length(skeleton, joint) +
                                  skeleton.effectors()[static_cast<size_t>(effectors_.back())].offset.norm());
  }
  if (options_.max_evaluations < 1) detail::fail("max_evaluations must be >= 1");
  y_fixed_ = model.mean();
  // Bounds on z = [x, ya]: the latent cloud and the pose range, widened.
  const Index q = likelihood_.latent_dim(), da = likelihood_.active_dim();
  lower_.resize(q + da);
  upper_.resize(q + da);
  for (Index c = 0; c < q; ++c) {
    const double lo = model.X().col(c).minCoeff(), hi = model.X().col(c).maxCoeff(), pad = 0.5 * (hi - lo) + 1.0;
    latent_scale_ = std::sqrt(model.kernel().gamma);
    lower_[c] = (lo - pad) * latent_scale_;
    upper_[c] = (hi + pad) * latent_scale_;
  }
  for (Index k = 0; k < da; ++k) {
    const Index col = likelihood_.active()[static_cast<size_t>(k)];
    const double lo = model.Y().col(col).minCoeff(), hi = model.Y().col(col).maxCoeff(), pad = hi - lo;
    const double wk = model.w()[col], mu = model.mean()[col];
    lower_[q + k] = (lo - pad - mu) * wk;
    upper_[q + k] = (hi + pad - mu) * wk;
  }
  // sigma^2 >= 1/beta: scaling L_IK by 1/beta keeps its curvature near 1.
  objective_scale_ = 1.0 / model.kernel().beta;
  pose_lower_.resize(da);
  pose_upper_.resize(da);
  for (Index k = 0; k < da; ++k) {
    const Index col = likelihood_.active()[static_cast<size_t>(k)];
    pose_lower_[k] = model.mean()[col] + lower_[q + k] / model.w()[col];
    pose_upper_[k] = model.mean()[col] + upper_[q + k] / model.w()[col];
  }
  if (options_.restarts < 0) detail::fail("restarts must be >= 0");
  const Index E = static_cast<Index>(effectors_.size());
  train_effectors_.resize(model.num_points(), 3 * E);
  for (Index e = 0; e < E; ++e)
    train_effectors_.middleCols<3>(3 * e) = skeleton.effector_positions(model.Y(), effectors_[static_cast<size_t>(e)]);
}

Vector IkSolver::home_latent() const {
  Vector x = Vector::Zero(likelihood_.latent_dim());
  for (Index t : model_->trial_starts()) x += model_->X().row(t).transpose();
  return x / static_cast<double>(model_->trial_starts().size());
}

Vector IkSolver::predicted_pose(const VectorRef& x) const {
  PoseLikelihood::Workspace ws(likelihood_);
  likelihood_.predict(x, ws);
  Vector y = y_fixed_;
  for (Index k = 0; k < likelihood_.active_dim(); ++k) y[likelihood_.active()[static_cast<size_t>(k)]] = ws.f[k];
  return y;
}

void IkSolver::check_goals(const std::vector<IkGoal>& goals) const {
  if (goals.size() != effectors_.size()) {
    std::ostringstream s;
    s << "expected " << effectors_.size() << " effector target(s); got " << goals.size();
    detail::fail(s.str());
  }
  for (const IkGoal& g : goals) {
    if (!g.target.allFinite()) detail::fail("IK targets must be finite");
    if (!(std::isfinite(g.weight) && g.weight >= 0)) detail::fail("goal weights must be finite and >= 0");
    if (g.has_orientation) {
      if (!g.orientation.coeffs().allFinite() || !(std::abs(g.orientation.norm() - 1.0) < 1e-6))
        detail::fail("orientation goals must be finite unit quaternions (w, x, y, z)");
      if (!(std::isfinite(g.orientation_weight) && g.orientation_weight >= 0))
        detail::fail("orientation weights must be finite and >= 0");
    }
  }
}

IkResult IkSolver::solve(const std::vector<IkGoal>& goals, const VectorRef& x0, const VectorRef& y0,
                         IkWorkspace& workspace) const {
  const auto start = std::chrono::steady_clock::now();
  check_goals(goals);
  Impl& w = *workspace.impl_;
  w.model_seconds = w.kinematics_seconds = 0;
  w.projection_iterations = 0;
  IkResult best = solve_from(goals, x0, y0, workspace);
  int evaluations = best.iterations;
  if (options_.restarts > 0) {
    // Also start from the training poses whose effectors lie nearest the
    // targets, and keep the best answer: a warm start alone cannot cross
    // between distant parts of the latent space.
    const Index n = model_->num_points(), E = static_cast<Index>(goals.size());
    for (Index i = 0; i < n; ++i) {
      double d = 0;
      for (Index e = 0; e < E; ++e)
        d += (train_effectors_.row(i).segment<3>(3 * e).transpose() - goals[static_cast<size_t>(e)].target).squaredNorm();
      w.distance[static_cast<size_t>(i)] = {d, i};
    }
    const size_t k = std::min<size_t>(static_cast<size_t>(options_.restarts), static_cast<size_t>(n));
    std::partial_sort(w.distance.begin(), w.distance.begin() + static_cast<std::ptrdiff_t>(k), w.distance.end());
    const double gamma = model_->kernel().gamma;
    for (size_t c = 0; c < k; ++c) {
      const Index i = w.distance[c].second;
      // A seed within one kernel length of the answer so far adds nothing.
      if (gamma * (model_->X().row(i).transpose() - best.x).squaredNorm() < 1.0) continue;
      IkResult r = solve_from(goals, model_->X().row(i).transpose(), model_->Y().row(i).transpose(), workspace);
      evaluations += r.iterations;
      if (better(r, best)) best = std::move(r);
    }
  }
  if (best.status == IkStatus::Infeasible && options_.formulation == IkFormulation::Reduced) {
    // The projection of f(x) onto the goals is Gauss-Newton and can stall
    // (a near-singular arm, a bound); the joint problem then decides.
    IkResult r = solve_joint(goals, x0, y0, workspace);
    evaluations += r.iterations;
    if (better(r, best)) best = std::move(r);
  }
  best.iterations = evaluations;
  best.model_seconds = w.model_seconds;
  best.kinematics_seconds = w.kinematics_seconds;
  best.projection_iterations = w.projection_iterations;
  best.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return best;
}

bool IkSolver::better(const IkResult& a, const IkResult& b) {
  const bool fa = a.status != IkStatus::Infeasible, fb = b.status != IkStatus::Infeasible;
  if (fa != fb) return fa;
  if (!fa) return a.error < b.error;
  return a.objective < b.objective;
}

IkResult IkSolver::solve_reduced(const std::vector<IkGoal>& goals, const VectorRef& x0, IkWorkspace& workspace) const {
  const Index q = likelihood_.latent_dim();
  Impl& w = *workspace.impl_;
  reset(w, *this, goals);
  double z[16];  // q is small (the model's latent dimension)
  if (q > 16) detail::fail("the reduced IK formulation supports latent dimensions up to 16");
  for (Index c = 0; c < q; ++c) z[c] = std::clamp(x0[c] * latent_scale_, lower_[c], upper_[c]);
  std::copy(z, z + q, w.best_z.begin());
  const nlopt_result code =
      run(make_slsqp(static_cast<unsigned>(q), reduced_objective, w, lower_.data(), upper_.data(), options_), z, w);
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
  r.x = Eigen::Map<const Vector>(z, q) / latent_scale_;
  r.y = w.y_full;
  const GoalEval ev = evaluate_goals(*this, w, false);
  r.error = ev.position_error;
  r.orientation_error = ev.orientation_error;
  if (ev.hard > options_.feasible_tol) r.status = IkStatus::Infeasible;
  else if (code == NLOPT_MAXEVAL_REACHED || code == NLOPT_MAXTIME_REACHED) r.status = IkStatus::MaxIterations;
  else if (code == NLOPT_ROUNDOFF_LIMITED || code < 0) r.status = IkStatus::Roundoff;
  else r.status = IkStatus::Converged;
  r.objective = w.last_value;  // L_IK + soft terms at (x, y*), from the last evaluation (at z)
  r.iterations = evaluations;
  return r;
}

IkResult IkSolver::solve_from(const std::vector<IkGoal>& goals, const VectorRef& x0, const VectorRef& y0,
                              IkWorkspace& workspace) const {
  const Index q = likelihood_.latent_dim(), da = likelihood_.active_dim(), n = q + da;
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

IkResult IkSolver::solve_joint(const std::vector<IkGoal>& goals, const VectorRef& x0, const VectorRef& y0,
                               IkWorkspace& workspace) const {
  const Index q = likelihood_.latent_dim(), da = likelihood_.active_dim(), n = q + da;
  Impl& w = *workspace.impl_;
  reset(w, *this, goals);
  for (Index c = 0; c < q; ++c)
    w.z[static_cast<size_t>(c)] = std::clamp(x0[c] * latent_scale_, lower_[c], upper_[c]);
  for (Index k = 0; k < da; ++k) {
    const Index col = likelihood_.active()[static_cast<size_t>(k)];
    w.z[static_cast<size_t>(q + k)] =
        std::clamp((y0[col] - model_->mean()[col]) * model_->w()[col], lower_[q + k], upper_[q + k]);
  }
  w.best_z = w.z;

  unsigned hard = 0;
  for (const IkGoal& g : goals) hard += (g.weight > 0 ? 0 : 3) + (g.has_orientation && g.orientation_weight <= 0 ? 3 : 0);
  nlopt_opt opt = make_slsqp(static_cast<unsigned>(n), objective, w, lower_.data(), upper_.data(), options_);
  if (hard > 0) {
    // Position rows in file units, orientation rows in (half-angle) radians.
    std::vector<double> tol;
    for (const IkGoal& g : goals) {
      if (g.weight <= 0) tol.insert(tol.end(), 3, options_.constraint_tol * scale_);
      if (g.has_orientation && g.orientation_weight <= 0) tol.insert(tol.end(), 3, options_.constraint_tol);
    }
    nlopt_add_equality_mconstraint(opt, hard, constraints, &w, tol.data());
  }
  const nlopt_result code = run(opt, w.z.data(), w);

  // Measure the answer; an infeasible end falls back to the closest point seen.
  auto hard_at = [&](const std::vector<double>& z) {
    scatter(*this, z.data(), w.y_full);
    return evaluate_goals(*this, w, false).hard;
  };
  IkResult r;
  if (hard_at(w.z) > options_.feasible_tol && hard_at(w.best_z) < hard_at(w.z)) w.z = w.best_z;
  scatter(*this, w.z.data(), w.y_full);
  const GoalEval ev = evaluate_goals(*this, w, false);
  if (ev.hard > options_.feasible_tol) r.status = IkStatus::Infeasible;
  else if (code == NLOPT_MAXEVAL_REACHED || code == NLOPT_MAXTIME_REACHED) r.status = IkStatus::MaxIterations;
  else if (code == NLOPT_ROUNDOFF_LIMITED || code < 0) r.status = IkStatus::Roundoff;
  else r.status = IkStatus::Converged;
  r.error = ev.position_error;
  r.orientation_error = ev.orientation_error;
  r.x = Eigen::Map<const Vector>(w.z.data(), q) / latent_scale_;
  r.y = w.y_full;
  for (Index k = 0; k < da; ++k) w.ya[k] = w.y_full[likelihood_.active()[static_cast<size_t>(k)]];
  r.objective = likelihood_.value(r.x, w.ya, w.likelihood) + ev.soft;
  r.iterations = w.evaluations;
  return r;
}

TrajectoryResult IkSolver::solve_trajectory(const MatrixRef& targets, const VectorRef& weights, const VectorRef& x0,
                                            const VectorRef& y0, IkWorkspace& ws, const MatrixRef& orientations,
                                            const VectorRef& orientation_weights) const {
  const Index E = static_cast<Index>(effectors_.size());
  const bool oriented = orientations.size() > 0;
  if (oriented && (orientations.rows() != targets.rows() || orientations.cols() != 4 * E)) {
    std::ostringstream s;
    s << "orientations must be [T, 4 E] = [" << targets.rows() << ", " << 4 * E << "]; got " << detail::shape_of(orientations);
    detail::fail(s.str());
  }
  if (oriented && orientation_weights.size() != E) detail::fail("orientation_weights must have one entry per effector");
  if (targets.cols() != 3 * E) {
    std::ostringstream s;
    s << "targets must be [T, 3 E] = [T, " << 3 * E << "] for " << E << " effector(s); got " << detail::shape_of(targets);
    detail::fail(s.str());
  }
  if (weights.size() != E) detail::fail("weights must have one entry per effector");
  detail::require_finite("targets", targets);
  const Index T = targets.rows(), q = likelihood_.latent_dim(), D = skeleton_->feature_dim();
  TrajectoryResult out;
  out.X.resize(T, q);
  out.Y.resize(T, D);
  out.errors.resize(T);
  out.orientation_errors.resize(T);
  out.objectives.resize(T);
  out.seconds.resize(T);
  out.model_seconds.resize(T);
  out.kinematics_seconds.resize(T);
  std::vector<IkGoal> goals(static_cast<size_t>(E));
  Vector x = x0, y = y0;
  for (Index t = 0; t < T; ++t) {
    for (Index e = 0; e < E; ++e) {
      IkGoal& g = goals[static_cast<size_t>(e)];
      g.target = targets.row(t).segment<3>(3 * e).transpose();
      g.weight = weights[e];
      if (oriented) {
        const auto o = orientations.row(t).segment<4>(4 * e);
        g.has_orientation = true;
        g.orientation = Eigen::Quaterniond(o[0], o[1], o[2], o[3]);
        g.orientation_weight = orientation_weights[e];
      }
    }
    const IkResult r = solve(goals, x, y, ws);
    out.X.row(t) = r.x.transpose();
    out.Y.row(t) = r.y.transpose();
    out.errors[t] = r.error;
    out.orientation_errors[t] = r.orientation_error;
    out.objectives[t] = r.objective;
    out.statuses.push_back(r.status);
    out.iterations.push_back(r.iterations);
    out.seconds[t] = r.seconds;
    out.model_seconds[t] = r.model_seconds;
    out.kinematics_seconds[t] = r.kinematics_seconds;
    out.projection_iterations.push_back(r.projection_iterations);
    x = r.x;  // temporal coherence: start the next frame here
    y = r.y;
  }
  return out;
}

std::vector<TrajectoryResult> IkSolver::solve_trajectories(const std::vector<Matrix>& targets, const VectorRef& weights,
                                                           const VectorRef& x0, const VectorRef& y0,
                                                           unsigned threads) const {
  std::vector<TrajectoryResult> out(targets.size());
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  threads = std::min<unsigned>(threads, static_cast<unsigned>(std::max<size_t>(1, targets.size())));
  std::atomic<size_t> next{0};
  std::vector<std::exception_ptr> errors(threads);
  const Vector x0c = x0, y0c = y0, wc = weights;
  auto work = [&](unsigned id) {
    try {
      IkWorkspace ws(*this);
      for (size_t i = next++; i < targets.size(); i = next++) out[i] = solve_trajectory(targets[i], wc, x0c, y0c, ws);
    } catch (...) {
      errors[id] = std::current_exception();
      next = targets.size();
    }
  };
  if (threads <= 1) {
    work(0);
  } else {
    std::vector<std::thread> pool;
    for (unsigned i = 0; i < threads; ++i) pool.emplace_back(work, i);
    for (auto& t : pool) t.join();
  }
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
  return out;
}

// ------------------------------------------------------------------ DLS ----

DlsSolver::DlsSolver(const Skeleton& skeleton, const VectorRef& home_pose, std::vector<std::string> effectors)
    : DlsSolver(skeleton, home_pose, std::move(effectors), Options{}) {}

DlsSolver::DlsSolver(const Skeleton& skeleton, const VectorRef& home_pose, std::vector<std::string> effectors,
                     Options options)
    : skeleton_(&skeleton), home_(home_pose), options_(options) {
  if (home_.size() != skeleton.feature_dim())
    detail::fail("home_pose must have D = " + std::to_string(skeleton.feature_dim()) + " entries; got " +
                 std::to_string(home_.size()));
  detail::require_finite("home_pose", home_);
  if (effectors.empty()) detail::fail("IK needs at least one effector");
  for (const std::string& name : effectors) {
    effectors_.push_back(skeleton.effector_index(name));
    const Effector& e = skeleton.effectors()[static_cast<size_t>(effectors_.back())];
    scale_ = std::max(scale_, chain_length(skeleton, e.joint) + e.offset.norm());
  }
}

IkResult DlsSolver::solve(const MatrixRef& target_row, const VectorRef& y0, SkeletonWorkspace& ws) const {
  const auto start = std::chrono::steady_clock::now();
  const Index E = static_cast<Index>(effectors_.size()), D = skeleton_->feature_dim();
  Vector y = y0, err(3 * E), step(D);
  Matrix J(3 * E, D), Je(3, D);
  const double lambda2 = std::pow(options_.damping * scale_, 2);
  int it = 0;
  double worst = 0;
  for (; it < options_.max_iterations; ++it) {
    worst = 0;
    for (Index e = 0; e < E; ++e) {
      const Eigen::Vector3d p = skeleton_->effector_jacobian(y, effectors_[static_cast<size_t>(e)], ws, Je);
      J.middleRows<3>(3 * e) = Je;
      err.segment<3>(3 * e) = target_row.row(0).segment<3>(3 * e).transpose() - p;
      worst = std::max(worst, err.segment<3>(3 * e).norm());
    }
    // Damped pseudo-inverse step toward the targets, plus the null-space
    // part of a step toward home: converges to the least-change solution.
    const Matrix JJt = J * J.transpose() + lambda2 * Matrix::Identity(3 * E, 3 * E);
    const Eigen::LDLT<Matrix> ldlt(JJt);
    const Vector to_home = options_.home_gain * (home_ - y);
    step = J.transpose() * ldlt.solve(err) + to_home - J.transpose() * ldlt.solve(J * to_home);
    y += step;
    if (worst <= options_.tol * scale_ && step.norm() <= options_.step_tol * scale_ * 1e3) break;
    if (step.norm() <= options_.step_tol * scale_) break;
  }
  IkResult r;
  r.y = y;
  r.x = Vector(0);
  r.error = 0;
  for (Index e = 0; e < E; ++e)
    r.error = std::max(r.error, (skeleton_->effector_position(y, effectors_[static_cast<size_t>(e)], ws) -
                                 target_row.row(0).segment<3>(3 * e).transpose()).norm());
  r.status = r.error <= 1e-5 * scale_ ? (it < options_.max_iterations ? IkStatus::Converged : IkStatus::MaxIterations)
                                      : IkStatus::Infeasible;
  r.iterations = it + 1;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

TrajectoryResult DlsSolver::solve_trajectory(const MatrixRef& targets) const {
  const Index E = static_cast<Index>(effectors_.size()), T = targets.rows(), D = skeleton_->feature_dim();
  if (targets.cols() != 3 * E) {
    std::ostringstream s;
    s << "targets must be [T, 3 E] = [T, " << 3 * E << "]; got " << detail::shape_of(targets);
    detail::fail(s.str());
  }
  detail::require_finite("targets", targets);
  TrajectoryResult out;
  out.X.resize(T, 0);
  out.Y.resize(T, D);
  out.errors.resize(T);
  out.orientation_errors = Vector::Zero(T);
  out.objectives = Vector::Constant(T, std::numeric_limits<double>::quiet_NaN());
  out.seconds.resize(T);
  out.model_seconds = Vector::Zero(T);  // no learned model: all its time is kinematics
  out.projection_iterations.assign(static_cast<size_t>(T), 0);
  SkeletonWorkspace ws(*skeleton_);
  Vector y = home_;
  for (Index t = 0; t < T; ++t) {
    const IkResult r = solve(targets.row(t), y, ws);
    out.Y.row(t) = r.y.transpose();
    out.errors[t] = r.error;
    out.statuses.push_back(r.status);
    out.iterations.push_back(r.iterations);
    out.seconds[t] = r.seconds;
    y = r.y;
  }
  out.kinematics_seconds = out.seconds;
  return out;
}

}  // namespace gplvm_ik
