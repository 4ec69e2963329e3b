#pragma once
// The IK solver's private pieces shared by its source files: the workspace
// (every per-solve buffer and state), the goal evaluation, the reduced
// formulation's pose projection and the velocity columns' rule (the SLSQP
// glue: detail/ik_nlopt.hpp).
#include <nlopt.h>

#include <Eigen/Cholesky>
#include <chrono>
#include <exception>
#include <limits>
#include <utility>
#include <vector>

#include "gplvm_ik/ik.hpp"

namespace gplvm_ik {

namespace detail {
using Clock = std::chrono::steady_clock;
// The reduced formulation keeps z on the stack: up to this many latent entries.
constexpr Index kMaxReducedLatent = 64;
}

struct IkWorkspace::Impl {
  using Clock = detail::Clock;
  explicit Impl(const IkSolver& s)
      : prior_ws(s.prior().workspace()),
        skeleton(s.skeleton()),
        y_full(s.y_fixed_),
        J(3, s.skeleton().feature_dim()),
        gx(s.prior().latent_dim()),
        gy(s.prior().active_dim()),
        ya(s.prior().active_dim()),
        x(s.prior().latent_dim()),
        z(static_cast<size_t>(s.prior().latent_dim() + s.prior().active_dim())),
        best_z(z.size()),
        distance(static_cast<size_t>(s.num_candidates())),
        // Sized in place: copying a fresh LDLT reads its unset info field.
        soft_ldlt(6 * static_cast<Index>(s.effectors().size())),
        hard_ldlt(6 * static_cast<Index>(s.effectors().size())) {
    // Up to 6 rows per effector: its position and its orientation.
    const Index da = s.prior().active_dim(), e3 = 6 * static_cast<Index>(s.effectors().size());
    Jh.resize(e3, da);
    Js.resize(e3, da);
    B.resize(da, e3);
    ch.resize(e3);
    rs.resize(e3);
    omega.resize(e3);
    P.resize(da);
    g.resize(da);
    dfree.resize(da);
    step.resize(da);
    tmp.resize(e3);
    best_ya.resize(da);
    col.resize(da);
    Jw.resize(3, s.skeleton().feature_dim());
    Jo.resize(3, s.skeleton().feature_dim());
    S.resize(e3, e3);
    C.resize(e3, e3);
    offset.resize(da);
    last_z.resize(static_cast<size_t>(s.prior().latent_dim()));
    aa_dF.resize(da, kAndersonDepth);
    aa_dG.resize(da, kAndersonDepth);
    aa_f.resize(da);
    aa_fprev.resize(da);
    aa_gprev.resize(da);
    offset_x.resize(s.prior().latent_dim());
    prior.mean = Vector::Zero(s.prior().latent_dim());
    reach_saved.resize(s.skeleton().feature_dim());
    lower = s.lower_;
    upper = s.upper_;
    pose_lower = s.pose_lower_;
    pose_upper = s.pose_upper_;
    const Index D = s.skeleton().feature_dim();
    reach_lower = Vector::Constant(D, -std::numeric_limits<double>::infinity());
    reach_upper = Vector::Constant(D, std::numeric_limits<double>::infinity());
    reach_targets.resize(1, 3 * static_cast<Index>(s.effectors().size()));
    reach_orientations.resize(1, 4 * static_cast<Index>(s.effectors().size()));
  }
  std::unique_ptr<PosePrior::Workspace> prior_ws;  // m(z), c(z) at the last prediction
  SkeletonWorkspace skeleton;
  Vector y_full;  // [D]
  Matrix J;       // [3, D]
  Vector gx, gy, ya, x;
  std::vector<double> z, best_z;
  std::vector<std::pair<double, Index>> distance;  // restart candidates
  // Reduced formulation: the projection of f(x) onto the goals.
  Matrix Jh, Js, B;       // [3H, Da], [3S, Da], [Da, 3H]
  Vector ch, rs, omega, P, g, dfree, step, tmp, best_ya, col;  // goal residuals, weights, H^-1 pieces
  Matrix S, C;            // [3S, 3S], [3H, 3H]
  Matrix Jw, Jo;          // [3, D] angular and orientation-residual Jacobians
  Eigen::LDLT<Matrix> soft_ldlt, hard_ldlt;
  double last_hard = 0, last_soft = 0, last_value = 0;
  // The last projection that met its goals, within this solve: its x and
  // y* - f(x). The correction varies smoothly with x, so the next
  // projection nearby starts from f(x) plus it (see project()).
  Vector offset, offset_x;
  bool have_offset = false;
  // The projection's stopping rule: during the search, a step 1e-6 of the
  // correction (L changes by its square; dL/dx to 1e-6, below what SLSQP's
  // tolerances resolve); at the answer, 1e-9.
  bool final_projection = false;
  // A frame's second search after every start ended unmet and some
  // projection gave up early on a cycling Gauss-Newton iteration (gave_up):
  // this time none gives up.
  bool patient = false, gave_up = false;
  // The point of the last reduced evaluation (its prediction fills the
  // prior's workspace).
  std::vector<double> last_z;
  bool have_last_z = false;
  // Anderson acceleration of the projection: recent differences.
  static constexpr int kAndersonDepth = 3;
  Matrix aa_dF, aa_dG;  // [Da, depth]
  Vector aa_f, aa_fprev, aa_gprev;
  int aa_count = 0, aa_next = 0;
  // Where one solve's time goes (all its starts; see IkResult).
  double model_seconds = 0, kinematics_seconds = 0;
  int projection_iterations = 0;
  // The frame's latent prior (inactive: none).
  LatentPrior prior;
  // The hard goals as DlsSolver takes them, for IkSolver::reach: [1, 3E], [1, 4E].
  Matrix reach_targets, reach_orientations;
  Vector reach_saved;  // [D] the workspace's pose, kept while a reach uses y_full
  // This frame's bounds (IkSolver::frame_bounds): on z = [x, u] for SLSQP,
  // on the varying pose entries for the projection, and on the whole pose
  // [D] for a reach of a Bounded or Fixed root (+-infinity elsewhere).
  Vector lower, upper, pose_lower, pose_upper, reach_lower, reach_upper;
  // The previous frame's solved pose [D], which fixes the velocity columns
  // (has_previous false, or a model without them: none).
  Vector previous;
  bool has_previous = false;
  IkOptions start_options;
  // The frame's budget: its deadline, and whether it cut anything short.
  bool has_deadline = false, cut = false;
  Clock::time_point deadline;
  // Per-solve state read by the NLopt callbacks.
  const IkSolver* solver = nullptr;
  const std::vector<IkGoal>* goals = nullptr;
  int evaluations = 0;
  double best_violation = std::numeric_limits<double>::infinity();
  std::exception_ptr error;
  nlopt_opt opt = nullptr;
};

namespace detail {

using Impl = IkWorkspace::Impl;

inline double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// A frame's answer gets the workspace's cost counters (all its starts) and
// the time since the frame's start.
inline void record_costs(IkResult& r, const Impl& w, Clock::time_point start) {
  r.model_seconds = w.model_seconds;
  r.kinematics_seconds = w.kinematics_seconds;
  r.projection_iterations = w.projection_iterations;
  r.seconds = since(start);
}

// The workspace's per-solve state, before each solve of one start (either
// formulation) or projection: what the NLopt callbacks read, and nothing
// carried over from the last start but the frame's bounds, prior and clock.
inline void begin_solve(Impl& w, const IkSolver& solver, const std::vector<IkGoal>& goals) {
  w.solver = &solver;
  w.goals = &goals;
  w.evaluations = 0;
  w.have_offset = false;
  w.final_projection = false;
  w.have_last_z = false;
  w.best_violation = std::numeric_limits<double>::infinity();
  w.error = nullptr;
}

// The optimiser works on z = [x, u] with y_k = mean_k + u_k / w_k for the
// varying entries: whitened poses, in which L_IK's curvature is about the
// same (1 / sigma^2) in every direction. Writes the full pose.
void scatter(const IkSolver& s, const double* z, Vector& y_full);

struct GoalEval {
  Index nh = 0, ns = 0;       // hard and soft rows filled
  double hard = 0;            // largest hard residual, relative: distance / scale, or angle
  double soft = 0;            // sum of weight * |residual|^2 over soft goals
  double position_error = 0;  // largest effector distance (file units), all goals
  double orientation_error = 0;  // largest angle to an orientation goal (radians)
};

// Evaluates every goal at the pose in w.y_full. With jacobians, fills the
// hard rows (w.Jh over the varying entries, w.ch = -residual) and the soft
// rows (w.Js, w.rs = residual, w.omega = weight).
GoalEval evaluate_goals(const IkSolver& s, Impl& w, bool jacobians);

// The pose that minimises L(x, y) over y for the goals, from the prior's
// centre m(x) with precision c(x) (in w.prior_ws, predicted at w.x): leaves
// it in w.ya and w.y_full, returns the largest hard goal residual (see
// ik_projection.cpp).
double project(const IkSolver& s, Impl& w);

// Velocity columns (see VelocityCoupling), all no-ops unless the solve has a
// previous pose and the model has velocity columns.
bool coupled(const IkSolver& s, const Impl& w);
// Sets the velocity entries of ya [Da] (the varying entries) from its pose entries.
void couple_velocities(const IkSolver& s, const Impl& w, Eigen::Ref<Vector> ya);
// The same on y_full [D].
void couple_full(const IkSolver& s, const Impl& w, Vector& y_full);
// A step over the varying entries that keeps them coupled: each velocity
// entry's step is fps times its pose entry's (0 for a constant one).
void couple_step(const IkSolver& s, const Impl& w, Eigen::Ref<Vector> step);
// The gradient over the free entries from one over all varying entries:
// each pose entry gains fps times its velocity entry's, which becomes 0.
void fold_gradient(const IkSolver& s, const Impl& w, Eigen::Ref<Vector> g);
// The inverse of L's curvature in y (diagonal, c the prior's precision):
// 1 / c for the free entries, 1 / (c_p + fps^2 c_v) for a coupled pose
// entry, 0 for the velocity entries (not free).
void coupled_inverse_metric(const IkSolver& s, const Impl& w, Eigen::Ref<Vector> P);

// Past the frame's deadline? Then the search stops (a forced stop of the
// running SLSQP, remembered as a cut).
inline bool past_deadline(Impl& w) {
  if (!w.has_deadline || Clock::now() < w.deadline) return false;
  w.cut = true;
  return true;
}

// The reach of an effector chain: its bone lengths from the root (the
// root's own offset, its place in the world, is not part of it).
double chain_length(const Skeleton& s, Index joint);

}  // namespace detail
}  // namespace gplvm_ik
