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
#include "detail/parallel.hpp"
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
  detail::fail("approximation must be one of 'exact', 'vfe', 'dtc', 'fitc'; got '" + name + "'");
}

Approximation sparse_approximation_from_string(const std::string& name) {
  if (name == "dtc") return Approximation::Dtc;
  if (name == "vfe") return Approximation::Vfe;
  if (name == "fitc") return Approximation::Fitc;
  detail::fail("approximation must be one of 'vfe', 'dtc', 'fitc'; got '" + name + "'");
}

namespace {

// Kmn(m, n) = alpha exp(-gamma/2 |z_m - x_n|^2), column by column (each a
// vectorised kernel column of the inducing points).
void fill_cross(const MatrixRef& Z, const MatrixRef& X, double gamma, double alpha, Matrix& K) {
  const Index n = X.rows(), q = Z.cols();
  detail::parallel_parts(n, detail::loop_threads(static_cast<double>(n) * static_cast<double>(Z.rows()) * 8.0),
                         [&](int, Index begin, Index end) {
                           double x[8];
                           for (Index j = begin; j < end; ++j) {
                             for (Index a = 0; a < q; ++a) x[a] = X(j, a);
                             detail::rbf_column(Z, x, gamma, alpha, K.col(j).data());
                           }
                         });
}

}  // namespace

SparseObjective::SparseObjective(const MatrixRef& Y, Index latent_dim, Index num_inducing,
                                 Approximation approximation, InducingJitterPolicy jitter, bool general_path)
    : latent_dim_(latent_dim),
      m_(num_inducing),
      approximation_(approximation),
      jitter_policy_(jitter),
      general_path_(general_path) {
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
  yc_norms2_ = Yc_.colwise().squaredNorm().transpose();
  av_.resize(n, d);
  Kmn_.resize(m, n);
  W_.resize(m, n);
  Emm_.resize(m, m);
  Lm_.resize(m, m);
  Linv_.resize(m, m);
  LB_.resize(m, m);
  Binv_.resize(m, m);
  T_.resize(m, m);
  c_.resize(m, d);
  H_.resize(m, d);
  colsum_.resize(n);
  rowsum_.resize(std::max(m, n));
  part_rowsum_.resize(m, detail::kMaxLoopThreads);
  part_px_.resize(m * latent_dim, detail::kMaxLoopThreads);
  gZbuf_.resize(m, latent_dim);
  w_last_.resize(d);
  S_.resize(m, m);
  V_.resize(m, n);
  if (approximation == Approximation::Fitc || general_path) {  // the per-point path's buffers
    U_.resize(m, n);
    Ys_.resize(n, d);
    lam_.resize(n);
    qn_.resize(n);
    gnn_.resize(n);
  }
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
    if (conditioned) break;
    if (fixed_jitter >= 0 || jitter >= jp.max * p.alpha * (1 - 1e-12)) {
      std::ostringstream s;
      s << "the inducing points' kernel matrix K_mm is singular even with diagonal jitter " << jitter
        << " (inducing points nearly coincide); use fewer inducing points or check Z";
      throw NumericalError(s.str());
    }
    jitter = jitter == 0.0 ? jp.initial * p.alpha : std::min(jitter * jp.factor, jp.max * p.alpha);
  }
  Lm_.triangularView<Eigen::StrictlyUpper>().setZero();
  Linv_ = Lm_;
  detail::trtri_lower(Linv_);
  Linv_.triangularView<Eigen::StrictlyUpper>().setZero();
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
  const Index n = num_points(), m = m_;
  const detail::SmallProblemBlasThreads serial(std::max(m, n / 8), detail::kSerialMax);

  // Kernels: K_mn and K_mm (noise-free), then L_m.
  fill_cross(Z, X, p.gamma, p.alpha, Kmn_);
  fill_cross(Z, Z, p.gamma, 1.0, Emm_);
  factor_inducing(p, fixed_jitter);

  Terms t;
  const bool homoscedastic = approximation_ != Approximation::Fitc && !general_path_;
  const double value = homoscedastic ? homoscedastic_terms(X, p, w, grad, t) : general_terms(X, p, w, grad, t);
  if (grad) chain_rule(X, Z, p, t, *grad);
  return value;
}

