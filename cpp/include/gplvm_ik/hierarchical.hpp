#pragma once
// The hierarchical GP-LVM (Lawrence and Moore, ICML 2007; GPmat's hgplvm):
// one scaled GPLVM per body part i = 1..P, whose latent points X_i [N, q_i]
// are in turn the outputs of a GP from a root latent space X_0 [N, q_0]
// (docs/math.md, "Hierarchical GP-LVM").
//
// Objective, minimised over theta (layout below):
//
//   L = sum_i [ L_GP(Y_i | X_i, alpha_i, beta_i, gamma_i, w_i) - 1/2 |X_i|_F^2 ]
//       + L_GP(X_leaf | X_0, alpha_0, beta_0, gamma_0, w = 1)
//
// with Y_i = Y[:, columns_i] (its varying columns), X_leaf = [X_1 ... X_P]
// [N, sum q_i] and L_GP of method.md section 2. The parts' unit prior
// 1/2 |X_i|^2 is replaced by the root GP; the root keeps its own 1/2 |X_0|^2.
// The root GP has unscaled outputs (w = 1) and a fixed amplitude alpha_0 and
// noise 1/beta_0: were they learnable, shrinking every leaf latent by c (the
// parts' gamma_i growing by 1/c^2) would send L to -infinity like
// N (sum q_i) ln c. With them fixed, the root's data term grows like c^2 and
// the parts' ln gamma_i hyperpriors like -2 P ln c, so the leaf scale has a
// finite optimum, as in the flat model.
//
// The root GP centres its data (X_leaf minus its column mean), so
// dL/dX_leaf = G - 1 (1^T G) / N with G = dL/dX_leaf_c = K_0^-1 X_leaf_c.
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "gplvm_ik/optimizers.hpp"
#include "gplvm_ik/scaled_gplvm.hpp"
#include "gplvm_ik/sparse.hpp"
#include "gplvm_ik/training.hpp"

namespace gplvm_ik {

struct HierarchicalPart {
  std::string name;            // "torso", "right_arm", ... (from the rig's presets)
  std::vector<Index> columns;  // the full pose's columns this part models (sorted; parts are disjoint and cover all D)
  ScaledGplvm model;           // Y() = Y_full[:, columns], X() = X_i [N, q_i], its own kernel and w
};

// A trained hierarchical GP-LVM: the parts' models and the root's.
class HierarchicalGplvm {
 public:
  // Validates consistency (the parts and the root may be sparse, each with
  // its own inducing inputs, but have no dynamics or back constraints): at least one part, unique non-empty names, each
  // part's columns sorted and unique, the parts disjoint and covering
  // 0..D-1, every model with the same N, each part's Y() of one column per
  // entry of its columns, root.Y() equal to the parts' X side by side (in part
  // order), root.w() all ones. The parts' and root's sequences are set to the
  // root's. Throws std::invalid_argument naming the first problem.
  HierarchicalGplvm(std::vector<HierarchicalPart> parts, ScaledGplvm root);

  const std::vector<HierarchicalPart>& parts() const { return parts_; }
  const ScaledGplvm& root() const { return root_; }  // Y() [N, sum q_i] = [X_1 ... X_P]; X() = X_0 [N, q_0]

  Index num_points() const { return root_.num_points(); }
  Index output_dim() const { return output_dim_; }             // D
  Index root_latent_dim() const { return root_.latent_dim(); } // q_0
  Index leaf_latent_dim() const { return root_.output_dim(); } // sum q_i
  // q_0 + sum q_i: the IK's latent vector is z = [x_0, x_1, ..., x_P].
  Index latent_dim() const { return root_latent_dim() + leaf_latent_dim(); }

  // The full training poses [N, D] (the parts' columns put back in place).
  Matrix Y() const;
  // [N, latent_dim()] = [X_0, X_1, ..., X_P].
  Matrix latent() const;
  // The mean pose [M, D] at root latent points X0 [M, q_0]: the root's mean
  // leaf latents, then each part's mean at its slice of them.
  Matrix predict(const MatrixRef& X0) const;

  // The training data's sequences (as ScaledGplvm's; the parts and the root
  // keep the same ones).
  const std::vector<Sequence>& sequences() const { return root_.sequences(); }
  void set_sequences(std::vector<Sequence> sequences);
  const std::vector<Index>& trial_starts() const { return root_.trial_starts(); }

  // The rig description (as ScaledGplvm::rig_json), kept with the model.
  const std::string& rig_json() const { return rig_json_; }
  void set_rig_json(std::string description);

  // Versioned, checksummed binary file (io.hpp, kind "HGPL"); save is atomic.
  void save(const std::string& path) const;
  static HierarchicalGplvm load(const std::string& path);

