#pragma once
// The scaled GPLVM of docs method.md sections 2 and 3: the negative log
// posterior L_GP with its analytic gradient (the functional core), and the
// trained model with Gaussian-process prediction.
//
// Shapes (see GLOSSARY.md): Y[N, D] poses, one frame per row; X[N, q] latent
// points; w[D] per-dimension scales; mean[D] the column mean of Y.
#include <string>
#include <vector>

#include "gplvm_ik/dynamics.hpp"
#include "gplvm_ik/kernel.hpp"
#include "gplvm_ik/topology.hpp"
#include "gplvm_ik/types.hpp"

namespace gplvm_ik {

// Which likelihood a model uses: the exact GP, or a sparse approximation
// through inducing points (sparse.hpp).
enum class Approximation { Exact, Dtc, Vfe, Fitc };
const char* to_string(Approximation a);  // "exact" | "dtc" | "vfe" | "fitc"
Approximation approximation_from_string(const std::string& name);  // any of to_string's names
// The sparse ones only ("vfe" | "dtc" | "fitc"): the names a model with
// inducing points, or a fit's FitOptions::approximation, accepts.
Approximation sparse_approximation_from_string(const std::string& name);

// Derivatives of L_GP with respect to the raw parameters (not their logs).
struct SgplvmGradient {
  Matrix X;          // [N, q]
  double alpha = 0;  // dL/dalpha
  double beta = 0;   // dL/dbeta
  double gamma = 0;  // dL/dgamma
  Vector w;          // [D]
};

// How a kernel matrix that fails its Cholesky factorisation is retried: the
// diagonal gets jitter = initial * (alpha + 1/beta), growing by factor each
// time, until it exceeds max * (alpha + 1/beta); then NumericalError.
struct JitterPolicy {
  double initial = 1e-10;
  double factor = 10.0;
  double max = 1e-4;
};

// L_GP (method.md section 2, the "Objective") for a fixed data set, with
// all scratch buffers held here: after construction, value() and
// value_and_gradient() allocate nothing. Not thread-safe; use one per thread.
class SgplvmObjective {
 public:
  // Y[N, D]: finite, N >= 1, D >= 1. latent_dim q >= 1.
  SgplvmObjective(const MatrixRef& Y, Index latent_dim, JitterPolicy jitter = {});

  // Replaces the data set, reusing the buffers when the shape [N, D] is
  // unchanged (for callers that evaluate many data sets of one shape).
  void set_data(const MatrixRef& Y);

  // L_GP only: one Cholesky factorisation and one solve (about N^3/3 flops).
  double value(const MatrixRef& X, const KernelParams& params, const VectorRef& w);

  // L_GP and every gradient (about N^3 + 3 N^2 D flops). grad is resized on
  // first use and reused afterwards.
  double value_and_gradient(const MatrixRef& X, const KernelParams& params, const VectorRef& w,
                            SgplvmGradient& grad);

  // L_GP with exactly this diagonal jitter (no retries; NumericalError if K
  // does not factor; jitter < 0 means the retry policy, as value()). Afterwards cholesky_factor() and solved_data() hold
  // L (lower triangle) and A = K^-1 Yc.
  double value_at_jitter(const MatrixRef& X, const KernelParams& params, const VectorRef& w, double jitter);
  const Matrix& cholesky_factor() const { return K_; }
  // After value_and_gradient, solved_data() holds A W = K^-1 Yc W instead,
  // so dL/dYc = A W^2 = solved_data() W (the hierarchical model's root,
  // whose data are variables, reads it with W = I).
  const Matrix& solved_data() const { return A_; }

  // Diagonal jitter the last evaluation needed (0 when the plain K factored).
  double last_jitter() const { return jitter_used_; }

  Index num_points() const { return Yc_.rows(); }
  Index output_dim() const { return Yc_.cols(); }
  Index latent_dim() const { return latent_dim_; }
  const Vector& mean() const { return mean_; }
  const Matrix& centered_data() const { return Yc_; }

