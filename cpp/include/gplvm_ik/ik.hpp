#pragma once
// Inverse kinematics with a learned pose prior (docs method.md sections 3
// and 4): minimise L_IK(x, y) subject to effector goals, by NLopt's SLSQP.
//
// The model (a trained ScaledGplvm) and the skeleton are fixed descriptions;
// an IkWorkspace holds every per-call buffer, so evaluations of the
// objective and constraints allocate nothing, and one workspace per thread
// makes parallel solves safe. Constant pose columns of the model (see
// varying_columns) are not free variables: they stay at their value.
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "gplvm_ik/scaled_gplvm.hpp"
#include "gplvm_ik/skeleton.hpp"

namespace gplvm_ik {

namespace detail {
class PackedSymmetric;
}

enum class IkStatus {
  Converged,      // the goals are met and SLSQP's tolerances reached
  Roundoff,       // SLSQP stopped on roundoff; the goals are met: the answer is usable
  MaxIterations,  // the evaluation limit came first; the goals are met
  Infeasible,     // a hard goal could not be met (out of reach): best effort returned
};
const char* to_string(IkStatus status);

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
  Matrix X_, A_;     // [N, q], [N, Da]
  Vector mean_, w2_; // [Da]
  double alpha_, gamma_, kxx_;
};

enum class IkFormulation {
  // SLSQP over the latent point only; for each x the pose is the exact
  // weighted projection of f(x) onto the goals (the minimiser of L_IK over
  // y, by Gauss-Newton on its KKT conditions), and dL/dx follows by the
  // envelope theorem. The same optimum as Joint, on q variables instead of
  // q + D: much less SLSQP work per frame. A start whose answer misses a
  // hard goal is solved again with Joint.
  Reduced,
  // SLSQP over (x, y) with the goals as equality constraints, as written in
  // method.md section 4.
  Joint,
};

struct IkOptions {
  IkFormulation formulation = IkFormulation::Reduced;
  int max_evaluations = 300;      // objective evaluations per solve (SLSQP iterations are fewer)
  double ftol_rel = 1e-7;
  double xtol_rel = 1e-8;
  double constraint_tol = 1e-7;   // relative to the skeleton's size (see IkSolver::scale)
  double feasible_tol = 1e-5;     // relative: a goal within this counts as met
  double max_seconds = 1.0;       // per solve, a guard against pathological inputs
  // Besides the warm start, also start from the `restarts` training poses
  // whose effectors lie nearest the targets, and keep the best answer
  // (feasible first, then lowest L_IK). Seeds within one kernel length of
  // the answer so far are skipped. 0 gives the paper's method exactly.
  int restarts = 2;
};

// An effector goal: hard (weight 0: an equality constraint) or soft (a
// penalty weight * |p_e(y) - target|^2 added to L_IK).
struct IkGoal {
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  double weight = 0.0;
  // Optionally the world orientation of the effector frame (its joint's
  // frame): the residual is the vector part of q_target^-1 q_effector (sign
  // chosen so that w >= 0), hard (0) or soft with its own weight.
  bool has_orientation = false;
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  double orientation_weight = 0.0;
};

struct IkResult {
  Vector x, y;          // latent point [q], full pose [D]
  double error = 0;     // largest effector distance to its target (file units)
  double orientation_error = 0;  // largest angle to an orientation goal (radians)
  double objective = 0; // L_IK at (x, y)
  IkStatus status = IkStatus::Converged;
  int iterations = 0;   // objective evaluations (all starts)
  double seconds = 0;
  // Where the time went (all starts): the GP (k(x), K^-1 k, f, sigma^2 and
  // L_IK's gradient), the kinematics (FK, Jacobians and the reduced
  // formulation's Gauss-Newton pose projection); the rest is SLSQP's own
  // work. Gauss-Newton iterations of the projections (0 for Joint).
  double model_seconds = 0, kinematics_seconds = 0;
  int projection_iterations = 0;
};

class IkSolver;

// Everything one solve needs; one per thread.
class IkWorkspace {
 public:
  explicit IkWorkspace(const IkSolver& solver);
  ~IkWorkspace();
  IkWorkspace(const IkWorkspace&) = delete;
  IkWorkspace& operator=(const IkWorkspace&) = delete;

  struct Impl;  // opaque: buffers and per-solve state

 private:
  friend class IkSolver;
  std::unique_ptr<Impl> impl_;
};

struct TrajectoryResult {
  Matrix X, Y;                     // [T, q], [T, D]
  Vector errors;                   // [T] largest effector distance per frame
  Vector orientation_errors;       // [T] largest angle to an orientation goal (radians; 0 without)
  Vector objectives;               // [T] L_IK
  std::vector<IkStatus> statuses;  // [T]
  std::vector<int> iterations;     // [T]
  Vector seconds;                  // [T] per frame
  Vector model_seconds, kinematics_seconds;  // [T] per frame (see IkResult)
  std::vector<int> projection_iterations;    // [T]
};

