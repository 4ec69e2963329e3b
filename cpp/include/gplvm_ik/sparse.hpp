#pragma once
// Sparse scaled GPLVMs (method.md section 7): M inducing inputs Z replace
// the N x N kernel matrix K by Q = K_nm K_mm^-1 K_mn (noise-free kernel)
// plus a diagonal Lambda, so that one objective+gradient costs
// O(N M^2 + N M D) instead of O(N^3):
//
//   C = Q + Lambda,  Lambda = 1/beta I                      (DTC, VFE)
//                    Lambda = diag(K_nn - Q_nn) + 1/beta I  (FITC)
//   L = D/2 ln|C| + 1/2 sum_k w_k^2 Yc_k^T C^-1 Yc_k
//       [+ beta D/2 tr(K_nn - Q_nn)                          (VFE only)]
//       + 1/2 sum_i |x_i|^2 + ln(alpha beta gamma) - N sum_k ln w_k
//
// Each output dimension keeps its own scale: dimension k has covariance
// C / w_k^2 (and VFE's trace penalty, divided by its noise 1/(beta w_k^2),
// is the same beta/2 tr(K - Q) for every k). With Z = X every one of them
// equals the exact L_GP (sgplvm_objective); the VFE value is an upper bound
// on the exact negative log posterior (Titsias 2009).
//
// Everything goes through two M x M Cholesky factors: K_mm = L_m L_m^T and
// B = I + V Lambda^-1 V^T = L_B L_B^T with V = L_m^-1 K_mn.
#include <cstdint>
#include <string>

#include "gplvm_ik/scaled_gplvm.hpp"

namespace gplvm_ik {

// Derivatives of the sparse objective: those of L_GP plus dL/dZ [M, q].
struct SparseGradient {
  SgplvmGradient base;  // X [N, q], alpha, beta, gamma, w [D]
  Matrix Z;             // [M, q]
};

// How K_mm (which has no noise term) is kept factorable: first without
// jitter, accepted only when every pivot of its Cholesky factor squared is
// at least floor * alpha (a condition number below about 1 / floor); then
// with jitter initial * alpha, growing by factor, up to max * alpha; then
// NumericalError.
struct InducingJitterPolicy {
  double floor = 1e-10;
  double initial = 1e-10;
  double factor = 10.0;
  double max = 1e-3;
};

// The sparse objective for a fixed data set, holding every buffer (about
// 3 N M + 2 N D doubles for DTC and VFE, 4 N M + 3 N D for FITC, plus a few
// M x M): after construction no evaluation allocates. Not thread-safe; one
// per thread.
class SparseObjective {
 public:
  // Y[N, D] finite; M inducing inputs in q dimensions; approximation Dtc,
  // Vfe or Fitc.
  // general_path (for tests): DTC and VFE through the per-point path FITC
  // takes, instead of their own shorter one; the two agree to rounding.
  SparseObjective(const MatrixRef& Y, Index latent_dim, Index num_inducing, Approximation approximation,
                  InducingJitterPolicy jitter = {}, bool general_path = false);

  double value(const MatrixRef& X, const MatrixRef& Z, const KernelParams& params, const VectorRef& w);
  double value_and_gradient(const MatrixRef& X, const MatrixRef& Z, const KernelParams& params, const VectorRef& w,
                            SparseGradient& grad);
  // The value with exactly this K_mm jitter (no retries: NumericalError if it
  // does not factor; jitter < 0 means the policy, as value()).
  double value_at_jitter(const MatrixRef& X, const MatrixRef& Z, const KernelParams& params, const VectorRef& w,
                         double jitter);

  // After an evaluation: what prediction needs (method.md section 3 with the
  // inducing points as support), f(x) = mean + A^T k_m(x) and
  // sigma^2(x) = alpha + 1/beta - k_m(x)^T P k_m(x), with
  //   A = Sigma K_mn Lambda^-1 Yc [M, D],  P = K_mm^-1 - Sigma [M, M],
  //   Sigma = (K_mm + K_mn Lambda^-1 K_nm)^-1.
  void prediction_terms(Matrix& A, Matrix& P) const;