// The shared end of both paths' values: the priors, and a finite check.
double SparseObjective::finish_value(double data_term, const MatrixRef& X, const KernelParams& p,
                                     const VectorRef& w) {
  const double value = data_term + 0.5 * X.squaredNorm() + std::log(p.alpha) + std::log(p.beta) +
                       std::log(p.gamma) - static_cast<double>(num_points()) * w.array().log().sum();
  if (!std::isfinite(value)) throw NumericalError("the sparse objective is not finite (numbers overflow)");
  return value;
}

void SparseObjective::factor_b() {
  if (detail::potrf_lower(LB_) != 0)
    throw NumericalError("the sparse model's M x M system I + V Lambda^-1 V^T does not factor (numbers overflow); "
                         "check beta and the data's scale");
  LB_.triangularView<Eigen::StrictlyUpper>().setZero();
}

void SparseObjective::invert_b() {
  Binv_ = LB_;
  detail::potri_lower(Binv_);
  Binv_.triangularView<Eigen::StrictlyUpper>() = Binv_.transpose();
}

// S <- L_m^-T S L_m^-1 for a symmetric S, in place (scratch: an M x M buffer).
void SparseObjective::sandwich(Matrix& S, Matrix& scratch) const {
  detail::trsm_lower('T', Lm_, S);  // L_m^-T S
  scratch = S.transpose();
  detail::trsm_lower('T', Lm_, scratch);  // L_m^-T (L_m^-T S)^T = (L_m^-T S L_m^-1)^T
  S = 0.5 * (scratch + scratch.transpose());
}

