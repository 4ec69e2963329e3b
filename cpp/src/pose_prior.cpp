// The pose priors of the IK (pose_prior.hpp): one scaled GPLVM's L_IK and
// the weighted blend of several priors (the hierarchical model's:
// pose_prior_hierarchical.cpp).
#include "gplvm_ik/pose_prior.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "detail/validate.hpp"

namespace gplvm_ik {

double PosePrior::value_and_gradient(const VectorRef& z, const VectorRef& ya, Workspace& ws, Eigen::Ref<Vector> gz,
                                     Eigen::Ref<Vector> gya) const {
  if (z.size() != latent_dim() || ya.size() != active_dim() || gz.size() != latent_dim() || gya.size() != active_dim())
    detail::fail("the pose prior needs z[" + std::to_string(latent_dim()) + "] and y[" + std::to_string(active_dim()) +
                 "]");
  predict(z, ws);
  return finish(z, ya, ws, gz, gya);
}

double PosePrior::value(const VectorRef& z, const VectorRef& ya, Workspace& ws) const {
  if (z.size() != latent_dim() || ya.size() != active_dim())
    detail::fail("the pose prior needs z[" + std::to_string(latent_dim()) + "] and y[" + std::to_string(active_dim()) +
                 "]");
  predict(z, ws);
  return finish_value(z, ya, ws);
}

// ---------------------------------------------------------------- flat

struct FlatPrior::Ws final : PosePrior::Workspace {
  explicit Ws(const PoseLikelihood& l) : like(l) {
    f.resize(l.active_dim());
    prec.resize(l.active_dim());
  }
  PoseLikelihood::Workspace like;
  double s2 = 1.0;
};

FlatPrior::FlatPrior(const ScaledGplvm& model)
    : model_(&model), likelihood_(model), gamma_(model.kernel().gamma) {
  active_ = model.active_columns();
  fixed_pose_ = model.mean();
  pose_mean_ = model.mean();
  pose_scale_ = model.w();
  // z = x in steps of the kernel's length scale; sigma^2 >= 1/beta, so
  // scaling L by 1/beta keeps its curvature near 1.
  latent_scales_ = Vector::Constant(model.latent_dim(), std::sqrt(gamma_));
  objective_scale_ = 1.0 / model.kernel().beta;
  training_poses_ = model.Y();
  training_latent_ = model.X();
  // A sparse model's seeds are its inducing points and their predicted
  // poses, so that a frame's cost does not grow with N.
  if (model.is_sparse()) {
    candidate_latent_ = model.inducing();
    candidate_poses_ = model.predict(candidate_latent_).mean;
  } else {
    candidate_latent_ = model.X();
    candidate_poses_ = model.Y();
  }
  home_ = Vector::Zero(model.latent_dim());
  for (Index t : model.trial_starts()) home_ += model.X().row(t).transpose();
  home_ /= static_cast<double>(model.trial_starts().size());
}

std::unique_ptr<PosePrior::Workspace> FlatPrior::workspace() const { return std::make_unique<Ws>(likelihood_); }

void FlatPrior::predict(const VectorRef& z, Workspace& workspace) const {
  Ws& ws = static_cast<Ws&>(workspace);
  ws.s2 = likelihood_.predict(z, ws.like);
  ws.f = ws.like.f;
  ws.prec = likelihood_.weights_squared() / ws.s2;
}

double FlatPrior::finish(const VectorRef& z, const VectorRef& ya, Workspace& workspace, Eigen::Ref<Vector> gz,
                         Eigen::Ref<Vector> gya) const {
  Ws& ws = static_cast<Ws&>(workspace);
  return likelihood_.finish(z, ya, ws.like, ws.s2, gz, gya);
}

double FlatPrior::finish_value(const VectorRef& z, const VectorRef& ya, Workspace& workspace) const {
  Ws& ws = static_cast<Ws&>(workspace);
  ws.like.d = ya - ws.like.f;
  const double s = ws.like.d.dot(likelihood_.weights_squared().cwiseProduct(ws.like.d));
  return s / (2 * ws.s2) + 0.5 * static_cast<double>(active_dim()) * std::log(ws.s2) + 0.5 * z.squaredNorm();
}

double FlatPrior::distance2(const VectorRef& a, const VectorRef& b) const { return gamma_ * (a - b).squaredNorm(); }

// ---------------------------------------------------------------- blend

struct BlendPrior::Ws final : PosePrior::Workspace {
  std::vector<std::unique_ptr<PosePrior::Workspace>> parts;
  Vector gya;  // [Da] one prior's dL/dy
};

BlendPrior::BlendPrior(std::vector<std::shared_ptr<const PosePrior>> priors, std::vector<double> weights) {
  if (priors.empty()) detail::fail("a blend needs at least one model");
  if (weights.size() != priors.size()) {
    std::ostringstream s;
    s << "a blend needs one weight per model: " << priors.size() << " models, " << weights.size() << " weights";
    detail::fail(s.str());
  }
  double total = 0;
  for (size_t j = 0; j < weights.size(); ++j) {
    if (!priors[j]) detail::fail("a blend's model " + std::to_string(j) + " is missing");
    if (!(std::isfinite(weights[j]) && weights[j] >= 0))
      detail::fail("blend weights must be finite and >= 0; weight " + std::to_string(j) + " is " +
                   std::to_string(weights[j]));
    total += weights[j];
  }
  if (!(total > 0)) detail::fail("blend weights must not all be 0");
  const PosePrior& first = *priors[0];
  for (size_t j = 1; j < priors.size(); ++j) {
    const PosePrior& p = *priors[j];
    if (p.output_dim() != first.output_dim()) {
      std::ostringstream s;
      s << "the blended models describe different poses: model 0 has D = " << first.output_dim() << " entries, model "
        << j << " has " << p.output_dim();
      detail::fail(s.str());
    }
    if (p.active() != first.active())
      detail::fail("the blended models vary in different pose columns (model 0 and model " + std::to_string(j) +
                   "): blend models trained on the same joints of the same rig");
  }
  for (size_t j = 0; j < priors.size(); ++j) {
    const double s = weights[j] / total;
    if (s == 0) continue;
    kept_.push_back(static_cast<Index>(j));
    priors_.push_back(priors[j]);
    weights_.push_back(s);
  }
  const size_t M = priors_.size();
  const Index D = first.output_dim();
  active_ = first.active();
  Index Q = 0, rows = 0, C = 0;
  for (const auto& p : priors_) {
    offset_.push_back(Q);
    Q += p->latent_dim();
    rows = std::max(rows, p->training_latent().rows());
    C += p->candidate_latent().rows();
  }
  // The weighted means (exactly the one prior's where one has all the weight).
  fixed_pose_ = Vector::Zero(D);
  pose_mean_ = Vector::Zero(D);
  pose_scale_ = Vector::Zero(D);
  objective_scale_ = 0;
  latent_scales_.resize(Q);
  home_.resize(Q);
  Index N = 0;
  for (size_t j = 0; j < M; ++j) {
    const PosePrior& p = *priors_[j];
    const double s = weights_[j];
    fixed_pose_ += s * p.fixed_pose();
    pose_mean_ += s * p.pose_mean();
    pose_scale_ += s * p.pose_scale();
    objective_scale_ += s * p.objective_scale();
    latent_scales_.segment(offset_[j], p.latent_dim()) = p.latent_scales();
    home_.segment(offset_[j], p.latent_dim()) = p.home();
    N += p.training_poses().rows();
  }
  // The training poses of every weighted prior bound the search; each
  // latent block ranges over its own prior's cloud (rows past a prior's
  // own repeat its first, which adds nothing to a column's range).
  training_poses_.resize(N, D);
  training_latent_.resize(rows, Q);
  for (size_t j = 0, at = 0; j < M; ++j) {
    const PosePrior& p = *priors_[j];
    training_poses_.middleRows(static_cast<Index>(at), p.training_poses().rows()) = p.training_poses();
    at += static_cast<size_t>(p.training_poses().rows());
    const Matrix& L = p.training_latent();
    for (Index r = 0; r < rows; ++r)
      training_latent_.block(r, offset_[j], 1, p.latent_dim()) = L.row(r < L.rows() ? r : 0);
  }
  // Seeds: each prior's own, with every other prior's latent vector of the
  // seed pose's nearest among that prior's seeds (in its whitened metric).
  candidate_latent_.resize(C, Q);
  candidate_poses_.resize(C, D);
  Index row = 0;
  for (size_t j = 0; j < M; ++j) {
    const PosePrior& p = *priors_[j];
    for (Index c = 0; c < p.candidate_latent().rows(); ++c, ++row) {
      candidate_poses_.row(row) = p.candidate_poses().row(c);
      for (size_t k = 0; k < M; ++k) {
        const PosePrior& o = *priors_[k];
        if (k == j) {
          candidate_latent_.block(row, offset_[k], 1, o.latent_dim()) = p.candidate_latent().row(c);
          continue;
        }
        Index nearest = 0;
        double best = std::numeric_limits<double>::infinity();
        for (Index i = 0; i < o.candidate_poses().rows(); ++i) {
          double d = 0;
          for (const Index col : active_) {
            const double e = (o.candidate_poses()(i, col) - p.candidate_poses()(c, col)) * o.pose_scale()[col];
            d += e * e;
          }
          if (d < best) {
            best = d;
            nearest = i;
          }
        }
        candidate_latent_.block(row, offset_[k], 1, o.latent_dim()) = o.candidate_latent().row(nearest);
      }
    }
  }
}

std::unique_ptr<PosePrior::Workspace> BlendPrior::workspace() const {
  auto ws = std::make_unique<Ws>();
  for (const auto& p : priors_) ws->parts.push_back(p->workspace());
  ws->f.resize(active_dim());
  ws->prec.resize(active_dim());
  ws->gya.resize(active_dim());
  return ws;
}

void BlendPrior::predict(const VectorRef& z, Workspace& workspace) const {
  Ws& ws = static_cast<Ws&>(workspace);
  const size_t M = priors_.size();
  for (size_t j = 0; j < M; ++j)
    priors_[j]->predict(z.segment(offset_[j], priors_[j]->latent_dim()), *ws.parts[j]);
  if (M == 1) {  // the one prior, exactly
    ws.f = ws.parts[0]->f;
    ws.prec = ws.parts[0]->prec;
    return;
  }
  // sum_j s_j c_j (y - m_j)^2 = c (y - m)^2 + (a constant in y).
  ws.prec.setZero();
  ws.f.setZero();
  for (size_t j = 0; j < M; ++j) {
    ws.prec += weights_[j] * ws.parts[j]->prec;
    ws.f += weights_[j] * ws.parts[j]->prec.cwiseProduct(ws.parts[j]->f);
  }
  ws.f = ws.f.cwiseQuotient(ws.prec);
}

double BlendPrior::finish(const VectorRef& z, const VectorRef& ya, Workspace& workspace, Eigen::Ref<Vector> gz,
                          Eigen::Ref<Vector> gya) const {
  Ws& ws = static_cast<Ws&>(workspace);
  double value = 0;
  gya.setZero();
  for (size_t j = 0; j < priors_.size(); ++j) {
    const Index q = priors_[j]->latent_dim();
    auto g = gz.segment(offset_[j], q);
    value += weights_[j] * priors_[j]->finish(z.segment(offset_[j], q), ya, *ws.parts[j], g, ws.gya);
    g *= weights_[j];
    gya += weights_[j] * ws.gya;
  }
  return value;
}

double BlendPrior::finish_value(const VectorRef& z, const VectorRef& ya, Workspace& workspace) const {
  Ws& ws = static_cast<Ws&>(workspace);
  double value = 0;
  for (size_t j = 0; j < priors_.size(); ++j)
    value += weights_[j] *
             priors_[j]->finish_value(z.segment(offset_[j], priors_[j]->latent_dim()), ya, *ws.parts[j]);
  return value;
}

double BlendPrior::distance2(const VectorRef& a, const VectorRef& b) const {
  double d = 0;
  for (size_t j = 0; j < priors_.size(); ++j) {
    const Index q = priors_[j]->latent_dim();
    d = std::max(d, priors_[j]->distance2(a.segment(offset_[j], q), b.segment(offset_[j], q)));
  }
  return d;
}

}  // namespace gplvm_ik
