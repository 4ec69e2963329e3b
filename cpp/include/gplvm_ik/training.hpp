#pragma once
// Learning a scaled GPLVM (method.md section 2): the options, PCA
// initialisation, the objective over the parameter vector
// theta = [vec(X) (column-major), log alpha, log beta, log gamma, log w], and
// the fit, which minimises it with an optimiser of optimizers.hpp.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "gplvm_ik/optimizers.hpp"
#include "gplvm_ik/scaled_gplvm.hpp"
#include "gplvm_ik/sparse.hpp"
#include "gplvm_ik/topology.hpp"

namespace gplvm_ik {

enum class Optimizer { Scg, Lbfgs };

enum class FitStatus {
  Converged,      // a gradient, step or objective-change tolerance was met
  MaxIterations,  // max_iters reached first
  Stopped,        // the callback asked to stop
};

const char* to_string(FitStatus status);
const char* to_string(Optimizer optimizer);
Optimizer optimizer_from_string(const std::string& name);  // "scg" | "lbfgs"

enum class BackConstraintKind { None, Rbf };
const char* to_string(BackConstraintKind kind);
BackConstraintKind back_constraint_from_string(const std::string& name);  // "none" | "rbf"

struct FitOptions {
  Index latent_dim = 2;
  Optimizer optimizer = Optimizer::Scg;
  MinimizeOptions minimize;
  KernelParams initial_kernel{1.0, 100.0, 1.0};
  std::uint64_t seed = 0;  // fills latent dimensions PCA cannot (rank < q)
  // Frame ranges of the source trials (empty: one sequence of every frame).
  std::vector<Sequence> sequences;
  // Back constraints (method.md section 5): X = K_bc(Y, Y) A, A learned in
  // place of X. The width gamma_bc: 0 takes the median heuristic
  // (default_back_constraint_gamma) on the poses weighted by 1/std.
  BackConstraintKind back_constraints = BackConstraintKind::None;
  double back_constraint_gamma = 0.0;
  // GPDM dynamics on each sequence (method.md section 5), of order 1 or 2,
  // weight 1 (Gpdm) or D/q (Balanced, D the varying columns), the kernel
  // learned from this start.
  DynamicsKind dynamics = DynamicsKind::None;
  int dynamics_order = 1;
  DynamicsKernel initial_dynamics;
  // A sparse model (sparse.hpp) with this many inducing inputs (0: the
  // exact model), learned with X and the kernel. They start at
  // initial_inducing(PCA latents, inducing, inducing_init, seed). Not
  // combinable with back constraints or dynamics.
  Index inducing = 0;
  Approximation approximation = Approximation::Vfe;
  std::string inducing_init = "kmeans";
  // A topology prior on X (topology.hpp, method.md section 8): Lle adds
  // lambda/2 |(I - W) X|_F^2, W the LLE weights of each training pose from
  // its topology_neighbors nearest training poses (all sequences: see
  // topology_prior_weights), in the metric of the fit's starting scales
  // w = 1/std of each varying column. Combinable with back constraints (the
  // gradient reaches A through K_bc), dynamics (the priors add) and sparse
  // models (the prior is on X alone). topology_weight unset: lambda = D_a / q
  // (see default_topology_weight).
  TopologyKind topology = TopologyKind::None;
  Index topology_neighbors = kDefaultTopologyNeighbors;
  std::optional<double> topology_weight;
};

// Throws std::invalid_argument naming the first option out of its range
// (and what it allows): latent_dim >= 1, the minimise options,
// the initial kernels > 0, dynamics_order 1 or 2, back_constraint_gamma and
// topology_weight finite and >= 0, inducing >= 0 with a sparse
// approximation and neither dynamics nor back constraints, inducing_init
// "kmeans" or "farthest", topology_neighbors >= 1. The checks that need the
// data (N > q, inducing <= N, topology_neighbors < N, the sequences) are
// fit_scaled_gplvm's, which runs these first.
void validate_fit_options(const FitOptions& options);

// lambda when FitOptions::topology_weight is unset: D_a / q, D_a the varying
// pose columns. L_GP's data term counts D_a output dimensions per frame and
// the prior q latent ones; weighting the prior by D_a / q puts the two on
// the same footing, as balanced GPDM (Wang et al. 2008) does for dynamics.
// Read as a Gaussian, the residual x_i - sum_j W_ij x_j then has a standard
// deviation of sqrt(q / D_a) latent units (0.2 for D_a = 50, q = 2): a
// fifth of the unit length scale and unit spread the fit starts from.
double default_topology_weight(Index active_dims, Index latent_dim);

// The LLE weights a fit uses for Y[N, D]: k nearest neighbours among all
// training frames, whatever their sequence (so similar poses of different
// trials, which the plain GPLVM may put far apart, are tied together; a
// trial's own temporal neighbours are among them anyway, since consecutive
// frames are the nearest poses), in the metric of w = 1/std of each varying
// column (0 for constant ones), kLleRegularization.
LleWeights topology_prior_weights(const MatrixRef& Y, Index k);

struct FitResult {
  ScaledGplvm model;
  FitStatus status;
  int iterations;
  int evaluations;
  std::vector<double> history;  // L_GP (+ L_dyn + L_topo) after each iteration
};

// PCA of Y - mean onto q dimensions, each scaled to unit variance; a
// component's sign is chosen so its largest-magnitude loading is positive.
// Dimensions beyond the data's rank are filled with seeded noise of
// variance 1e-2.
Matrix pca_latent(const MatrixRef& Y, Index latent_dim, std::uint64_t seed = 0);

// The objective fit_scaled_gplvm minimises, as a function of theta (see
// below), with its gradient: L_GP (or its sparse form) + L_dyn + L_topo, the latent points
// X = K_bc A with back constraints (dL/dA = K_bc^T dL/dX). Holds every buffer. Not
// thread-safe.
class TrainingObjective {
 public:
  // Validates Y and the options (as fit_scaled_gplvm) and builds the start.
  TrainingObjective(const MatrixRef& Y, const FitOptions& options);

