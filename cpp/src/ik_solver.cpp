// The IK solver's construction from a model and a skeleton (its options
// checked, its bounds, reach, velocity rule and restart candidates made by
// the files named after them), its statuses' and modes' names, and its
// small queries: the home pose, predictions, the dynamics prior.
//
// The rest of the IK, by concern: ik_search.cpp (a frame's starts and best
// answer), ik_reduced.cpp and ik_joint.cpp (the two formulations),
// ik_nlopt.cpp (the SLSQP glue and the status mapping), ik_projection.cpp
// (the reduced formulation's pose projection), ik_goals.cpp (goals: built,
// checked, evaluated), ik_bounds.cpp, ik_reach.cpp, ik_velocity.cpp, and
// ik_streams.cpp (paths, streams and many avatars).
#include <algorithm>
#include <cmath>
#include <sstream>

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

void check_options(const IkOptions& o) {
  if (o.max_evaluations < 1) detail::fail("max_evaluations must be >= 1");
  if (o.restart_evaluations < 1) detail::fail("restart_evaluations must be >= 1");
  if (o.screen_evaluations < 0) detail::fail("screen_evaluations must be >= 0");
  if (!(std::isfinite(o.root_margin) && o.root_margin >= 0)) detail::fail("root_margin must be finite and >= 0");
  if (!(std::isfinite(o.root_pad) && o.root_pad >= 0)) detail::fail("root_pad must be finite and >= 0");
  if (!(std::isfinite(o.limit_margin) && o.limit_margin >= 0)) detail::fail("limit_margin must be finite and >= 0");
  if (!(std::isfinite(o.reach_margin) && o.reach_margin >= 0)) detail::fail("reach_margin must be finite and >= 0");
  if (o.restarts < 0) detail::fail("restarts must be >= 0");
  if (!(std::isfinite(o.dynamics_weight) && o.dynamics_weight >= 0))
    detail::fail("dynamics_weight must be finite and >= 0");
}

}  // namespace

IkSolver::IkSolver(const ScaledGplvm& model, const Skeleton& skeleton, std::vector<std::string> effectors,
                   IkOptions options)
    : IkSolver(std::make_shared<const FlatPrior>(model), skeleton, std::move(effectors), options) {}

IkSolver::IkSolver(std::shared_ptr<const PosePrior> prior, const Skeleton& skeleton,
                   std::vector<std::string> effectors, IkOptions options)
    : prior_(std::move(prior)), skeleton_(&skeleton), options_(options) {
  if (!prior_) detail::fail("IK needs a pose prior (a model)");
  model_ = prior_->flat();
  if (prior_->output_dim() != skeleton.feature_dim()) {
    std::ostringstream s;
    s << "the model's poses have D = " << prior_->output_dim() << " entries but the skeleton's layout has "
      << skeleton.feature_dim() << ": they do not describe the same features";
    detail::fail(s.str());
  }
  if (prior_->latent_dim() > detail::kMaxReducedLatent)
    detail::fail("IK supports latent vectors of up to " + std::to_string(detail::kMaxReducedLatent) +
                 " entries; the model's has " + std::to_string(prior_->latent_dim()));
  if (effectors.empty()) detail::fail("IK needs at least one effector");
  for (const std::string& name : effectors) {
    effectors_.push_back(skeleton.effector_index(name));
    const Effector& e = skeleton.effectors()[static_cast<size_t>(effectors_.back())];
    scale_ = std::max(scale_, detail::chain_length(skeleton, e.joint) + e.offset.norm());
  }
  check_options(options_);
  y_fixed_ = prior_->fixed_pose();
  make_bounds();  // ik_bounds.cpp
  make_reach();   // ik_reach.cpp
  if (model_ && model_->dynamics().enabled())
    dynamics_ = std::make_shared<const DynamicsPredictor>(model_->X(), model_->sequences(), model_->dynamics());
  make_velocity_coupling();   // ik_velocity.cpp
  make_restart_candidates();  // ik_search.cpp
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
  if (recent.cols() != prior_->latent_dim()) detail::fail("recent latent points must be [p, q]");
  detail::require_finite("recent latent points", recent);
  p.mean.resize(prior_->latent_dim());  // no-ops once sized
  p.variance = dynamics_->predict(recent, p.mean, scratch);
  p.weight = dynamics_->weight() * options_.dynamics_weight;
}

Vector IkSolver::home_latent() const { return prior_->home(); }

Vector IkSolver::predicted_pose(const VectorRef& x) const {
  if (x.size() != prior_->latent_dim())
    detail::fail("x must have q = " + std::to_string(prior_->latent_dim()) + " entries; got " +
                 std::to_string(x.size()));
  detail::require_finite("x", x);
  const auto ws = prior_->workspace();
  prior_->predict(x, *ws);
  Vector y = y_fixed_;
  for (Index k = 0; k < prior_->active_dim(); ++k) y[prior_->active()[static_cast<size_t>(k)]] = ws->f[k];
  return y;
}

}  // namespace gplvm_ik