 private:
  void check_arguments(const MatrixRef& X, const KernelParams& params, const VectorRef& w) const;
  // fixed_jitter >= 0: use exactly that jitter; < 0: the retry policy.
  double factorize(const MatrixRef& X, const KernelParams& params, const VectorRef& w, double fixed_jitter);
  double assemble(const MatrixRef& X, const KernelParams& params, const VectorRef& w, double log_det) const;

  Index latent_dim_;
  JitterPolicy jitter_policy_;
  Vector mean_;  // [D]
  Matrix Yc_;    // [N, D]
  Matrix E_;     // [N, N] lower triangle: exp(-gamma/2 |x_i - x_j|^2)
  Matrix K_;     // [N, N] lower triangle: K, then its factor L, then K^-1, then G
  Matrix A_;     // [N, D] K^-1 Yc, then A W
  Vector yc_dot_a_;             // [D] Yc_k^T A_k
  Vector col_m_, col_d2_;  // [N] per-column scratch
  double jitter_used_ = 0.0;
};

struct ObjectiveResult {
  double value = 0;
  SgplvmGradient gradient;
  double jitter = 0;  // diagonal jitter that was needed (0 normally)
};

// One-shot form of SgplvmObjective for tests and research.
ObjectiveResult sgplvm_objective(const MatrixRef& Y, const MatrixRef& X, const KernelParams& params,
                                 const VectorRef& w);

// Columns of Y that vary: a column whose range is at most 1e-12 (1 + max |Y_k|)
// is constant. A constant column carries no information; its GP would drive
// w_k to infinity (L_GP has no minimum), so models leave it out of L_GP and
// predict it exactly (A_k = 0, f_k = mean_k).
std::vector<Index> varying_columns(const MatrixRef& Y);

// Gaussian-process prediction (method.md section 3) at M latent points.
struct Prediction {
  Matrix mean;      // [M, D] f(x) = mu + A^T k(x)
  Vector variance;  // [M]    sigma^2(x) = kxx - k(x)^T K^-1 k(x), kxx = alpha + 1/beta
};

// A trained scaled GPLVM: its parameters plus the precomputed Cholesky factor
// of K, A = K^-1 Yc and K^-1, which prediction and IK reuse.
class ScaledGplvm {
 public:
  // Validates every argument (shapes, finiteness, positivity) and factorises K
  // with the given diagonal jitter (no retries: the jitter a fit settled on).
  // Constant columns of Y (see varying_columns) are left out of L_GP; their
  // w entries are kept but unused.
  ScaledGplvm(const MatrixRef& Y, const MatrixRef& X, const KernelParams& kernel, const VectorRef& w,
              double jitter = 0.0);

  // A sparse model (sparse.hpp): inducing inputs Z[M, q] and an
  // approximation (Dtc, Vfe or Fitc); jitter is K_mm's. Prediction then
  // goes through the M inducing points only: O(M D + M^2) per point.
  ScaledGplvm(const MatrixRef& Y, const MatrixRef& X, const KernelParams& kernel, const VectorRef& w, double jitter,
              const MatrixRef& Z, Approximation approximation);

  // Trial boundaries: the first frame of each trial in Y (default {0}).
  // IK starts a trajectory at the mean latent point of these ("home").
  const std::vector<Index>& trial_starts() const { return trial_starts_; }
  void set_trial_starts(std::vector<Index> starts);  // sorted, unique, in [0, N), starting with 0

  // The training data's sequences (frame ranges, one per source trial;
  // default one covering all frames). Setting them sets the trial starts.
  const std::vector<Sequence>& sequences() const { return sequences_; }
  void set_sequences(std::vector<Sequence> sequences);  // validate_sequences, starting at frame 0

