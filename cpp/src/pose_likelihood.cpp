#include "gplvm_ik/pose_likelihood.hpp"

#include <cmath>

#include "detail/cross_product.hpp"
#include "detail/packed_symmetric.hpp"
#include "detail/rbf.hpp"
#include "detail/validate.hpp"

namespace gplvm_ik {

PoseLikelihood::PoseLikelihood(const ScaledGplvm& model)
    : model_(&model), active_(model.active_columns()), X_(model.support_points()) {
  const Index n = X_.rows(), da = static_cast<Index>(active_.size());  // n: support points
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

}  // namespace gplvm_ik
