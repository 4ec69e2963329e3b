#pragma once
// Topological constraints (docs method.md section 8; Urtasun et al. 2008):
// a prior on the latent points that keeps the local geometry of the poses.
// Each training pose y_i is reconstructed from its k nearest training poses
// by locally linear embedding (LLE, Roweis and Saul 2000) weights W_ij
// (rows summing to 1), and the prior asks the latent points to keep them:
//
//   L_topo = lambda/2 sum_i |x_i - sum_j W_ij x_j|^2 = lambda/2 |(I - W) X|_F^2
//   dL_topo/dX = lambda (I - W)^T (I - W) X
//
// W is stored sparsely, k entries per row, so value and gradient cost
// O(N k q) and no N x N matrix is ever formed.
//
// Shapes (GLOSSARY.md): Y[N, D] poses, X[N, q] latent points, scales[D]
// the pose metric's per-column weights, neighbors and weights [N, k].
#include <string>

#include "gplvm_ik/types.hpp"

namespace gplvm_ik {

enum class TopologyKind { None, Lle };
const char* to_string(TopologyKind kind);
TopologyKind topology_from_string(const std::string& name);  // "none" | "lle"

// The regularisation of the local Gram matrix, as a multiple of its trace:
// scikit-learn's LLE default. It makes the weights well defined when the
// neighbours are degenerate (k > D, duplicate poses, poses on a line).
inline constexpr double kLleRegularization = 1e-3;

// The defaults of a fit: k = 8 neighbours. LLE needs k > q for the weights
// to say more than "lie on the segment between two poses"; 5 to 20 is the
// usual range (Roweis and Saul 2000 use 8 to 20, scikit-learn 5); 8 keeps
// the neighbourhood local in the few hundred frames a dense model holds,
// and leaves room beyond the two temporal neighbours of a 25 Hz trial for
// similar poses of other trials.
inline constexpr Index kDefaultTopologyNeighbors = 8;

// What a model knows of its topology prior: the kind, k and lambda.
struct TopologySpec {
  TopologyKind kind = TopologyKind::None;
  Index neighbors = 0;
  double weight = 0.0;
  bool enabled() const { return kind != TopologyKind::None; }
};

// Throws std::invalid_argument unless 1 <= neighbors < num_points and weight
// is finite and >= 0 (a spec of kind None is always valid).
void validate_topology(const TopologySpec& spec, Index num_points);

// The sparse reconstruction matrix W: row i has weights(i, m) at column
// neighbors(i, m), m < k; every other entry is 0.
struct LleWeights {
  Eigen::Matrix<Index, Eigen::Dynamic, Eigen::Dynamic> neighbors;  // [N, k], ascending distance
  Matrix weights;                                                  // [N, k], rows sum to 1
  Index num_points() const { return weights.rows(); }
  Index num_neighbors() const { return weights.cols(); }
};

// The LLE weights of every row of Y[N, D] from its k nearest other rows, in
// the metric |diag(scales) (y - y')| (ties broken by the lower index;
// duplicates of a pose count as its neighbours). For each pose, with Z[k, D]
// the scaled differences y_j - y_i of its neighbours: C = Z Z^T, C += r I
// with r = regularization * trace(C) (regularization itself when the trace
// is 0: every neighbour a duplicate), solve C w = 1, w /= sum(w).
// The neighbour search compares all pairs: O(N^2 D) time as products, split
// over the cores (20,000 poses of D = 40: about 6 s on two busy cores), and
// O(N) memory per thread. Throws std::invalid_argument unless 1 <= k < N, scales has D
// finite entries >= 0 and regularization is finite and >= 0; NumericalError
// when a local Gram matrix is singular (only possible with regularization 0).
LleWeights lle_weights(const MatrixRef& Y, Index k, const VectorRef& scales,
                       double regularization = kLleRegularization);

// The prior L_topo for fixed weights W, with buffers held here (value and
// value_and_gradient allocate nothing after the first call). Not
// thread-safe.
class TopologyPrior {
 public:
  explicit TopologyPrior(LleWeights weights);

  // lambda/2 |(I - W) X|_F^2 for X[N, q]; lambda finite and >= 0.
  double value(const MatrixRef& X, double lambda);
  // The value, and grad [N, q] = lambda (I - W)^T (I - W) X.
  double value_and_gradient(const MatrixRef& X, double lambda, Matrix& grad);

  const LleWeights& weights() const { return W_; }

 private:
  void residual(const MatrixRef& X, double lambda);  // R_ = (I - W) X
  LleWeights W_;
  Matrix R_;
};

}  // namespace gplvm_ik
