#include <algorithm>
#include <atomic>
#include <cmath>
#include <sstream>
#include <thread>

#include "detail/ik_workspace.hpp"
#include "detail/validate.hpp"

namespace gplvm_ik {

const char* to_string(IkStatus status) {
  switch (status) {
    case IkStatus::Converged: return "converged";
    case IkStatus::Roundoff: return "roundoff";
    case IkStatus::MaxIterations: return "max_iterations";
    case IkStatus::Infeasible: return "infeasible";
    case IkStatus::Deadline: return "deadline";
    case IkStatus::Reached: return "reached";
  }
  return "unknown";
}

const char* to_string(RootMode mode) {
  switch (mode) {
    case RootMode::Free: return "free";
    case RootMode::Bounded: return "bounded";
    case RootMode::Fixed: return "fixed";
  }
  return "unknown";
}

RootMode root_mode_from_string(const std::string& name) {
  if (name == "free") return RootMode::Free;
  if (name == "bounded") return RootMode::Bounded;
  if (name == "fixed") return RootMode::Fixed;
  throw std::invalid_argument("root must be one of 'free', 'bounded', 'fixed'; got '" + name + "'");
}

IkWorkspace::IkWorkspace(const IkSolver& solver) : impl_(std::make_unique<Impl>(solver)) {}
IkWorkspace::~IkWorkspace() = default;

namespace {

using detail::Clock;
using detail::GoalEval;
using detail::Impl;
using detail::chain_length;
using detail::evaluate_goals;
using detail::project;
using detail::scatter;
using detail::since;

double objective(unsigned n, const double* z, double* grad, void* data) {
  auto* w = static_cast<Impl*>(data);
  try {
    const IkSolver& s = *w->solver;
    const Index q = s.likelihood().latent_dim(), da = s.likelihood().active_dim();
    const auto& active = s.likelihood().active();
    const Vector& wk = s.model().w();
    scatter(s, z, w->y_full);
    detail::couple_full(s, *w, w->y_full);  // a path's velocity entries follow the pose: not free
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
    value += latent_prior_value(w->prior, x, grad ? &w->gx : nullptr);
    w->model_seconds += since(t0);
    value *= c;
    if (grad) {
      detail::fold_gradient(s, *w, w->gy);
      Eigen::Map<Vector>(grad, q) = (c / rx) * w->gx;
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
    const double value = s.likelihood().finish(w->x, w->ya, w->likelihood, s2, w->gx, w->gy) + w->last_soft +
                         latent_prior_value(w->prior, w->x, &w->gx);
    w->last_value = value;
    w->model_seconds += std::chrono::duration<double>(t1 - t0).count() + since(t2);
    w->kinematics_seconds += std::chrono::duration<double>(t2 - t1).count();
    if (grad)
      for (Index a = 0; a < q; ++a) grad[a] = c * w->gx[a] / rx;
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

// A start's status from how SLSQP ended: unmet goals first, then the
// budget, the evaluation limit, roundoff (and NLopt's failures, whose
// answer still meets the goals), else converged.
IkStatus status_of(nlopt_result code, bool unmet, bool cut) {
  if (unmet) return IkStatus::Infeasible;
  if (code == NLOPT_MAXTIME_REACHED || (code == NLOPT_FORCED_STOP && cut)) return IkStatus::Deadline;
  if (code == NLOPT_MAXEVAL_REACHED) return IkStatus::MaxIterations;
  if (code == NLOPT_ROUNDOFF_LIMITED || code < 0) return IkStatus::Roundoff;
  return IkStatus::Converged;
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
  if (w.has_deadline)  // NLopt's own clock as a second guard (0 would mean none)
    nlopt_set_maxtime(opt, std::max(1e-6, std::chrono::duration<double>(w.deadline - Clock::now()).count()));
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
  if (options_.restart_evaluations < 1) detail::fail("restart_evaluations must be >= 1");
  if (options_.screen_evaluations < 0) detail::fail("screen_evaluations must be >= 0");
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
  // The bounds from the data (IkOptions::root, joint_limits): the root's
  // entries (its translation and quaternion columns) and the other rotated
  // joints' quaternion columns.
  if (!(std::isfinite(options_.root_margin) && options_.root_margin >= 0))
    detail::fail("root_margin must be finite and >= 0");
  if (!(std::isfinite(options_.root_pad) && options_.root_pad >= 0)) detail::fail("root_pad must be finite and >= 0");
  if (!(std::isfinite(options_.limit_margin) && options_.limit_margin >= 0))
    detail::fail("limit_margin must be finite and >= 0");
  {
    const Index D = skeleton.feature_dim();
    // Per column: 0 not bounded, 1 a root translation, 2 a root rotation, 3 a joint's rotation.
    std::vector<int> kind(static_cast<size_t>(D), 0);
    for (Index j = 0; j < skeleton.num_joints(); ++j) {
      const bool root = skeleton.parents()[static_cast<size_t>(j)] == -1;
      if (root && skeleton.translation_slot(j) >= 0)
        for (Index c = 0; c < 3; ++c) kind[static_cast<size_t>(skeleton.translation_slot(j) + c)] = 1;
      if (skeleton.rotation_slot(j) >= 0)
        for (Index c = 0; c < 4; ++c) kind[static_cast<size_t>(skeleton.rotation_slot(j) + c)] = root ? 2 : 3;
    }
    std::vector<Index> active_of(static_cast<size_t>(D), -1);
    for (Index k = 0; k < da; ++k) active_of[static_cast<size_t>(likelihood_.active()[static_cast<size_t>(k)])] = k;
    const bool root_boxed = options_.root != RootMode::Free;
    for (Index col = 0; col < D; ++col) {
      const int c = kind[static_cast<size_t>(col)];
      const Index k = active_of[static_cast<size_t>(col)];
      if (c == 0) continue;
      const bool boxed = c == 3 ? options_.joint_limits : root_boxed;
      if (c != 3 && k >= 0) root_active_.push_back(k);
      if (!boxed) continue;
      boxed_columns_.emplace_back(col, k);
      if (k < 0 || (c != 3 && options_.root != RootMode::Bounded)) continue;  // constant, or set per frame (Fixed)
      // The training range widened by the margin of itself (and root_pad on
      // the root's translation), tighter than the search's own bounds.
      const double lo = model.Y().col(col).minCoeff(), hi = model.Y().col(col).maxCoeff();
      const double pad = c == 3 ? options_.limit_margin * (hi - lo)
                                : options_.root_margin * (hi - lo) + (c == 1 ? options_.root_pad : 0.0);
      const double wk = model.w()[col], mu = model.mean()[col];
      lower_[q + k] = (lo - pad - mu) * wk;
      upper_[q + k] = (hi + pad - mu) * wk;
    }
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
  {
    // Classical IK for goals beyond the pose bounds (see reach): from the
    // learned answer, toward the least change from it.
    std::vector<std::string> names;
    for (const Index e : effectors_) names.push_back(skeleton.effectors()[static_cast<size_t>(e)].name);
    reach_ = std::make_shared<const DlsSolver>(skeleton, model.mean(), std::move(names));
    if (!(std::isfinite(options_.reach_margin) && options_.reach_margin >= 0))
      detail::fail("reach_margin must be finite and >= 0");
    // The translation columns come first in the pose; a constant one's
    // bounds are its value, a varying one's the search's.
    const Index R = 3 * static_cast<Index>(skeleton.translated_joints().size()), D = skeleton.feature_dim();
    reach_lower_ = y_fixed_.head(R);
    reach_upper_ = y_fixed_.head(R);
    for (Index k = 0; k < da; ++k) {
      const Index col = likelihood_.active()[static_cast<size_t>(k)];
      if (col < R && col < D) {
        reach_lower_[col] = pose_lower_[k];
        reach_upper_[col] = pose_upper_[k];
      }
    }
    reach_home_ = predicted_pose(home_latent());
    reach_lower_.array() -= options_.reach_margin * scale_;
    reach_upper_.array() += options_.reach_margin * scale_;
  }
  if (options_.restarts < 0) detail::fail("restarts must be >= 0");
  if (!(std::isfinite(options_.dynamics_weight) && options_.dynamics_weight >= 0))
    detail::fail("dynamics_weight must be finite and >= 0");
  if (model.dynamics().enabled())
    dynamics_ = std::make_shared<const DynamicsPredictor>(model.X(), model.sequences(), model.dynamics());
  if (skeleton.has_velocities()) {
    const Index P = skeleton.pose_dim();
    std::vector<Index> active_of(static_cast<size_t>(skeleton.feature_dim()), -1);
    for (Index k = 0; k < da; ++k) active_of[static_cast<size_t>(likelihood_.active()[static_cast<size_t>(k)])] = k;
    velocity_.fps = skeleton.velocity_fps();
    for (Index k = 0; k < da; ++k) {
      const Index col = likelihood_.active()[static_cast<size_t>(k)];
      if (col < P) continue;
      velocity_.velocity.push_back(k);
      velocity_.pose_column.push_back(col - P);
      velocity_.pose.push_back(active_of[static_cast<size_t>(col - P)]);
    }
  }
  const Index E = static_cast<Index>(effectors_.size());
  if (model.is_sparse()) {
    candidate_X_ = model.inducing();
    candidate_Y_ = model.predict(candidate_X_).mean;
  } else {
    candidate_X_ = model.X();
    candidate_Y_ = model.Y();
  }
  train_effectors_.resize(candidate_X_.rows(), 3 * E);
  for (Index e = 0; e < E; ++e)
    train_effectors_.middleCols<3>(3 * e) = skeleton.effector_positions(candidate_Y_, effectors_[static_cast<size_t>(e)]);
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
  return project_impl(goals, x, w);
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

IkResult IkSolver::project_impl(const std::vector<IkGoal>& goals, const VectorRef& x, IkWorkspace::Impl& w) const {
  const auto start = std::chrono::steady_clock::now();
  const Index q = likelihood_.latent_dim();
  if (x.size() != q) detail::fail("x must have q = " + std::to_string(q) + " entries; got " + std::to_string(x.size()));
  detail::require_finite("x", x);
  reset(w, *this, goals);
  // No start pose: a Fixed root is the model's (within the solver's bounds).
  w.lower = lower_;
  w.upper = upper_;
  w.pose_lower = pose_lower_;
  w.pose_upper = pose_upper_;
  w.final_projection = true;
  std::vector<double> z(static_cast<size_t>(q));
  for (Index a = 0; a < q; ++a) z[static_cast<size_t>(a)] = x[a] * latent_scale_;
  reduced_objective(static_cast<unsigned>(q), z.data(), nullptr, &w);
  if (w.error) std::rethrow_exception(w.error);
  IkResult r;
  r.x = x;
  r.y = w.y_full;
  const GoalEval ev = evaluate_goals(*this, w, false);
  r.error = ev.position_error;
  r.orientation_error = ev.orientation_error;
  r.status = ev.hard > options_.feasible_tol ? IkStatus::Infeasible : IkStatus::Converged;
  r.objective = w.last_value;
  r.iterations = 1;
  r.model_seconds = w.model_seconds;
  r.kinematics_seconds = w.kinematics_seconds;
  r.projection_iterations = w.projection_iterations;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

double latent_prior_value(const LatentPrior& prior, const VectorRef& x, Vector* grad) {
  if (!prior.active()) return 0.0;
  const double precision = prior.weight / prior.variance;
  if (grad) grad->noalias() += precision * (x - prior.mean);
  return 0.5 * precision * (x - prior.mean).squaredNorm() +
         0.5 * prior.weight * static_cast<double>(x.size()) * std::log(prior.variance);
}

int IkSolver::dynamics_order() const { return dynamics_ ? dynamics_->order() : 0; }

LatentPrior IkSolver::dynamics_prior(const MatrixRef& recent) const {
  LatentPrior p;
  Vector scratch;
  dynamics_prior(recent, p, scratch);
  return p;
}

void IkSolver::dynamics_prior(const MatrixRef& recent, LatentPrior& p, Vector& scratch) const {
  p.weight = 0;
  if (!dynamics_ || recent.rows() < dynamics_->order()) return;
  if (recent.cols() != likelihood_.latent_dim()) detail::fail("recent latent points must be [p, q]");
  detail::require_finite("recent latent points", recent);
  p.mean.resize(likelihood_.latent_dim());  // no-ops once sized
  p.variance = dynamics_->predict(recent, p.mean, scratch);
  p.weight = dynamics_->weight() * options_.dynamics_weight;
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

IkResult IkSolver::solve(const std::vector<IkGoal>& goals, const VectorRef& x0, const VectorRef& y0,
                         IkWorkspace& workspace, const LatentPrior& prior, const Vector* previous) const {
  const auto start = std::chrono::steady_clock::now();
  check_goals(goals);
  frame_bounds(y0, *workspace.impl_);
  Impl& w = *workspace.impl_;
  set_previous(w, previous);
  const Index q = likelihood_.latent_dim();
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
  const double gamma = model_->kernel().gamma;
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
      if (gamma * (xs - best.x).squaredNorm() < min_d2 || !time_left()) return;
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
    if (model_->back_constraints().enabled()) {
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
        try_start(candidate_X_.row(i).transpose(), candidate_Y_.row(i).transpose(), 1.0);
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
  best.model_seconds = w.model_seconds;
  best.kinematics_seconds = w.kinematics_seconds;
  best.projection_iterations = w.projection_iterations;
  best.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return best;
}

void IkSolver::frame_bounds(const VectorRef& y0, IkWorkspace::Impl& w) const {
  if (boxed_columns_.empty()) return;
  if (w.lower.size() != lower_.size() || w.reach_lower.size() != skeleton_->feature_dim())
    detail::fail("the workspace belongs to another solver");
  if (y0.size() != skeleton_->feature_dim())
    detail::fail("y0 must have D = " + std::to_string(skeleton_->feature_dim()) + " entries; got " +
                 std::to_string(y0.size()));
  const Index q = likelihood_.latent_dim();
  if (options_.root == RootMode::Fixed)
    for (const Index k : root_active_) {
      const Index col = likelihood_.active()[static_cast<size_t>(k)];
      w.pose_lower[k] = w.pose_upper[k] = y0[col];
      w.lower[q + k] = w.upper[q + k] = (y0[col] - model_->mean()[col]) * model_->w()[col];
    }
  // A reach keeps to the same box (a constant entry at its value).
  for (const auto& [col, k] : boxed_columns_) {
    w.reach_lower[col] = k < 0 ? y_fixed_[col] : w.pose_lower[k];
    w.reach_upper[col] = k < 0 ? y_fixed_[col] : w.pose_upper[k];
  }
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
  GoalEval ev;
  bool met = false;
  const auto start = Clock::now();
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
    ev = evaluate_goals(*this, w, false);
    if ((met = ev.hard <= options_.feasible_tol)) break;
  }
  w.kinematics_seconds += detail::since(start);
  std::swap(w.y_full, w.reach_saved);  // the met pose, if any, in reach_saved
  if (!met) return;  // out of the body's reach too: the learned answer stands
  best.y = w.reach_saved;
  best.error = ev.position_error;
  best.orientation_error = ev.orientation_error;
  for (Index k = 0; k < likelihood_.active_dim(); ++k) w.ya[k] = best.y[likelihood_.active()[static_cast<size_t>(k)]];
  best.objective = likelihood_.value(best.x, w.ya, w.likelihood) + ev.soft + latent_prior_value(w.prior, best.x);
  best.status = IkStatus::Reached;
}

bool IkSolver::better(const IkResult& a, const IkResult& b) const {
  const bool fa = a.status != IkStatus::Infeasible, fb = b.status != IkStatus::Infeasible;
  if (fa != fb) return fa;
  // Both unmet: the nearer, orientation goals counted as the hard rule does.
  if (!fa) return std::max(a.error / scale_, a.orientation_error) < std::max(b.error / scale_, b.orientation_error);
  return a.objective < b.objective;
}

IkResult IkSolver::solve_reduced(const std::vector<IkGoal>& goals, const VectorRef& x0, IkWorkspace& workspace) const {
  const Index q = likelihood_.latent_dim();
  Impl& w = *workspace.impl_;
  reset(w, *this, goals);
  double z[16];  // q is small (the model's latent dimension)
  if (q > 16) detail::fail("the reduced IK formulation supports latent dimensions up to 16");
  for (Index c = 0; c < q; ++c) z[c] = std::clamp(x0[c] * latent_scale_, w.lower[c], w.upper[c]);
  std::copy(z, z + q, w.best_z.begin());
  const nlopt_result code =
      run(make_slsqp(static_cast<unsigned>(q), reduced_objective, w, w.lower.data(), w.upper.data(), w.start_options), z, w);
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
  r.status = status_of(code, ev.hard > options_.feasible_tol, w.cut);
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
    w.z[static_cast<size_t>(c)] = std::clamp(x0[c] * latent_scale_, w.lower[c], w.upper[c]);
  for (Index k = 0; k < da; ++k) {
    const Index col = likelihood_.active()[static_cast<size_t>(k)];
    w.z[static_cast<size_t>(q + k)] =
        std::clamp((y0[col] - model_->mean()[col]) * model_->w()[col], w.lower[q + k], w.upper[q + k]);
  }
  w.best_z = w.z;

  unsigned hard = 0;
  for (const IkGoal& g : goals)
    hard += (g.has_position && g.weight <= 0 ? 3 : 0) + (g.has_orientation && g.orientation_weight <= 0 ? 3 : 0);
  nlopt_opt opt = make_slsqp(static_cast<unsigned>(n), objective, w, w.lower.data(), w.upper.data(), options_);
  if (hard > 0) {
    // Position rows in file units, orientation rows in (half-angle) radians.
    std::vector<double> tol;
    for (const IkGoal& g : goals) {
      if (g.has_position && g.weight <= 0) tol.insert(tol.end(), 3, options_.constraint_tol * scale_);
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
  detail::couple_full(*this, w, w.y_full);
  const GoalEval ev = evaluate_goals(*this, w, false);
  r.status = status_of(code, ev.hard > options_.feasible_tol, w.cut);
  r.error = ev.position_error;
  r.orientation_error = ev.orientation_error;
  r.x = Eigen::Map<const Vector>(w.z.data(), q) / latent_scale_;
  r.y = w.y_full;
  for (Index k = 0; k < da; ++k) w.ya[k] = w.y_full[likelihood_.active()[static_cast<size_t>(k)]];
  r.objective = likelihood_.value(r.x, w.ya, w.likelihood) + ev.soft + latent_prior_value(w.prior, r.x);
  r.iterations = w.evaluations;
  return r;
}

TrajectoryResult IkSolver::solve_trajectory(const MatrixRef& targets, const VectorRef& weights, const VectorRef& x0,
                                            const VectorRef& y0, IkWorkspace& ws, const MatrixRef& orientations,
                                            const VectorRef& orientation_weights) const {
  IkStream stream(*this, x0, y0, &ws);  // the same frames a stream gives
  return stream.steps(targets, weights, orientations, orientation_weights);
}

std::vector<TrajectoryResult> IkSolver::solve_trajectories(const std::vector<Matrix>& targets, const VectorRef& weights,
                                                           const VectorRef& x0, const VectorRef& y0,
                                                           unsigned threads, const std::vector<Matrix>& orientations,
                                                           const VectorRef& orientation_weights) const {
  if (!orientations.empty() && orientations.size() != targets.size())
    detail::fail("orientations must be empty or one matrix per trajectory (" + std::to_string(targets.size()) +
                 "); got " + std::to_string(orientations.size()));
  std::vector<TrajectoryResult> out(targets.size());
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  threads = std::min<unsigned>(threads, static_cast<unsigned>(std::max<size_t>(1, targets.size())));
  std::atomic<size_t> next{0};
  std::vector<std::exception_ptr> errors(threads);
  const Vector x0c = x0, y0c = y0, wc = weights, owc = orientation_weights;
  const Matrix none;
  auto work = [&](unsigned id) {
    try {
      IkWorkspace ws(*this);
      for (size_t i = next++; i < targets.size(); i = next++)
        out[i] = solve_trajectory(targets[i], wc, x0c, y0c, ws, orientations.empty() ? none : orientations[i], owc);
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

// --------------------------------------------------------------- stream ----

IkStream::IkStream(const IkSolver& solver) : IkStream(solver, solver.home_latent(), solver.predicted_pose(solver.home_latent())) {}

IkStream::IkStream(const IkSolver& solver, const VectorRef& x0, const VectorRef& y0)
    : IkStream(solver, x0, y0, nullptr) {}

IkStream::IkStream(const IkSolver& solver, const VectorRef& x0, const VectorRef& y0, IkWorkspace* ws)
    : solver_(&solver), own_(ws ? nullptr : std::make_unique<IkWorkspace>(solver)), ws_(ws ? ws : own_.get()) {
  reset(x0, y0);
}

void IkStream::reset(const VectorRef& x0, const VectorRef& y0) {
  const Index q = solver_->likelihood().latent_dim(), D = solver_->skeleton().feature_dim();
  if (x0.size() != q) detail::fail("x0 must have q = " + std::to_string(q) + " entries; got " + std::to_string(x0.size()));
  if (y0.size() != D) detail::fail("y0 must have D = " + std::to_string(D) + " entries; got " + std::to_string(y0.size()));
  detail::require_finite("x0", x0);
  detail::require_finite("y0", y0);
  x0_ = x0;
  y0_ = y0;
  reset();
}

void IkStream::reset() {
  x_ = x0_;
  y_ = y0_;
  recent_ = Matrix::Zero(std::max(solver_->dynamics_order(), 1), solver_->likelihood().latent_dim());
  frames_ = 0;
}

IkResult IkStream::step(const std::vector<IkGoal>& goals) {
  const int p = solver_->dynamics_order();
  prior_.weight = 0;
  if (p > 0 && frames_ >= p) solver_->dynamics_prior(recent_, prior_, scratch_);
  // After the first frame the previous answer also fixes a model's velocity columns.
  const bool couple = frames_ > 0 && solver_->options().velocity_from_previous;
  IkResult r = solver_->solve(goals, x_, y_, *ws_, prior_, couple ? &y_ : nullptr);
  for (Index i = recent_.rows() - 1; i > 0; --i) recent_.row(i) = recent_.row(i - 1);
  recent_.row(0) = r.x.transpose();
  x_ = r.x;  // temporal coherence: the next frame starts here
  y_ = r.y;
  ++frames_;
  return r;
}

TrajectoryResult IkStream::steps(const MatrixRef& targets, const VectorRef& weights, const MatrixRef& orientations,
                                 const VectorRef& orientation_weights) {
  const Index E = static_cast<Index>(solver_->effectors().size());
  check_path_goals(targets, weights, orientations, orientation_weights, E);
  const Index T = targets.rows(), q = solver_->likelihood().latent_dim(), D = solver_->skeleton().feature_dim();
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
  for (Index t = 0; t < T; ++t) {
    frame_goals(targets, t, weights, orientations, orientation_weights, goals);
    const IkResult r = step(goals);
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
  }
  return out;
}

}  // namespace gplvm_ik
