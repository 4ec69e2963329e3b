#pragma once
// What an IK solve returns: one frame (IkResult) or a path (TrajectoryResult).
#include <vector>

#include "gplvm_ik/types.hpp"

namespace gplvm_ik {

enum class IkStatus {
  Converged,      // the goals are met and SLSQP's tolerances reached
  Roundoff,       // SLSQP stopped on roundoff; the goals are met: the answer is usable
  MaxIterations,  // the evaluation limit came first; the goals are met
  Infeasible,     // a hard goal could not be met (out of reach): best effort returned
  Deadline,       // the frame's budget (IkOptions::max_seconds) cut the search short; the goals are
                  // met: the best answer found by then (at least the warm start projected onto them)
  Reached,        // the learned search could not meet a hard goal (it lies beyond the poses the model
                  // bounds it to, the training range widened): damped least squares carried its best
                  // answer the least distance that meets them, as classical IK would; the goals are met
};
const char* to_string(IkStatus status);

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

  TrajectoryResult() = default;
  // A path of T frames, latent dimension q and pose dimension D, to be
  // filled frame by frame with set.
  TrajectoryResult(Index T, Index q, Index D)
      : X(T, q), Y(T, D), errors(T), orientation_errors(T), objectives(T), statuses(static_cast<size_t>(T)),
        iterations(static_cast<size_t>(T)), seconds(T), model_seconds(T), kinematics_seconds(T),
        projection_iterations(static_cast<size_t>(T)) {}
  // Frame t of every field from one frame's result (its latent point too).
  void set(Index t, const IkResult& r) {
    const auto k = static_cast<size_t>(t);
    X.row(t) = r.x.transpose();
    Y.row(t) = r.y.transpose();
    errors[t] = r.error;
    orientation_errors[t] = r.orientation_error;
    objectives[t] = r.objective;
    statuses[k] = r.status;
    iterations[k] = r.iterations;
    seconds[t] = r.seconds;
    model_seconds[t] = r.model_seconds;
    kinematics_seconds[t] = r.kinematics_seconds;
    projection_iterations[k] = r.projection_iterations;
  }
};

}  // namespace gplvm_ik
