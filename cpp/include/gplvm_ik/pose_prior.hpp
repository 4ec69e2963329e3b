#pragma once
// The pose prior the IK minimises (docs method.md sections 3 and 4), over a
// latent vector z and the pose's varying entries y:
//
//   L(z, y) = 1/2 sum_k c_k(z) (y_k - m_k(z))^2 + r(z),
//
// quadratic in y for a fixed z, with a centre m(z) and a precision c(z) > 0
// per varying entry. Three priors have that form:
//  - FlatPrior, one scaled GPLVM: z = x, m = f(x), c = w^2 / sigma^2(x),
//    r = D_a/2 ln sigma^2(x) + 1/2 |x|^2 (L_IK itself);
//  - HierarchicalPrior, a hierarchical GP-LVM (hierarchical.hpp): z = [x_0,
//    x_1, ..., x_P], each part's columns from its own GP at x_i, and the
//    leaf latents [x_1 ... x_P] scored by the root GP at x_0;
//  - BlendPrior, a weighted sum sum_j s_j L_j(z_j, y) of priors over one
//    pose (style interpolation, Grochow et al. 2004 section 5): z = [z_1,
//    ..., z_M], c = sum_j s_j c_j, m = sum_j s_j c_j m_j / c.
// The IK (ik.hpp) needs only this: m and c give the reduced formulation's
// projection of the pose onto the goals, the gradients the search over z.
#include <memory>
#include <string>
#include <vector>

#include "gplvm_ik/pose_likelihood.hpp"
#include "gplvm_ik/scaled_gplvm.hpp"

namespace gplvm_ik {

class HierarchicalGplvm;

class PosePrior {
 public:
  // Per-evaluation buffers (one per thread): the centre and the precision
  // at the last predict(), and each prior's own scratch.
  struct Workspace {
    virtual ~Workspace() = default;
    Vector f, prec;  // [Da] m(z), c(z)
  };

  virtual ~PosePrior() = default;
  virtual std::unique_ptr<Workspace> workspace() const = 0;
  // m(z) and c(z) into ws.f and ws.prec.
  virtual void predict(const VectorRef& z, Workspace& ws) const = 0;
  // L(z, ya) with its gradients gz[Q], gya[Da], after predict(z, ws).
  virtual double finish(const VectorRef& z, const VectorRef& ya, Workspace& ws, Eigen::Ref<Vector> gz,
                        Eigen::Ref<Vector> gya) const = 0;
  // L(z, ya) alone, after predict(z, ws).
  virtual double finish_value(const VectorRef& z, const VectorRef& ya, Workspace& ws) const = 0;
  // The squared distance of two latent vectors in kernel lengths: the
  // largest over the prior's GPs of gamma |dx|^2 on that GP's inputs.
  virtual double distance2(const VectorRef& a, const VectorRef& b) const = 0;

  double value_and_gradient(const VectorRef& z, const VectorRef& ya, Workspace& ws, Eigen::Ref<Vector> gz,
                            Eigen::Ref<Vector> gya) const;
  double value(const VectorRef& z, const VectorRef& ya, Workspace& ws) const;

  Index latent_dim() const { return latent_scales_.size(); }
  Index output_dim() const { return fixed_pose_.size(); }
  Index active_dim() const { return static_cast<Index>(active_.size()); }
  // The pose's varying columns (sorted): the entries y the prior scores.
  const std::vector<Index>& active() const { return active_; }
  // [D] every column at its training mean: the constant columns' values.
  const Vector& fixed_pose() const { return fixed_pose_; }
  // [D] the whitening of the joint formulation, u_k = (y_k - mean_k) w_k.
  const Vector& pose_mean() const { return pose_mean_; }
  const Vector& pose_scale() const { return pose_scale_; }
  // [Q] z's steps in kernel lengths: sqrt(gamma) of the GP each entry is an input of.
  const Vector& latent_scales() const { return latent_scales_; }
  // About the curvature's inverse (1/beta): scales L for SLSQP.
  double objective_scale() const { return objective_scale_; }
  // The training poses [N, D] and their latent vectors [N, Q]: the search's bounds.
  const Matrix& training_poses() const { return training_poses_; }
  const Matrix& training_latent() const { return training_latent_; }
  // The restart seeds: latent vectors [C, Q] and their poses [C, D].
  const Matrix& candidate_latent() const { return candidate_latent_; }
  const Matrix& candidate_poses() const { return candidate_poses_; }
  // The start of a path: the mean latent vector of the trials' first frames.
  const Vector& home() const { return home_; }
  // The flat model when this is a FlatPrior (its dynamics and back
  // constraints give the IK more starts), else null.
  virtual const ScaledGplvm* flat() const { return nullptr; }

