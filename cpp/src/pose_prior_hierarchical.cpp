// The hierarchical GP-LVM's pose prior (pose_prior.hpp): each part's L_IK
// on its own columns at its own latent point, without the part's unit
// prior, plus the root GP's L_IK of the leaf latent points at x_0.
#include <algorithm>
#include <cmath>

#include "detail/validate.hpp"
#include "gplvm_ik/hierarchical.hpp"
#include "gplvm_ik/pose_prior.hpp"

namespace gplvm_ik {

struct HierarchicalPrior::Ws final : PosePrior::Workspace {
  explicit Ws(const PoseLikelihood& root_likelihood) : root(root_likelihood) {}
  std::vector<PoseLikelihood::Workspace> parts;
  std::vector<double> s2;     // each part's sigma^2 at the last predict
  std::vector<Vector> ya, gx, gya;  // each part's varying entries, dL/dx_i, dL/dy_i
  PoseLikelihood::Workspace root;
  double root_s2 = 1.0;
  Vector leaf, gleaf, gx0;  // the root's varying leaf entries, their gradient, dL/dx_0
  Vector gz_scratch, gya_scratch;
};

HierarchicalPrior::HierarchicalPrior(const HierarchicalGplvm& model) : model_(&model), root_(model.root()) {
  const Index D = model.output_dim();
  const auto& parts = model.parts();
  for (const HierarchicalPart& p : parts) parts_.emplace_back(p.model);
  // The varying entries: every part's, in column order.
  std::vector<Index> owner_entry(static_cast<size_t>(D), -1);
  for (const HierarchicalPart& p : parts)
    for (const Index local : p.model.active_columns()) active_.push_back(p.columns[static_cast<size_t>(local)]);
  std::sort(active_.begin(), active_.end());
  for (size_t k = 0; k < active_.size(); ++k) owner_entry[static_cast<size_t>(active_[k])] = static_cast<Index>(k);
  fixed_pose_.resize(D);
  pose_mean_.resize(D);
  pose_scale_.resize(D);
  const Index q0 = model.root().latent_dim();
  Index Q = q0;
  gamma_.push_back(model.root().kernel().gamma);
  objective_scale_ = 1.0 / model.root().kernel().beta;
  for (const HierarchicalPart& p : parts) {
    const ScaledGplvm& m = p.model;
    for (size_t c = 0; c < p.columns.size(); ++c) {
      const Index col = p.columns[c];
      fixed_pose_[col] = pose_mean_[col] = m.mean()[static_cast<Index>(c)];
      pose_scale_[col] = m.w()[static_cast<Index>(c)];
    }
    std::vector<Index> entries;
    for (const Index local : m.active_columns())
      entries.push_back(owner_entry[static_cast<size_t>(p.columns[static_cast<size_t>(local)])]);
    entries_.push_back(std::move(entries));
    offset_.push_back(Q);
    Q += m.latent_dim();
    gamma_.push_back(m.kernel().gamma);
    // sigma^2 >= 1/beta for every GP: the smallest floor scales L.
    objective_scale_ = std::min(objective_scale_, 1.0 / m.kernel().beta);
  }
  latent_scales_.resize(Q);
  latent_scales_.head(q0).setConstant(std::sqrt(gamma_[0]));
  for (size_t i = 0; i < parts.size(); ++i)
    latent_scales_.segment(offset_[i], parts[i].model.latent_dim()).setConstant(std::sqrt(gamma_[i + 1]));
  training_poses_ = model.Y();
  training_latent_ = model.latent();
  // The training frames seed the restarts: each part's inducing points
  // (a sparse part) are not frames of the other parts'.
  candidate_latent_ = training_latent_;
  candidate_poses_ = training_poses_;
  home_ = Vector::Zero(Q);
  for (Index t : model.trial_starts()) home_ += training_latent_.row(t).transpose();
  home_ /= static_cast<double>(model.trial_starts().size());
}

std::unique_ptr<PosePrior::Workspace> HierarchicalPrior::workspace() const {
  auto ws = std::make_unique<Ws>(root_);
  for (const PoseLikelihood& p : parts_) {
    ws->parts.emplace_back(p);
    ws->ya.emplace_back(p.active_dim());
    ws->gya.emplace_back(p.active_dim());
    ws->gx.emplace_back(p.latent_dim());
  }
  ws->s2.assign(parts_.size(), 1.0);
  ws->leaf.resize(root_.active_dim());
  ws->gleaf.resize(root_.active_dim());
  ws->gx0.resize(root_.latent_dim());
  ws->f.resize(active_dim());
  ws->prec.resize(active_dim());
  ws->gz_scratch.resize(latent_dim());
  ws->gya_scratch.resize(active_dim());
  return ws;
}

void HierarchicalPrior::predict(const VectorRef& z, Workspace& workspace) const {
  Ws& ws = static_cast<Ws&>(workspace);
  for (size_t i = 0; i < parts_.size(); ++i) {
    const PoseLikelihood& p = parts_[i];
    const double s2 = p.predict(z.segment(offset_[i], p.latent_dim()), ws.parts[i]);
    ws.s2[i] = s2;
    const auto& entries = entries_[i];
    for (size_t a = 0; a < entries.size(); ++a) {
      ws.f[entries[a]] = ws.parts[i].f[static_cast<Index>(a)];
      ws.prec[entries[a]] = p.weights_squared()[static_cast<Index>(a)] / s2;
    }
  }
  ws.root_s2 = root_.predict(z.head(root_.latent_dim()), ws.root);
}

double HierarchicalPrior::evaluate(const VectorRef& z, const VectorRef& ya, Ws& ws, bool gradient,
                                   Eigen::Ref<Vector> gz, Eigen::Ref<Vector> gya) const {
  double value = 0;
  const Index q0 = root_.latent_dim();
  if (gradient) gz.setZero();
  for (size_t i = 0; i < parts_.size(); ++i) {
    const PoseLikelihood& p = parts_[i];
    const auto xi = z.segment(offset_[i], p.latent_dim());
    const auto& entries = entries_[i];
    for (size_t a = 0; a < entries.size(); ++a) ws.ya[i][static_cast<Index>(a)] = ya[entries[a]];
    // The part's L_IK less its unit prior 1/2 |x_i|^2: x_i's prior is the root's GP.
    value += p.finish(xi, ws.ya[i], ws.parts[i], ws.s2[i], ws.gx[i], ws.gya[i]) - 0.5 * xi.squaredNorm();
    if (gradient) {
      gz.segment(offset_[i], p.latent_dim()) = ws.gx[i] - xi;
      for (size_t a = 0; a < entries.size(); ++a) gya[entries[a]] = ws.gya[i][static_cast<Index>(a)];
    }
  }
  // The root's L_IK of the leaf latent points (its varying entries) at x_0.
  const auto& leaf_active = root_.active();
  for (size_t a = 0; a < leaf_active.size(); ++a) ws.leaf[static_cast<Index>(a)] = z[q0 + leaf_active[a]];
  value += root_.finish(z.head(q0), ws.leaf, ws.root, ws.root_s2, ws.gx0, ws.gleaf);
  if (gradient) {
    gz.head(q0) = ws.gx0;
    for (size_t a = 0; a < leaf_active.size(); ++a) gz[q0 + leaf_active[a]] += ws.gleaf[static_cast<Index>(a)];
  }
  return value;
}

double HierarchicalPrior::finish(const VectorRef& z, const VectorRef& ya, Workspace& workspace, Eigen::Ref<Vector> gz,
                                 Eigen::Ref<Vector> gya) const {
  return evaluate(z, ya, static_cast<Ws&>(workspace), true, gz, gya);
}

double HierarchicalPrior::finish_value(const VectorRef& z, const VectorRef& ya, Workspace& workspace) const {
  Ws& ws = static_cast<Ws&>(workspace);
  return evaluate(z, ya, ws, false, ws.gz_scratch, ws.gya_scratch);
}

double HierarchicalPrior::distance2(const VectorRef& a, const VectorRef& b) const {
  const Index q0 = root_.latent_dim();
  double d = gamma_[0] * (a.head(q0) - b.head(q0)).squaredNorm();
  for (size_t i = 0; i < parts_.size(); ++i) {
    const Index q = parts_[i].latent_dim();
    d = std::max(d, gamma_[i + 1] * (a.segment(offset_[i], q) - b.segment(offset_[i], q)).squaredNorm());
  }
  return d;
}

}  // namespace gplvm_ik
