#pragma once
// The pose likelihood L_IK of docs method.md section 3: how likely a pose y
// is at a latent point x under a trained scaled GPLVM.
#include <memory>
#include <vector>

#include "gplvm_ik/scaled_gplvm.hpp"

namespace gplvm_ik {

namespace detail {
class PackedSymmetric;
}

// L_IK(x, y) = |W (y - f(x))|^2 / (2 sigma^2(x)) + D/2 ln sigma^2(x) + 1/2 |x|^2
// over the model's varying columns (method.md section 3), with its gradient.
class PoseLikelihood {
 public:
  explicit PoseLikelihood(const ScaledGplvm& model);

  struct Workspace {
    explicit Workspace(const PoseLikelihood& p);
    // k and v have N entries rounded up to a multiple of 4, zero past N
    // (the padded form the K^-1 k product reads and writes).
    Vector k, v, f, d, r;  // [N+], [N+], [Da], [Da], [Da]
    Matrix kx, moments;    // [N, q + 1] = [k, k . X_1, ..., k . X_q], [Da, q + 1] = A^T kx
  };

  // x[q], ya[Da] (the varying pose entries); gradients into gx[q], gya[Da].
  double value_and_gradient(const VectorRef& x, const VectorRef& ya, Workspace& ws, Eigen::Ref<Vector> gx,
                            Eigen::Ref<Vector> gya) const;
  double value(const VectorRef& x, const VectorRef& ya, Workspace& ws) const;

  // Predictive mean of the varying entries and variance at x.
  double predict(const VectorRef& x, Workspace& ws) const;  // fills ws.f, returns sigma^2

  // L_IK and its gradient after predict(x, ws) returned s2 (no second N^2 pass).
  double finish(const VectorRef& x, const VectorRef& ya, Workspace& ws, double s2, Eigen::Ref<Vector> gx,
                Eigen::Ref<Vector> gya) const;
  const Vector& weights_squared() const { return w2_; }

  Index latent_dim() const { return X_.cols(); }
  Index active_dim() const { return static_cast<Index>(active_.size()); }
  const std::vector<Index>& active() const { return active_; }
  const ScaledGplvm& model() const { return *model_; }

 private:
  double core(const VectorRef& x, const VectorRef& ya, Workspace& ws, bool gradient, Eigen::Ref<Vector> gx,
              Eigen::Ref<Vector> gya) const;
  const ScaledGplvm* model_;
  std::vector<Index> active_;
  std::shared_ptr<const detail::PackedSymmetric> kinv_;  // K^-1, lower-triangle tiles
  Matrix X_, A_;     // [S, q] support points (X, or a sparse model's Z), [S, Da]
  Vector mean_, w2_; // [Da]
  double alpha_, gamma_, kxx_;
};

}  // namespace gplvm_ik