  // Learned latent dynamics (GPDM) and back constraints, when the model has
  // them (see dynamics.hpp). Setting dynamics checks that every sequence is
  // long enough for its order; back constraints need A [N, q], weights [D].
  const DynamicsSpec& dynamics() const { return dynamics_; }
  void set_dynamics(const DynamicsSpec& spec);
  const BackConstraints& back_constraints() const { return back_constraints_; }
  void set_back_constraints(BackConstraints bc);
  // The learned pose-to-latent map g(Y) [M, q] for poses Y[M, D]; needs back
  // constraints.
  Matrix back_project(const MatrixRef& Y) const;
  // The topology prior the model was trained with (topology.hpp): a record
  // of how it was fitted; prediction and IK do not use it.
  const TopologySpec& topology() const { return topology_; }
  void set_topology(const TopologySpec& spec);  // validate_topology; kind None clears k and lambda
  // What the model was trained on, as the Python package describes it: a
  // JSON document of the skeleton's joint names, parents and channels, the
  // modelled joints, the pose layout, the frame rate and the length unit
  // (docs/guides/formats.md). Empty when unknown (a model fitted from bare
  // poses, or read from a file written before the model file carried it).
  // A record kept with the model, saved and checksummed with it; prediction
  // and IK do not read it. Setting it checks that it is UTF-8 text.
  const std::string& rig_json() const { return rig_json_; }
  void set_rig_json(std::string description);

  Index num_points() const { return Y_.rows(); }
  Index output_dim() const { return Y_.cols(); }
  Index latent_dim() const { return X_.cols(); }

  // Sparse models: the approximation and the inducing inputs Z[M, q]
  // (Exact and an empty Z for dense models).
  Approximation approximation() const { return approximation_; }
  bool is_sparse() const { return approximation_ != Approximation::Exact; }
  const Matrix& inducing() const { return Z_; }
  // The latent points prediction is built on: X (dense) or Z (sparse).
  const Matrix& support_points() const { return is_sparse() ? Z_ : X_; }

  const Matrix& Y() const { return Y_; }
  const Matrix& X() const { return X_; }
  const KernelParams& kernel() const { return kernel_; }
  const Vector& w() const { return w_; }
  const Vector& mean() const { return mean_; }
  double jitter() const { return jitter_; }

  // L_GP at the stored parameters, over the varying columns.
  double objective() const { return objective_; }

  // Indices of the varying columns (all of them unless Y has constant ones).
  const std::vector<Index>& active_columns() const { return active_; }

  // Mean [M, D] and variance [M] at Xnew[M, q].
  Prediction predict(const MatrixRef& Xnew) const;

  // Precomputed quantities (method.md section 3), over the S support
  // points (S = N dense, M sparse): f(x) = mean + A^T k_S(x) and
  // sigma^2(x) = alpha + 1/beta - k_S(x)^T P k_S(x).
  const Matrix& chol_lower() const { return L_; }   // [N, N] L with K = L L^T (upper part zero); empty if sparse
  const Matrix& alpha_matrix() const { return A_; } // [S, D] A = K^-1 (Y - mean), sparse: Sigma K_mn Lambda^-1 Yc
  const Matrix& kernel_inverse() const { return Kinv_; }  // [S, S] P = K^-1, sparse: K_mm^-1 - Sigma

  // Versioned binary file (see io.hpp); save is atomic (a temporary file
  // renamed over the target), so a failed save leaves an existing file intact.
  void save(const std::string& path) const;
  static ScaledGplvm load(const std::string& path);

 private:
  void prepare(const MatrixRef& Z, Matrix& Ya, Vector& wa);
  Matrix Y_, X_;
  KernelParams kernel_;
  Vector w_, mean_;
  double jitter_ = 0.0;
  double objective_ = 0.0;
  std::vector<Index> active_;
  std::vector<Index> trial_starts_{0};
  std::vector<Sequence> sequences_;
  DynamicsSpec dynamics_;
  BackConstraints back_constraints_;
  TopologySpec topology_;
  std::string rig_json_;
  Approximation approximation_ = Approximation::Exact;
  Matrix Z_;
  Matrix L_, A_, Kinv_;
};

}  // namespace gplvm_ik