  // Replaces the data set by one of the same shape [N, D] (the buffers are
  // kept): for callers whose data are variables, as the hierarchical
  // GP-LVM's root, whose data are the parts' latent points.
  void set_data(const MatrixRef& Y);

  // After value_and_gradient: a = C^-1 Yc W [N, D], so the data term's
  // dL/dYc = a W (the hierarchical model's root reads it with W = I).
  const Matrix& solved_data() const { return av_; }

  double last_jitter() const { return jitter_used_; }
  Index num_points() const { return Yc_.rows(); }
  Index output_dim() const { return Yc_.cols(); }
  Index latent_dim() const { return latent_dim_; }
  Index num_inducing() const { return m_; }
  Approximation approximation() const { return approximation_; }
  const Vector& mean() const { return mean_; }

 private:
  void check_arguments(const MatrixRef& X, const MatrixRef& Z, const KernelParams& p, const VectorRef& w) const;
  double evaluate(const MatrixRef& X, const MatrixRef& Z, const KernelParams& p, const VectorRef& w,
                  double fixed_jitter, SparseGradient* grad);
  void factor_inducing(const KernelParams& p, double fixed_jitter);
  struct Terms {
    double trace_term = 0, dL_ds2 = 0, dL_dalpha_diag = 0;
  };
  double homoscedastic_terms(const MatrixRef& X, const KernelParams& p, const VectorRef& w, SparseGradient* grad,
                             Terms& t);
  double general_terms(const MatrixRef& X, const KernelParams& p, const VectorRef& w, SparseGradient* grad, Terms& t);
  void chain_rule(const MatrixRef& X, const MatrixRef& Z, const KernelParams& p, const Terms& t, SparseGradient& grad);
  double finish_value(double data_term, const MatrixRef& X, const KernelParams& p, const VectorRef& w);
  void factor_b();
  void invert_b();
  void sandwich(Matrix& S, Matrix& scratch) const;          // S <- L_m^-T S L_m^-1

  Index latent_dim_, m_;
  Approximation approximation_;
  InducingJitterPolicy jitter_policy_;
  Vector mean_, yc_norms2_;  // [D]: the column means, |Yc_k|^2
  Matrix Yc_, Ys_, av_;     // [N, D]: Y - mean; Lambda^-1/2 Yc W (general path); C^-1 Yc W
  // [M, N]: K_mn; V = L_m^-1 K_mn; V Lambda^-1/2, then dL/dK_mn; the
  // general path's scratch.
  Matrix Kmn_, V_, W_, U_;
  Matrix Emm_, Lm_, Linv_, LB_, Binv_, T_, S_;  // [M, M]
  Matrix c_, H_;            // [M, D]
  Vector lam_, qn_, gnn_;   // [N] each, the general path's Lambda, Q_nn and Gamma_nn
  Vector colsum_, rowsum_;  // [N], [max(M, N)]
  Vector w_last_;           // [D] the scales of the last evaluation
  Matrix gZbuf_;            // [M, q]
  Matrix part_rowsum_, part_px_;  // per loop thread: [M], [M q] partial sums
  double jitter_used_ = 0.0;
  bool have_terms_ = false;
  bool general_path_ = false;
};

struct SparseObjectiveResult {
  double value = 0;
  SparseGradient gradient;
  double jitter = 0;
};

// One-shot form for tests and research.
SparseObjectiveResult sparse_objective(const MatrixRef& Y, const MatrixRef& X, const MatrixRef& Z,
                                       const KernelParams& params, const VectorRef& w, Approximation approximation);

// Inducing inputs [M, q] chosen among latent points X[N, q] (M <= N):
// "kmeans": Lloyd's k-means (k-means++ seeding from seed, at most 50
// iterations), each centre then moved to its cluster's mean; "farthest": the
// point nearest the mean of X, then repeatedly the point farthest from
// those chosen (deterministic; covers the extremes of the latent cloud).
Matrix initial_inducing(const MatrixRef& X, Index num_inducing, const std::string& method, std::uint64_t seed = 0);

// Throws std::invalid_argument unless method is "kmeans" or "farthest".
void validate_inducing_init(const std::string& method);

}  // namespace gplvm_ik
