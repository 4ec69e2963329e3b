// The sparse scaled-GPLVM objective (sparse.hpp) and its gradient.
//
// With Gamma = dL/dC = D/2 C^-1 - 1/2 a a^T (a = C^-1 Yc W, N x D) and the
// diagonal e that Q's own terms add (VFE: -D beta/2, FITC: -diag(Gamma),
// DTC: 0), Woodbury gives every N x N product in M x M terms:
//   dL/dK_mn = L_m^-T [D B^-1 V Lambda^-1 + 2 V diag(e)] - H a^T
//   dL/dK_mm = -L_m^-T [D/2 (I - B^-1) + V diag(e) V^T] L_m^-1 + 1/2 H H^T
// with H = K_mm^-1 K_mn a, and dL/dLambda_ii = Gamma_ii. The kernel, X and
// Z gradients then follow from K's elementwise derivatives.
#include <algorithm>
#include <cmath>
#include <sstream>

#include "detail/blas_threads.hpp"
#include "detail/lapack.hpp"
#include "detail/rbf.hpp"
#include "detail/validate.hpp"
#include "gplvm_ik/errors.hpp"
#include "gplvm_ik/sparse.hpp"

namespace gplvm_ik {

const char* to_string(Approximation a) {
  switch (a) {
    case Approximation::Exact: return "exact";
    case Approximation::Dtc: return "dtc";
    case Approximation::Vfe: return "vfe";
    case Approximation::Fitc: return "fitc";
  }
  return "?";
}

Approximation approximation_from_string(const std::string& name) {
  if (name == "exact" || name == "none") return Approximation::Exact;
  if (name == "dtc") return Approximation::Dtc;
  if (name == "vfe") return Approximation::Vfe;
  if (name == "fitc") return Approximation::Fitc;
  detail::fail("unknown approximation '" + name + "'; choose 'vfe', 'dtc' or 'fitc'");
}

namespace {

// Kmn(m, n) = alpha exp(-gamma/2 |z_m - x_n|^2), column by column.
void fill_cross(const MatrixRef& Z, const MatrixRef& X, double gamma, double alpha, Matrix& K) {
  const Index m = Z.rows(), n = X.rows(), q = Z.cols();
  for (Index j = 0; j < n; ++j) {
    double* col = K.col(j).data();
    for (Index i = 0; i < m; ++i) {
      double d2 = 0;
      for (Index a = 0; a < q; ++a) {
        const double d = Z(i, a) - X(j, a);
        d2 += d * d;
      }
      col[i] = -0.5 * gamma * d2;
    }
    for (Index i = 0; i < m; ++i) col[i] = alpha * detail::exp_nonpositive(col[i]);
  }
}

// For P = G .* K ([M, N], K = alpha exp(-gamma/2 |a_m - b_n|^2)): the sums
// sum P and sum P d^2, and dL/dB += -gamma (b_n colsum_n - P^T A),
// dL/dA += -gamma (a_m rowsum_m - P B) (scaled by `a_scale`).
struct PairSums {
  double p = 0, p_d2 = 0;
};

PairSums pair_gradient(const Matrix& G, const Matrix& K, const MatrixRef& A, const MatrixRef& B, double gamma,
                       Vector& rowsum, Vector& colsum, Matrix* gA, double a_scale, Matrix* gB) {
  const Index m = A.rows(), n = B.rows(), q = A.cols();
  PairSums s;
  rowsum.head(m).setZero();
  if (gA) gA->setZero();
  Matrix* gb = gB;
  for (Index j = 0; j < n; ++j) {
    const double* g = G.col(j).data();
    const double* k = K.col(j).data();
    double cs = 0;
    double pa[8] = {0, 0, 0, 0, 0, 0, 0, 0};  // sum_m P_mj a_m (q <= 8 on this path)
    for (Index i = 0; i < m; ++i) {
      const double p = g[i] * k[i];
      double d2 = 0;
      for (Index a = 0; a < q; ++a) {
        const double d = A(i, a) - B(j, a);
        d2 += d * d;
        if (a < 8) pa[a] += p * A(i, a);
      }
      s.p += p;
      s.p_d2 += p * d2;
      cs += p;
      rowsum[i] += p;
    }
    colsum[j] = cs;
    if (gb)
      for (Index a = 0; a < q; ++a) (*gb)(j, a) += -gamma * (B(j, a) * cs - pa[a]);
  }
  if (gA) {
    // -gamma (a_m rowsum_m - (P B)_m): P B by columns of P again.
    for (Index j = 0; j < n; ++j) {
      const double* g = G.col(j).data();
      const double* k = K.col(j).data();
      for (Index i = 0; i < m; ++i) {
        const double p = g[i] * k[i];
        for (Index a = 0; a < q; ++a) (*gA)(i, a) += gamma * p * B(j, a);
      }
    }
    for (Index i = 0; i < m; ++i)
      for (Index a = 0; a < q; ++a) (*gA)(i, a) -= gamma * A(i, a) * rowsum[i];
    *gA *= a_scale;
  }
  return s;
}

}  // namespace

SparseObjective::SparseObjective(const MatrixRef& Y, Index latent_dim, Index num_inducing,
                                 Approximation approximation, InducingJitterPolicy jitter)
    : latent_dim_(latent_dim), m_(num_inducing), approximation_(approximation), jitter_policy_(jitter) {
  if (latent_dim < 1) detail::fail("latent_dim must be >= 1; got " + std::to_string(latent_dim));
  if (latent_dim > 8) detail::fail("sparse models support latent_dim <= 8; got " + std::to_string(latent_dim));
  if (approximation == Approximation::Exact)
    detail::fail("SparseObjective needs an approximation ('vfe', 'dtc' or 'fitc'); the exact model is SgplvmObjective");
  if (Y.rows() < 1 || Y.cols() < 1) detail::fail("Y must be [N, D] with N >= 1 and D >= 1; got " + detail::shape_of(Y));
  detail::require_finite("Y", Y);
  if (num_inducing < 1 || num_inducing > Y.rows()) {
    std::ostringstream s;
    s << "the number of inducing points must be in [1, N = " << Y.rows() << "]; got " << num_inducing;
    detail::fail(s.str());
  }
  const Index n = Y.rows(), d = Y.cols(), m = m_;
  mean_ = Y.colwise().mean().transpose();
  Yc_ = Y.rowwise() - mean_.transpose();
  Ys_.resize(n, d);
  av_.resize(n, d);
  Kmn_.resize(m, n);
  V_.resize(m, n);
  W_.resize(m, n);
  Emm_.resize(m, m);
  Lm_.resize(m, m);
  LB_.resize(m, m);
  Binv_.resize(m, m);
  T_.resize(m, m);
  c_.resize(m, d);
  H_.resize(m, d);
  lam_.resize(n);
  qn_.resize(n);
  gnn_.resize(n);
  colsum_.resize(n);
  rowsum_.resize(std::max(m, n));
  gZbuf_.resize(m, latent_dim);
  w_last_.resize(d);
  if (approximation == Approximation::Fitc) U_.resize(m, n);
}

void SparseObjective::check_arguments(const MatrixRef& X, const MatrixRef& Z, const KernelParams& p,
                                      const VectorRef& w) const {
  if (X.rows() != num_points() || X.cols() != latent_dim_) {
    std::ostringstream s;
    s << "X must be [N, q] = [" << num_points() << ", " << latent_dim_ << "]; got " << detail::shape_of(X);
    detail::fail(s.str());
  }
  if (Z.rows() != m_ || Z.cols() != latent_dim_) {
    std::ostringstream s;
    s << "Z must be [M, q] = [" << m_ << ", " << latent_dim_ << "]; got " << detail::shape_of(Z);
    detail::fail(s.str());
  }
  detail::require_finite("X", X);
  detail::require_finite("Z", Z);
  validate_kernel_params(p);
  if (w.size() != output_dim()) {
    std::ostringstream s;
    s << "w must have D = " << output_dim() << " entries; got " << w.size();
    detail::fail(s.str());
  }
  for (Index k = 0; k < w.size(); ++k) detail::require_positive("w[" + std::to_string(k) + "]", w[k]);
}

void SparseObjective::factor_inducing(const KernelParams& p, double fixed_jitter) {
  const Index m = m_;
  const InducingJitterPolicy& jp = jitter_policy_;
  double jitter = fixed_jitter >= 0 ? fixed_jitter : 0.0;
  for (;;) {
    Lm_ = p.alpha * Emm_;
    Lm_.diagonal().array() += jitter;
    const detail::SmallProblemBlasThreads serial(m, detail::kSerialPotrfMax);
    const bool factored = detail::potrf_lower(Lm_) == 0;
    const bool conditioned = factored && Lm_.diagonal().array().square().minCoeff() >= 0.5 * jp.floor * p.alpha;
    if (factored && (conditioned || fixed_jitter >= 0)) break;
    if (fixed_jitter >= 0 || jitter >= jp.max * p.alpha * (1 - 1e-12)) {
      std::ostringstream s;
      s << "the inducing points' kernel matrix K_mm is singular even with diagonal jitter " << jitter
        << " (inducing points nearly coincide); use fewer inducing points or check Z";
      throw NumericalError(s.str());
    }
    jitter = jitter == 0.0 ? jp.initial * p.alpha : std::min(jitter * jp.factor, jp.max * p.alpha);
  }
  Lm_.triangularView<Eigen::StrictlyUpper>().setZero();
  jitter_used_ = jitter;
}

double SparseObjective::value(const MatrixRef& X, const MatrixRef& Z, const KernelParams& p, const VectorRef& w) {
  return evaluate(X, Z, p, w, -1.0, nullptr);
}

double SparseObjective::value_at_jitter(const MatrixRef& X, const MatrixRef& Z, const KernelParams& p,
                                        const VectorRef& w, double jitter) {
  return evaluate(X, Z, p, w, jitter, nullptr);
}

double SparseObjective::value_and_gradient(const MatrixRef& X, const MatrixRef& Z, const KernelParams& p,
                                           const VectorRef& w, SparseGradient& grad) {
  return evaluate(X, Z, p, w, -1.0, &grad);
}

double SparseObjective::evaluate(const MatrixRef& X, const MatrixRef& Z, const KernelParams& p, const VectorRef& w,
                                 double fixed_jitter, SparseGradient* grad) {
  check_arguments(X, Z, p, w);
  have_terms_ = false;
  const Index n = num_points(), d = output_dim(), m = m_, q = latent_dim_;
  const double dn = static_cast<double>(n), dd = static_cast<double>(d);
  const double s2 = 1.0 / p.beta;
  beta_ = p.beta;
  const detail::SmallProblemBlasThreads serial(std::max(m, n / 8), detail::kSerialMax);

  // Kernels: K_mn and K_mm (noise-free), then L_m.
  fill_cross(Z, X, p.gamma, p.alpha, Kmn_);
  fill_cross(Z, Z, p.gamma, 1.0, Emm_);
  factor_inducing(p, fixed_jitter);

  // V = L_m^-1 K_mn, Q_nn = |V_n|^2, Lambda.
  V_ = Kmn_;
  detail::trsm_lower('N', Lm_, V_);
  qn_ = V_.colwise().squaredNorm().transpose();
  if (approximation_ == Approximation::Fitc)
    lam_.array() = (p.alpha - qn_.array()).max(0.0) + s2;
  else
    lam_.setConstant(s2);

  // B = I + V Lambda^-1 V^T = L_B L_B^T (W_ holds V Lambda^-1/2).
  W_ = V_ * lam_.cwiseInverse().cwiseSqrt().asDiagonal();
  LB_.setIdentity();
  detail::syrk_lower(1.0, W_, 1.0, LB_);
  if (grad && approximation_ == Approximation::Vfe) {
    T_ = LB_;  // B, kept for the gradient
    T_.triangularView<Eigen::StrictlyUpper>() = T_.transpose();
  }
  if (detail::potrf_lower(LB_) != 0)
    throw NumericalError("the sparse model's M x M system I + V Lambda^-1 V^T does not factor (numbers overflow); "
                         "check beta and the data's scale");
  LB_.triangularView<Eigen::StrictlyUpper>().setZero();

  // Ys = Lambda^-1/2 Yc W, c = L_B^-1 V Lambda^-1/2 Ys.
  Ys_ = lam_.cwiseInverse().cwiseSqrt().asDiagonal() * Yc_ * w.asDiagonal();
  detail::gemm('N', 'N', 1.0, W_, Ys_, 0.0, c_);
  detail::trsm_lower('N', LB_, c_);

  const double log_det = lam_.array().log().sum() + 2.0 * LB_.diagonal().array().log().sum();
  double value = 0.5 * dd * log_det + 0.5 * (Ys_.squaredNorm() - c_.squaredNorm());
  double trace_term = 0;
  if (approximation_ == Approximation::Vfe) {
    trace_term = 0.5 * dd / s2 * (dn * p.alpha - qn_.sum());
    value += trace_term;
  }
  value += 0.5 * X.squaredNorm() + std::log(p.alpha) + std::log(p.beta) + std::log(p.gamma) -
           dn * w.array().log().sum();
  if (!std::isfinite(value)) throw NumericalError("the sparse objective is not finite (numbers overflow)");

  // c <- L_B^-T c = B^-1 V Lambda^-1 Yc W (what prediction and the gradient share).
  detail::trsm_lower('T', LB_, c_);
  have_terms_ = true;
  w_last_ = w;
  if (!grad) return value;

  // a = C^-1 Yc W = Lambda^-1/2 (Ys - (V Lambda^-1/2)^T c).
  av_ = Ys_;
  detail::gemm('T', 'N', -1.0, W_, c_, 1.0, av_);
  av_ = lam_.cwiseInverse().cwiseSqrt().asDiagonal() * av_;
  grad->base.w = ((Yc_.array() * av_.array()).colwise().sum().transpose() - dn * w.array().inverse()).matrix();

  // H = K_mm^-1 K_mn a = L_m^-T V a.
  detail::gemm('N', 'N', 1.0, V_, av_, 0.0, H_);
  detail::trsm_lower('T', Lm_, H_);

  // B^-1 (both triangles).
  Binv_ = LB_;
  detail::potri_lower(Binv_);
  Binv_.triangularView<Eigen::StrictlyUpper>() = Binv_.transpose();

  // W_ <- D B^-1 V Lambda^-1 + 2 V diag(e); T_ <- D/2 (I - B^-1) + V diag(e) V^T
  // (T_ holds B, both triangles, from above).
  double dL_ds2 = 0, dL_dalpha_diag = 0;
  if (approximation_ == Approximation::Fitc) {
    // Gamma_nn = D/2 (1 - u_n) / lambda_n - 1/2 |a_n|^2, u_n = W_n^T B^-1 W_n.
    detail::gemm('N', 'N', 1.0, Binv_, W_, 0.0, U_);
    gnn_.array() = 0.5 * dd * (1.0 - (U_.array() * W_.array()).colwise().sum().transpose()) / lam_.array() -
                   0.5 * av_.rowwise().squaredNorm().array();
    dL_ds2 = gnn_.sum();
    dL_dalpha_diag = gnn_.sum();
    W_ = U_ * (dd * lam_.cwiseInverse().cwiseSqrt()).asDiagonal();
    W_ -= V_ * (2.0 * gnn_).asDiagonal();
    U_ = V_ * (-gnn_).asDiagonal();
    T_ = 0.5 * dd * (Matrix::Identity(m, m) - Binv_);
    detail::gemm('N', 'T', 1.0, U_, V_, 1.0, T_);
  } else {
    detail::gemm('N', 'N', 1.0, Binv_, V_, 0.0, W_);
    const double tr_cinv = (dn - static_cast<double>(m) + Binv_.trace()) / s2;
    dL_ds2 = 0.5 * dd * tr_cinv - 0.5 * av_.squaredNorm();
    if (approximation_ == Approximation::Vfe) {
      W_ = (dd / s2) * (W_ - V_);            // e = -D / (2 sigma^2)
      T_ = 0.5 * dd * (2.0 * Matrix::Identity(m, m) - Binv_ - T_);  // V e V^T = -D/2 (B - I)
      dL_ds2 -= trace_term / s2;
      dL_dalpha_diag = 0.5 * dd * dn / s2;
    } else {
      W_ *= dd / s2;
      T_ = 0.5 * dd * (Matrix::Identity(m, m) - Binv_);
    }
  }
  // dL/dK_mn = L_m^-T W_ - H a^T.
  detail::trsm_lower('T', Lm_, W_);
  detail::gemm('N', 'T', -1.0, H_, av_, 1.0, W_);
  // dL/dK_mm = -L_m^-T T_ L_m^-1 + 1/2 H H^T (symmetric), into T_.
  detail::trsm_lower('T', Lm_, T_);
  Binv_ = T_.transpose();
  detail::trsm_lower('T', Lm_, Binv_);
  T_ = -0.5 * (Binv_ + Binv_.transpose());
  T_.noalias() += 0.5 * H_ * H_.transpose();

  // Chain rule through K_mn = alpha E_mn and K_mm = alpha E_mm.
  SgplvmGradient& g = grad->base;
  g.X.resize(n, q);
  g.X.setZero();
  grad->Z.resize(m, q);
  const PairSums s_mn = pair_gradient(W_, Kmn_, Z, X, p.gamma, rowsum_, colsum_, &grad->Z, 1.0, &g.X);
  const PairSums s_mm = pair_gradient(T_, Emm_, Z, Z, p.gamma, rowsum_, colsum_, &gZbuf_, 2.0 * p.alpha, nullptr);
  grad->Z += gZbuf_;
  g.X += X;
  g.alpha = s_mn.p / p.alpha + s_mm.p + dL_dalpha_diag + 1.0 / p.alpha;
  g.gamma = -0.5 * s_mn.p_d2 - 0.5 * p.alpha * s_mm.p_d2 + 1.0 / p.gamma;
  g.beta = -dL_ds2 / (p.beta * p.beta) + 1.0 / p.beta;
  return value;
}

void SparseObjective::prediction_terms(Matrix& A, Matrix& P) const {
  if (!have_terms_) detail::fail("prediction_terms needs an evaluation first");
  A = c_ * w_last_.cwiseInverse().asDiagonal();
  detail::trsm_lower('T', Lm_, A);  // Sigma K_mn Lambda^-1 Yc = L_m^-T B^-1 V Lambda^-1 Yc
  Matrix Binv = LB_;
  detail::potri_lower(Binv);
  Binv.triangularView<Eigen::StrictlyUpper>() = Binv.transpose();
  P = Matrix::Identity(m_, m_) - Binv;
  detail::trsm_lower('T', Lm_, P);
  Matrix Pt = P.transpose();
  detail::trsm_lower('T', Lm_, Pt);  // L_m^-T (I - B^-1) L_m^-1
  P = 0.5 * (Pt + Pt.transpose());
}

SparseObjectiveResult sparse_objective(const MatrixRef& Y, const MatrixRef& X, const MatrixRef& Z,
                                       const KernelParams& params, const VectorRef& w, Approximation approximation) {
  if (X.cols() < 1) detail::fail("X must be [N, q] with q >= 1; got " + detail::shape_of(X));
  SparseObjective objective(Y, X.cols(), Z.rows(), approximation);
  SparseObjectiveResult r;
  r.value = objective.value_and_gradient(X, Z, params, w, r.gradient);
  r.jitter = objective.last_jitter();
  return r;
}

}  // namespace gplvm_ik