  // The value at theta (+inf outside the parameters' domain; NumericalError
  // where K cannot be factorised) and, with grad, its gradient.
  double operator()(const Vector& theta, Vector* grad);
  const Vector& initial_theta() const { return theta0_; }
  // X[N, q] at theta.
  Matrix latent(const Vector& theta) const;
  // The fitted model at theta (sequences, dynamics, back constraints, topology set).
  ScaledGplvm model(const Vector& theta);

 private:
  void unpack(const Vector& t, KernelParams& p, Vector& w, DynamicsKernel& dk) const;
  FitOptions options_;
  Matrix Y_;
  std::vector<Sequence> sequences_;
  std::vector<Index> active_;
  Index n_, q_, da_, nx_, nk_;
  bool dynamic_, constrained_;
  double dyn_weight_ = 1.0;
  Index nz_ = 0;  // M q entries of vec(Z) at the end of theta (sparse models)
  std::optional<SgplvmObjective> dense_;
  std::optional<SparseObjective> sparse_;
  SgplvmGradient grad_;
  SparseGradient sgrad_;
  std::optional<GpdmPrior> prior_;
  DynamicsGradient dgrad_;
  std::optional<TopologyPrior> topology_;
  TopologySpec topology_spec_;
  Matrix gTopo_;
  BackConstraints bc_;
  Matrix Kbc_, X_, gX_;
  Vector w_, theta0_;
};

// Fits the model: minimises L_GP (+ L_dyn with dynamics, + L_topo with a
// topology prior) over theta =
// [vec(X) or vec(A) with back constraints, log alpha, log beta, log gamma,
// log w (varying columns), log of the dynamics kernel's four parameters,
// vec(Z) (sparse models)].
// Y[N, D] must be finite with N > q and at least one varying
// column; constant columns are left out of L_GP and predicted exactly.
// Throws std::invalid_argument on bad input, NumericalError if K cannot be
// factorised. Exceptions thrown by the callback propagate unchanged.
FitResult fit_scaled_gplvm(const MatrixRef& Y, const FitOptions& options = {},
                           const IterationCallback& callback = {});

}  // namespace gplvm_ik