// DTC and VFE (Lambda = sigma^2 I): no per-point terms, so the O(N M^2)
// work is one triangular solve (V), one syrk (B) and one gemm (dL/dK_mn).
// (B from an explicit K_mn K_nm would save the solve but squares K_mm's
// condition number: gradients lose about four digits.)
double SparseObjective::homoscedastic_terms(const MatrixRef& X, const KernelParams& p, const VectorRef& w,
                                            SparseGradient* grad, Terms& t) {
  const Index n = num_points(), m = m_;
  const double dn = static_cast<double>(n), dd = static_cast<double>(output_dim()), s2 = 1.0 / p.beta;
  // V V^T (in T_), tr Q = its trace, B = I + V V^T / sigma^2.
  V_ = Kmn_;
  detail::trmm_lower(Linv_, V_);
  detail::syrk_lower(1.0, V_, 0.0, T_);
  T_.triangularView<Eigen::StrictlyUpper>() = T_.transpose();
  const double trace_q = T_.trace();
  T_ = Matrix::Identity(m, m) + T_ / s2;  // B, kept for VFE's gradient
  LB_ = T_;
  factor_b();
  // c = L_B^-1 L_m^-1 K_mn Yc W / sigma^2 (W applied to the M x D product).
  detail::gemm('N', 'N', 1.0, Kmn_, Yc_, 0.0, c_);
  c_ = c_ * (w / s2).asDiagonal();
  detail::trsm_lower('N', Lm_, c_);
  detail::trsm_lower('N', LB_, c_);
  double data = 0.5 * dd * (dn * std::log(s2) + 2.0 * LB_.diagonal().array().log().sum()) +
                0.5 * (yc_norms2_.dot(w.cwiseAbs2()) / s2 - c_.squaredNorm());
  t.trace_term = approximation_ == Approximation::Vfe ? 0.5 * dd / s2 * (dn * p.alpha - trace_q) : 0.0;
  const double value = finish_value(data + t.trace_term, X, p, w);
  detail::trsm_lower('T', LB_, c_);  // B^-1 V Lambda^-1 Yc W, as the general path leaves it
  have_terms_ = true;
  w_last_ = w;
  if (!grad) return value;

  // a = C^-1 Yc W = (Yc W - K_nm L_m^-T c) / sigma^2.
  H_ = c_;
  detail::trsm_lower('T', Lm_, H_);
  av_ = Yc_ * (w / s2).asDiagonal();
  detail::gemm('T', 'N', -1.0 / s2, Kmn_, H_, 1.0, av_);
  grad->base.w = ((Yc_.array() * av_.array()).colwise().sum().transpose() - dn * w.array().inverse()).matrix();
  // H = K_mm^-1 K_mn a.
  detail::gemm('N', 'N', 1.0, Kmn_, av_, 0.0, H_);
  detail::trsm_lower('N', Lm_, H_);
  detail::trsm_lower('T', Lm_, H_);
  invert_b();
  // dL/dK_mn = D/sigma^2 L_m^-T (B^-1 [- I for VFE]) V - H a^T (through V,
  // not K_mn: an explicit L_m^-T B^-1 L_m^-1 times K_mn cancels badly when
  // K_mm is ill-conditioned).
  const bool vfe = approximation_ == Approximation::Vfe;
  S_ = Binv_;
  if (vfe) S_.diagonal().array() -= 1.0;
  detail::trsm_lower('T', Lm_, S_);
  detail::gemm('N', 'N', dd / s2, S_, V_, 0.0, W_);
  detail::gemm('N', 'T', -1.0, H_, av_, 1.0, W_);
  // dL/dK_mm (before the sandwich): D/2 (I - B^-1) [- D/2 (B - I) for VFE].
  if (vfe)
    T_ = 0.5 * dd * (2.0 * Matrix::Identity(m, m) - Binv_ - T_);
  else
    T_ = 0.5 * dd * (Matrix::Identity(m, m) - Binv_);
  t.dL_ds2 = 0.5 * dd * (dn - static_cast<double>(m) + Binv_.trace()) / s2 - 0.5 * av_.squaredNorm();
  if (vfe) {
    t.dL_ds2 -= t.trace_term / s2;
    t.dL_dalpha_diag = 0.5 * dd * dn / s2;
  }
  return value;
}

void SparseObjective::set_data(const MatrixRef& Y) {
  if (Y.rows() != Yc_.rows() || Y.cols() != Yc_.cols()) {
    std::ostringstream s;
    s << "set_data needs Y of the objective's shape [N, D] = [" << Yc_.rows() << ", " << Yc_.cols() << "]; got "
      << detail::shape_of(Y);
    detail::fail(s.str());
  }
  detail::require_finite("Y", Y);
  mean_ = Y.colwise().mean().transpose();
  Yc_ = Y.rowwise() - mean_.transpose();
  yc_norms2_ = Yc_.colwise().squaredNorm().transpose();
  have_terms_ = false;
}

