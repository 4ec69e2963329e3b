#pragma once
// Latent structure beyond the plain GPLVM (docs method.md sections 5 and 7):
// GPDM dynamics (Wang, Fleet and Hertzmann 2006/2008), a Gaussian-process
// prior on each sequence's latent path, and RBF back constraints (Lawrence
// and Quinonero-Candela 2006), a smooth map from poses to latent points.
//
// Shapes (GLOSSARY.md): X[N, q] latent points; a sequence is a frame range
// [start, stop) of the stacked training data; order p = 1 predicts x_t from
// x_{t-1}, p = 2 from (x_{t-1}, x_{t-2}); the dynamics inputs are [M, p q],
// the outputs X_out [M, q], M the number of transitions over all sequences.
#include <string>
#include <utility>
#include <vector>

#include "gplvm_ik/types.hpp"

namespace gplvm_ik {

// [start, stop) frame range of one source trial in the stacked data.
using Sequence = std::pair<Index, Index>;

// Throws std::invalid_argument unless the sequences are sorted, do not
// overlap, lie inside [0, num_points) and each holds at least min_length
// frames.
void validate_sequences(const std::vector<Sequence>& sequences, Index num_points, Index min_length = 1);

// The dynamics kernel on inputs u, u' (method.md section 5):
//   k(u, u') = alpha exp(-gamma/2 |u - u'|^2) + linear u^T u' + delta(u, u') / beta.
struct DynamicsKernel {
  double alpha = 0.2;    // RBF variance
  double gamma = 1.0;    // RBF inverse squared length scale
  double linear = 1.0;   // linear variance
  double beta = 1000.0;  // inverse white-noise variance
};
void validate_dynamics_kernel(const DynamicsKernel& k);

enum class DynamicsKind { None, Gpdm, Balanced };
const char* to_string(DynamicsKind kind);
DynamicsKind dynamics_from_string(const std::string& name);  // "none" | "gpdm" | "balanced"

// What a model knows of its dynamics: the kind, the order, the weight of
// the prior (1 for GPDM, D/q for balanced GPDM) and the learned kernel.
struct DynamicsSpec {
  DynamicsKind kind = DynamicsKind::None;
  int order = 1;
  double weight = 0.0;
  DynamicsKernel kernel;
  bool enabled() const { return kind != DynamicsKind::None; }
};

struct DynamicsGradient {
  Matrix X;  // [N, q]
  double alpha = 0, gamma = 0, linear = 0, beta = 0;  // raw parameters, not logs
};

// The GPDM prior's negative log density (constants dropped):
//   L_dyn = weight (q/2 ln|K_X| + 1/2 tr(K_X^-1 X_out X_out^T)) + ln(alpha gamma linear beta)
// (the last term the usual 1/theta hyperprior), with every gradient through
// one Cholesky factor of K_X. Holds its buffers: value_and_gradient
// allocates nothing after the first call. Not thread-safe.
class GpdmPrior {
 public:
  // sequences must each hold more than `order` frames (order 1 or 2).
  GpdmPrior(std::vector<Sequence> sequences, Index num_points, Index latent_dim, int order = 1);

  double value_and_gradient(const MatrixRef& X, const DynamicsKernel& k, double weight, DynamicsGradient& grad);
  double value(const MatrixRef& X, const DynamicsKernel& k, double weight);

  // After value() or value_and_gradient()'s value: K_X^-1 [M, M] and
  // K_X^-1 X_out [M, q] at that point (what prediction needs). Valid only
  // right after value(), before value_and_gradient() overwrites the factor.
  void posterior(Matrix& Kinv, Matrix& B) const;

  Index num_transitions() const { return static_cast<Index>(out_.size()); }
  int order() const { return order_; }
  // The input of transition m: [x_{t-1}, ..., x_{t-order}] into u (p q).
  void gather_inputs(const MatrixRef& X, Matrix& U, Matrix& Xout) const;

 private:
  double factorize(const MatrixRef& X, const DynamicsKernel& k);
  std::vector<Sequence> sequences_;
  Index n_, q_;
  int order_;
  std::vector<Index> out_;  // [M] the frame each transition predicts
  Matrix U_, Xout_, E_, K_, B_, dU_;
  double log_det_ = 0;
};

// Prediction of the next latent point under a model's learned dynamics
// (method.md section 7): for the input u = [x_{t-1}, ..., x_{t-p}],
// mean X_out^T K_X^-1 k(u) [q] and variance k(u, u) - k^T K_X^-1 k.
class DynamicsPredictor {
 public:
  DynamicsPredictor(const MatrixRef& X, const std::vector<Sequence>& sequences, const DynamicsSpec& spec);
  // recent[p, q]: row 0 the latest solved latent point, row 1 the one before.
  // Returns the variance and writes the mean [q]; allocates nothing once
  // the scratch vector has its size (2 M, see make_scratch).
  double predict(const MatrixRef& recent, Eigen::Ref<Vector> mean, Vector& scratch) const;
  Vector make_scratch() const { return Vector(2 * U_.rows()); }
  int order() const { return spec_.order; }
  double weight() const { return spec_.weight; }

 private:
  DynamicsSpec spec_;
  Matrix U_;     // [M, p q]
  Matrix B_;     // [M, q] K_X^-1 X_out
  Matrix Kinv_;  // [M, M]
};

// RBF back constraints: x = g(y) = sum_j A_j k_bc(y, y_j) over the training
// poses y_j, k_bc(y, y') = exp(-gamma/2 |V (y - y')|^2) with V = diag(weights)
// (the data's inverse standard deviations on its varying columns, 0 on the
// constant ones).
struct BackConstraints {
  double gamma = 0.0;  // 0: none
  Vector weights;      // [D]
  Matrix A;            // [N, q]
  bool enabled() const { return gamma > 0; }
};

// K_bc[N, M] between poses Ya[N, D] and Yb[M, D] under the weights.
Matrix back_constraint_kernel(const MatrixRef& Ya, const MatrixRef& Yb, const VectorRef& weights, double gamma);

// The width the fit uses when none is given: 1 / median over pairs of the
// weighted squared distance |V (y_i - y_j)|^2 (the median heuristic), on at
// most 1000 evenly spaced training poses.
double default_back_constraint_gamma(const MatrixRef& Y, const VectorRef& weights);

}  // namespace gplvm_ik