 private:
  std::vector<HierarchicalPart> parts_;
  ScaledGplvm root_;
  Index output_dim_ = 0;
  std::string rig_json_;
};

// Checks parts given as (name, columns): at least one, unique non-empty
// names, columns sorted and unique, disjoint, covering 0..D-1 exactly
// (output_dim < 0: D is their total count). Returns D; throws
// std::invalid_argument naming the first problem.
Index validate_hierarchical_parts(const std::vector<std::pair<std::string, std::vector<Index>>>& parts,
                                  Index output_dim);

// The same file's bytes in memory.
std::string hierarchical_to_bytes(const HierarchicalGplvm& model);
HierarchicalGplvm hierarchical_from_bytes(const std::string& bytes);

struct HierarchicalFitOptions {
  Index root_latent_dim = 2;  // q_0
  // (name, columns of Y) per part, in order: disjoint, covering every column.
  std::vector<std::pair<std::string, std::vector<Index>>> parts;
  std::vector<Index> part_latent_dims;  // q_i per part (empty: 2 each)
  Optimizer optimizer = Optimizer::Scg;
  MinimizeOptions minimize;
  KernelParams initial_kernel{1.0, 100.0, 1.0};  // every part's start, and gamma_0's
  double root_alpha = 1.0;   // alpha_0, fixed
  double root_beta = 100.0;  // beta_0, fixed: noise std 0.1 of the leaf latents' unit prior
  std::uint64_t seed = 0;
  std::vector<Sequence> sequences;  // empty: one sequence of every frame
  // Sparse: every part and the root with this many inducing inputs (0: the
  // exact model) and this approximation (sparse.hpp), learned with the
  // rest; they start at initial_inducing(that GP's PCA start, inducing,
  // inducing_init, seed).
  Index inducing = 0;
  Approximation approximation = Approximation::Vfe;
  std::string inducing_init = "kmeans";
};

// Throws std::invalid_argument naming the first bad option (the checks that
// need Y are HierarchicalObjective's).
void validate_hierarchical_fit_options(const HierarchicalFitOptions& options);

// L (above) as a function of theta =
//   [vec(X_0),
//    per part i: vec(X_i), log alpha_i, log beta_i, log gamma_i, log w_i (its varying columns),
//    log gamma_0,
//    sparse models only: vec(Z_1), ..., vec(Z_P), vec(Z_0)]
// (vec column-major), with its analytic gradient. Sparse, each L_GP is its
// sparse form (sparse.hpp) and the root's dL/dX_leaf is a W = K_0^-1 Xc's
// counterpart C_0^-1 Xc (SparseObjective::solved_data). Starts from X_i = PCA of
// Y_i (unit variance per dimension), X_0 = PCA of X_leaf, the parts' kernel
// from initial_kernel, w_i = 1/std, gamma_0 = initial_kernel.gamma. Holds
// every buffer; not thread-safe.
class HierarchicalObjective {
 public:
  // Validates Y [N, D] (finite, N > every q) and the options' parts against D.
  HierarchicalObjective(const MatrixRef& Y, const HierarchicalFitOptions& options);

  // +inf outside the parameters' domain; NumericalError where a K cannot be
  // factorised. With grad, fills the gradient.
  double operator()(const Vector& theta, Vector* grad);
  const Vector& initial_theta() const { return theta0_; }
  Index num_parts() const { return static_cast<Index>(parts_.size()); }
  // X_0 [N, q_0] and X_leaf [N, sum q_i] at theta.
  Matrix root_latent(const Vector& theta) const;
  Matrix leaf_latent(const Vector& theta) const;
  // The fitted model at theta.
  HierarchicalGplvm model(const Vector& theta);

 private:
  struct Part {
    Part(std::string name_, std::vector<Index> columns_, std::vector<Index> active_, Index q_, Index offset_,
         Index leaf_col_, const MatrixRef& Ya, Index inducing, Approximation approximation);
    std::string name;
    std::vector<Index> columns;  // into Y
    std::vector<Index> active;   // positions within columns that vary
    Index q = 2, offset = 0;     // theta offset of vec(X_i)
    Index leaf_col = 0;          // first column in X_leaf
    Index z_offset = 0;          // theta offset of vec(Z_i) (sparse)
    std::optional<SgplvmObjective> dense;
    std::optional<SparseObjective> sparse;
    SgplvmGradient grad;
    SparseGradient sparse_grad;
    Vector w;
  };
  void check_size(const Vector& theta) const;
  Matrix Y_;
  HierarchicalFitOptions options_;
  std::vector<Part> parts_;
  std::vector<Sequence> sequences_;
  Index n_ = 0, q0_ = 0, leaf_dim_ = 0, m_ = 0, z0_offset_ = 0, gamma0_at_ = 0;
  std::optional<SgplvmObjective> root_;
  std::optional<SparseObjective> sparse_root_;
  SgplvmGradient root_grad_;
  SparseGradient root_sparse_grad_;
  Matrix leaf_, g_leaf_;
  Vector ones_, theta0_;
};

struct HierarchicalFitResult {
  HierarchicalGplvm model;
  FitStatus status;
  int iterations;
  int evaluations;
  std::vector<double> history;  // L after each iteration
};

// Minimises L with SCG or L-BFGS (HierarchicalFitOptions::optimizer) from
// HierarchicalObjective's start. Y [N, D] finite. Throws
// std::invalid_argument on bad input, NumericalError if the start's K
// cannot be factorised; exceptions from the callback propagate.
HierarchicalFitResult fit_hierarchical_gplvm(const MatrixRef& Y, const HierarchicalFitOptions& options = {},
                                             const IterationCallback& callback = {});

}  // namespace gplvm_ik