// Any Lambda (FITC's per-point one; DTC and VFE too with general_path).
double SparseObjective::general_terms(const MatrixRef& X, const KernelParams& p, const VectorRef& w,
                                      SparseGradient* grad, Terms& t) {
  const Index n = num_points(), m = m_;
  const double dn = static_cast<double>(n), dd = static_cast<double>(output_dim()), s2 = 1.0 / p.beta;
  // V = L_m^-1 K_mn, Q_nn = |V_n|^2, Lambda.
  V_ = Kmn_;
  detail::trmm_lower(Linv_, V_);
  qn_ = V_.colwise().squaredNorm().transpose();
  if (approximation_ == Approximation::Fitc)
    lam_.array() = (p.alpha - qn_.array()).max(0.0) + s2;
  else
    lam_.setConstant(s2);

  // B = I + V Lambda^-1 V^T = L_B L_B^T (W_ holds V Lambda^-1/2).
  W_ = V_ * lam_.cwiseInverse().cwiseSqrt().asDiagonal();
  LB_.setIdentity();
  detail::syrk_lower(1.0, W_, 1.0, LB_);
  T_ = LB_;  // B, kept for VFE's gradient
  T_.triangularView<Eigen::StrictlyUpper>() = T_.transpose();
  factor_b();

  // Ys = Lambda^-1/2 Yc W, c = L_B^-1 V Lambda^-1/2 Ys.
  Ys_ = lam_.cwiseInverse().cwiseSqrt().asDiagonal() * Yc_ * w.asDiagonal();
  detail::gemm('N', 'N', 1.0, W_, Ys_, 0.0, c_);
  detail::trsm_lower('N', LB_, c_);
  const double log_det = lam_.array().log().sum() + 2.0 * LB_.diagonal().array().log().sum();
  const double data = 0.5 * dd * log_det + 0.5 * (Ys_.squaredNorm() - c_.squaredNorm());
  t.trace_term = approximation_ == Approximation::Vfe ? 0.5 * dd / s2 * (dn * p.alpha - qn_.sum()) : 0.0;
  const double value = finish_value(data + t.trace_term, X, p, w);
  detail::trsm_lower('T', LB_, c_);  // B^-1 V Lambda^-1 Yc W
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
  invert_b();

  // W_ <- D B^-1 V Lambda^-1 + 2 V diag(e); T_ <- D/2 (I - B^-1) + V diag(e) V^T.
  if (approximation_ == Approximation::Fitc) {
    // Gamma_nn = D/2 (1 - u_n) / lambda_n - 1/2 |a_n|^2, u_n = W_n^T B^-1 W_n.
    detail::gemm('N', 'N', 1.0, Binv_, W_, 0.0, U_);
    gnn_.array() = 0.5 * dd * (1.0 - (U_.array() * W_.array()).colwise().sum().transpose()) / lam_.array() -
                   0.5 * av_.rowwise().squaredNorm().array();
    t.dL_ds2 = gnn_.sum();
    t.dL_dalpha_diag = gnn_.sum();
    W_ = U_ * (dd * lam_.cwiseInverse().cwiseSqrt()).asDiagonal();
    W_ -= V_ * (2.0 * gnn_).asDiagonal();
    U_ = V_ * (-gnn_).asDiagonal();
    T_ = 0.5 * dd * (Matrix::Identity(m, m) - Binv_);
    detail::gemm('N', 'T', 1.0, U_, V_, 1.0, T_);
  } else {
    detail::gemm('N', 'N', 1.0, Binv_, V_, 0.0, W_);
    t.dL_ds2 = 0.5 * dd * (dn - static_cast<double>(m) + Binv_.trace()) / s2 - 0.5 * av_.squaredNorm();
    if (approximation_ == Approximation::Vfe) {
      W_ = (dd / s2) * (W_ - V_);                                    // e = -D / (2 sigma^2)
      T_ = 0.5 * dd * (2.0 * Matrix::Identity(m, m) - Binv_ - T_);  // V e V^T = -D/2 (B - I)
      t.dL_ds2 -= t.trace_term / s2;
      t.dL_dalpha_diag = 0.5 * dd * dn / s2;
    } else {
      W_ *= dd / s2;
      T_ = 0.5 * dd * (Matrix::Identity(m, m) - Binv_);
    }
  }
  // dL/dK_mn = L_m^-T W_ - H a^T.
  detail::trmm_lower(Linv_, W_, 'T');  // L_m^-T W_
  detail::gemm('N', 'T', -1.0, H_, av_, 1.0, W_);
  return value;
}