class IkSolver {
 public:
  // effectors: names of the skeleton's effectors the goals refer to, in the
  // order targets are given. The model's pose layout must be the skeleton's.
  IkSolver(const ScaledGplvm& model, const Skeleton& skeleton, std::vector<std::string> effectors,
           IkOptions options = {});

  // One pose for goals[E]; starts from (x0, y0).
  IkResult solve(const std::vector<IkGoal>& goals, const VectorRef& x0, const VectorRef& y0,
                 IkWorkspace& ws) const;

  // Targets[T, 3E] (frame t: effector e at columns 3e..3e+2), weights[E]
  // (0 = hard). Frame 0 starts from (x0, y0), each next frame from the
  // previous answer (temporal coherence, method.md section 4).
  // Optional orientations[T, 4E] (w, x, y, z per effector; empty: none) with
  // orientation_weights[E] (0 = hard).
  TrajectoryResult solve_trajectory(const MatrixRef& targets, const VectorRef& weights, const VectorRef& x0,
                                    const VectorRef& y0, IkWorkspace& ws, const MatrixRef& orientations = Matrix(),
                                    const VectorRef& orientation_weights = Vector()) const;

  // Several trajectories on up to `threads` threads (0: hardware threads),
  // one workspace each; the same answers as solving them one by one.
  std::vector<TrajectoryResult> solve_trajectories(const std::vector<Matrix>& targets, const VectorRef& weights,
                                                   const VectorRef& x0, const VectorRef& y0,
                                                   unsigned threads = 0) const;

  // The default start: the mean latent point of the trials' first frames and
  // its predicted pose (method.md section 4).
  Vector home_latent() const;
  Vector predicted_pose(const VectorRef& x) const;

  const PoseLikelihood& likelihood() const { return likelihood_; }
  const ScaledGplvm& model() const { return *model_; }
  double objective_scale() const { return objective_scale_; }
  double latent_scale() const { return latent_scale_; }
  // Bounds on the varying pose entries: the training range widened by itself.
  const Vector& pose_lower() const { return pose_lower_; }
  const Vector& pose_upper() const { return pose_upper_; }
  const Skeleton& skeleton() const { return *skeleton_; }
  const std::vector<Index>& effectors() const { return effectors_; }
  const IkOptions& options() const { return options_; }
  // Length scale for tolerances: the longest effector chain's bone length sum.
  double scale() const { return scale_; }

 private:
  friend class IkWorkspace;
  void check_goals(const std::vector<IkGoal>& goals) const;
  IkResult solve_from(const std::vector<IkGoal>& goals, const VectorRef& x0, const VectorRef& y0,
                      IkWorkspace& ws) const;
  IkResult solve_reduced(const std::vector<IkGoal>& goals, const VectorRef& x0, IkWorkspace& ws) const;
  IkResult solve_joint(const std::vector<IkGoal>& goals, const VectorRef& x0, const VectorRef& y0,
                       IkWorkspace& ws) const;
  IkResult finish_result(const std::vector<IkGoal>& goals, IkWorkspace& ws, int code) const;
  // Goals met first, then the lower objective (or, both unmet, the smaller error).
  static bool better(const IkResult& a, const IkResult& b);
  Matrix train_effectors_;   // [N, 3E] effector positions of the training poses

  const ScaledGplvm* model_;
  const Skeleton* skeleton_;
  PoseLikelihood likelihood_;
  std::vector<Index> effectors_;
  IkOptions options_;
  Vector y_fixed_;           // [D] the constant columns at their values
  Vector lower_, upper_;     // bounds on z = [x, u], u the whitened varying pose entries
  double scale_ = 1.0;
  double objective_scale_ = 1.0;
  double latent_scale_ = 1.0;
  Vector pose_lower_, pose_upper_;
};

// Classical IK without a learned prior (method.md section 6): the pose
// nearest the home pose (least change of the pose parameters) that meets
// the targets, by damped least squares with a null-space pull to home.
class DlsSolver {
 public:
  struct Options {
    int max_iterations = 200;
    double damping = 1e-3;         // relative to the skeleton's size
    double tol = 1e-7;             // relative goal tolerance
    double home_gain = 0.5;        // null-space step toward home per iteration
    double step_tol = 1e-10;       // relative: stop when steps become this small
  };
  DlsSolver(const Skeleton& skeleton, const VectorRef& home_pose, std::vector<std::string> effectors,
            Options options);
  DlsSolver(const Skeleton& skeleton, const VectorRef& home_pose, std::vector<std::string> effectors);

  // Targets[T, 3E]; each frame starts from the previous answer (frame 0 from
  // home) and converges to the least-change solution from home.
  TrajectoryResult solve_trajectory(const MatrixRef& targets) const;
  IkResult solve(const MatrixRef& targets_row, const VectorRef& y0, SkeletonWorkspace& ws) const;

 private:
  const Skeleton* skeleton_;
  Vector home_;
  std::vector<Index> effectors_;
  Options options_;
  double scale_ = 1.0;
};

}  // namespace gplvm_ik