 protected:
  std::vector<Index> active_;
  Vector fixed_pose_, pose_mean_, pose_scale_, latent_scales_, home_;
  double objective_scale_ = 1.0;
  Matrix training_poses_, training_latent_, candidate_latent_, candidate_poses_;
};

// L_IK of one scaled GPLVM (PoseLikelihood) as a PosePrior. Holds a pointer
// to the model: it must outlive the prior.
class FlatPrior final : public PosePrior {
 public:
  explicit FlatPrior(const ScaledGplvm& model);
  std::unique_ptr<Workspace> workspace() const override;
  void predict(const VectorRef& z, Workspace& ws) const override;
  double finish(const VectorRef& z, const VectorRef& ya, Workspace& ws, Eigen::Ref<Vector> gz,
                Eigen::Ref<Vector> gya) const override;
  double finish_value(const VectorRef& z, const VectorRef& ya, Workspace& ws) const override;
  double distance2(const VectorRef& a, const VectorRef& b) const override;
  const ScaledGplvm* flat() const override { return model_; }
  const PoseLikelihood& likelihood() const { return likelihood_; }

 private:
  struct Ws;
  const ScaledGplvm* model_;
  PoseLikelihood likelihood_;
  double gamma_;
};

// A hierarchical GP-LVM's joint density of the pose and its latent vector
// z = [x_0, x_1, ..., x_P]:
//   L = sum_i [ |W_i (y_i - f_i(x_i))|^2 / (2 s_i^2) + D_i/2 ln s_i^2 ]
//       + |x_leaf - f_0(x_0)|^2 / (2 s_0^2) + Q_leaf/2 ln s_0^2 + 1/2 |x_0|^2,
// part i's GP on its columns y_i, the root's on the leaf latents x_leaf =
// [x_1 ... x_P] (the parts' unit priors replaced by the root's GP, as in
// training). Holds a pointer to the model.
class HierarchicalPrior final : public PosePrior {
 public:
  explicit HierarchicalPrior(const HierarchicalGplvm& model);
  std::unique_ptr<Workspace> workspace() const override;
  void predict(const VectorRef& z, Workspace& ws) const override;
  double finish(const VectorRef& z, const VectorRef& ya, Workspace& ws, Eigen::Ref<Vector> gz,
                Eigen::Ref<Vector> gya) const override;
  double finish_value(const VectorRef& z, const VectorRef& ya, Workspace& ws) const override;
  double distance2(const VectorRef& a, const VectorRef& b) const override;

 private:
  struct Ws;
  double evaluate(const VectorRef& z, const VectorRef& ya, Ws& ws, bool gradient, Eigen::Ref<Vector> gz,
                  Eigen::Ref<Vector> gya) const;
  const HierarchicalGplvm* model_;
  std::vector<PoseLikelihood> parts_;
  PoseLikelihood root_;
  std::vector<Index> offset_;                // each part's first entry in z (the root's at 0)
  std::vector<std::vector<Index>> entries_;  // each part's varying entries, as indices into active()
  std::vector<double> gamma_;                // the root's, then each part's
};

// sum_j s_j L_j(z_j, y) over priors of one rig (the same pose columns, the
// same varying ones), with weights s_j >= 0 normalised to sum to 1. A prior
// of weight 0 is left out altogether (its latent vector is not part of z):
// with one weight 1 the blend is that prior, exactly. Restart seeds are the
// weighted priors' own, each with the others' latent vectors of their
// training pose nearest it (whitened). Holds the priors.
class BlendPrior final : public PosePrior {
 public:
  BlendPrior(std::vector<std::shared_ptr<const PosePrior>> priors, std::vector<double> weights);
  std::unique_ptr<Workspace> workspace() const override;
  void predict(const VectorRef& z, Workspace& ws) const override;
  double finish(const VectorRef& z, const VectorRef& ya, Workspace& ws, Eigen::Ref<Vector> gz,
                Eigen::Ref<Vector> gya) const override;
  double finish_value(const VectorRef& z, const VectorRef& ya, Workspace& ws) const override;
  double distance2(const VectorRef& a, const VectorRef& b) const override;

  // The priors of nonzero weight, their normalised weights, and where each
  // one's latent vector starts in z.
  const std::vector<std::shared_ptr<const PosePrior>>& priors() const { return priors_; }
  const std::vector<double>& weights() const { return weights_; }
  const std::vector<Index>& offsets() const { return offset_; }
  // Which of the priors given to the constructor each kept one was.
  const std::vector<Index>& kept() const { return kept_; }

 private:
  struct Ws;
  std::vector<std::shared_ptr<const PosePrior>> priors_;
  std::vector<double> weights_;
  std::vector<Index> offset_, kept_;
};

}  // namespace gplvm_ik