// From dL/dK_mn (W_) and the inner part of dL/dK_mm (T_): every gradient.
void SparseObjective::chain_rule(const MatrixRef& X, const MatrixRef& Z, const KernelParams& p, const Terms& t,
                                 SparseGradient& grad) {
  // dL/dK_mm = -L_m^-T T_ L_m^-1 + 1/2 H H^T (symmetric), into T_.
  sandwich(T_, Binv_);
  T_ = -T_;
  T_.noalias() += 0.5 * H_ * H_.transpose();

  // K_mn = alpha E_mn: P = dL/dK_mn .* K_mn, and the sums and products the
  // kernel, X and Z gradients need (sum P d^2 = sum_m rs_m |z_m|^2 +
  // sum_n cs_n |x_n|^2 - 2 sum Z .* (P X)).
  SgplvmGradient& g = grad.base;
  const double gamma = p.gamma;
  const Index q = X.cols(), n = X.rows();
  g.X.resize(n, q);  // no-ops after the first call
  grad.Z.resize(m_, q);
  // One pass over P = dL/dK_mn .* K_mn (in W_), split over the cores: per
  // part its row sums and P X, the column sums and P^T Z directly.
  const int threads = detail::loop_threads(static_cast<double>(n) * static_cast<double>(m_) * (2.0 + static_cast<double>(q)));
  detail::parallel_parts(n, threads, [&](int part, Index begin, Index end) {
    double* rs = part_rowsum_.col(part).data();
    double* px = part_px_.col(part).data();  // [M, q] column-major
    std::fill(rs, rs + m_, 0.0);
    std::fill(px, px + m_ * q, 0.0);
    for (Index j = begin; j < end; ++j) {
      double* pc = W_.col(j).data();
      const double* kc = Kmn_.col(j).data();
      double cs = 0;
      for (Index i = 0; i < m_; ++i) {
        pc[i] *= kc[i];
        cs += pc[i];
        rs[i] += pc[i];
      }
      colsum_[j] = cs;
      for (Index a = 0; a < q; ++a) {
        const double xa = X(j, a);
        const double* za = Z.col(a).data();
        double* pxa = px + a * m_;
        double pz = 0;
        for (Index i = 0; i < m_; ++i) {
          pxa[i] += pc[i] * xa;
          pz += pc[i] * za[i];
        }
        g.X(j, a) = pz;
      }
    }
  });
  rowsum_.head(m_) = part_rowsum_.leftCols(threads).rowwise().sum();
  gZbuf_ = Eigen::Map<const Matrix>(part_px_.col(0).data(), m_, q);
  for (int k = 1; k < threads; ++k) gZbuf_ += Eigen::Map<const Matrix>(part_px_.col(k).data(), m_, q);
  const double p_mn = rowsum_.head(m_).sum();
  double p_d2_mn = 0;
  p_d2_mn = rowsum_.head(m_).dot(Z.rowwise().squaredNorm()) + colsum_.dot(X.rowwise().squaredNorm()) -
            2.0 * (Z.array() * gZbuf_.array()).sum();
  g.X = gamma * (g.X - colsum_.asDiagonal() * X) + X;  // + the prior's x
  grad.Z = gamma * (gZbuf_ - rowsum_.head(m_).asDiagonal() * Z);
  // K_mm = alpha E_mm (both arguments are inducing points: twice one side).
  T_.array() *= Emm_.array();
  rowsum_.head(m_) = T_.rowwise().sum();
  gZbuf_.noalias() = T_ * Z;
  const double p_mm = rowsum_.head(m_).sum();
  const double p_d2_mm = 2.0 * rowsum_.head(m_).dot(Z.rowwise().squaredNorm()) - 2.0 * (Z.array() * gZbuf_.array()).sum();
  grad.Z += 2.0 * gamma * p.alpha * (gZbuf_ - rowsum_.head(m_).asDiagonal() * Z);

  g.alpha = p_mn / p.alpha + p_mm + t.dL_dalpha_diag + 1.0 / p.alpha;
  g.gamma = -0.5 * p_d2_mn - 0.5 * p.alpha * p_d2_mm + 1.0 / p.gamma;
  g.beta = -t.dL_ds2 / (p.beta * p.beta) + 1.0 / p.beta;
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
