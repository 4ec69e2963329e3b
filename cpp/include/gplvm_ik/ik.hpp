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
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "gplvm_ik/dls.hpp"
#include "gplvm_ik/dynamics.hpp"
#include "gplvm_ik/ik_result.hpp"
#include "gplvm_ik/pose_likelihood.hpp"
#include "gplvm_ik/pose_prior.hpp"
#include "gplvm_ik/scaled_gplvm.hpp"
#include "gplvm_ik/skeleton.hpp"

namespace gplvm_ik {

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

// Where the root (the translation and rotation entries of the skeleton's
// root joint) may go: Free, as every other entry (within the search's pose
// bounds, and a reach's margin); Bounded, within its training range widened
// by root_margin of that range on each side (and root_pad more on the
// translation); Fixed, at the frame's start pose (the previous answer along
// a path, so at the path's start).
enum class RootMode { Free, Bounded, Fixed };
const char* to_string(RootMode mode);
RootMode root_mode_from_string(const std::string& name);  // "free" | "bounded" | "fixed"

struct IkOptions {
  IkFormulation formulation = IkFormulation::Reduced;
  int max_evaluations = 300;      // objective evaluations per solve (SLSQP iterations are fewer)
  double ftol_rel = 1e-7;
  double xtol_rel = 1e-8;
  double constraint_tol = 1e-7;   // relative to the skeleton's size (see IkSolver::scale)
  double feasible_tol = 1e-5;     // relative: a goal within this counts as met
  // The frame's time budget (solve, and each frame of a path or stream):
  // when it runs out the search stops and the best answer found that meets
  // the hard goals is returned with status Deadline. The warm start
  // projected onto the goals is computed first, so there is always one
  // (also with a budget of 0). Infinity: no budget.
  double max_seconds = std::numeric_limits<double>::infinity();
  // Besides the warm start, also start from the `restarts` training poses
  // whose effectors lie nearest the targets, and keep the best answer
  // (feasible first, then lowest L_IK). Seeds within one kernel length of
  // the answer so far are skipped. 0 (with reach_margin 0) gives the
  // paper's method exactly.
  int restarts = 2;
  // Objective evaluations each start after the warm start may take (the
  // restarts, the dynamics' mean, the back projection). A start that has
  // not settled by then is searching a flat region far from what the model
  // knows; its best point so far still competes. Bounds the frame's tail.
  int restart_evaluations = 15;
  // All those starts of a frame together take at most restart_evaluations
  // (or as many as the warm start took, if more): a frame then costs about
  // twice its warm start, a tighter tail for interactive hosts (the posing
  // page), at some cost in poses (the shot with back constraints: 10.60 ->
  // 12.19 degrees), so off by default.
  bool shared_restart_budget = false;
  // A trial of each restart before its search: the restart first runs
  // screen_evaluations objective evaluations, and goes on (from where the
  // trial ended, with the rest of its restart_evaluations) only if its
  // answer already beats the answer so far (goals met first, then L_IK).
  // Most restarts end above the warm start's answer on a smooth path, and
  // they are most of a frame's time. 0: no trial (each restart searches its
  // full budget).
  int screen_evaluations = 0;
  RootMode root = RootMode::Free;
  double root_margin = 0.1;  // Bounded: a fraction of each root entry's training range, each side (>= 0)
  double root_pad = 0.0;     // Bounded: file units more on the root's translation, each side (>= 0)
  // Joint limits from the data: each modelled joint's quaternion entries
  // (every rotated joint but the root) within their training range widened
  // by limit_margin of it on each side (off: within the search's own
  // bounds, the range widened by itself).
  bool joint_limits = false;
  double limit_margin = 0.1;  // a fraction of each entry's training range (>= 0)
  // Scales the dynamics prior of a model with dynamics in solve_trajectory
  // (1: the model's own predictive density; 0: dynamics ignored).
  double dynamics_weight = 1.0;
  // For poses with velocity columns: along a path (solve_trajectory,
  // IkStream) each frame after the first fixes them from the previous
  // answer (true; see VelocityCoupling), or leaves them free, the GP's own
  // estimate (false, the default). Fixed, a frame's error carries into the
  // next through the velocity's pull (fps w_v)^2, which dwarfs the pose's
  // own w_p^2: on the unseen paths of docs/guides/evaluation.md the fixed rule raised the pose
  // error by 3.3 degrees on average and the free one lowered it by 0.4.
  bool velocity_from_previous = false;
  // A frame whose search ends missing a hard goal (the searches keep every
  // pose entry within its training range widened by itself) is carried to
  // the goals by damped least squares from its best answer, the least
  // change from it that meets them (status Reached), if the root stays
  // within reach_margin * scale() of those bounds: an unseen jump lifts the
  // hips beyond every training frame, which the prior must not forbid, but
  // a goal that only a flying body meets stays missed. 0.5: about 60 cm on
  // an adult's rig. 0: no such step (the paper's method).
  double reach_margin = 0.5;
};

// An effector goal: hard (weight 0: an equality constraint) or soft (a
// penalty weight * |p_e(y) - target|^2 added to L_IK).
struct IkGoal {
  Eigen::Vector3d target = Eigen::Vector3d::Zero();
  double weight = 0.0;
  // false: no position goal, only the orientation (a joint observed by its
  // rotation alone, a marker that went missing); paths and the Python API
  // say so with a target of three NaN.
  bool has_position = true;
  // Optionally the world orientation of the effector frame (its joint's
  // frame): the residual is the vector part of q_target^-1 q_effector (sign
  // chosen so that w >= 0), hard (0) or soft with its own weight.
  bool has_orientation = false;
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  double orientation_weight = 0.0;
};

// A Gaussian prior on a frame's latent point, added to L_IK:
//   weight (|x - mean|^2 / (2 variance) + q/2 ln variance),
// the negative log predictive density of the model's dynamics given the
// previous frames (method.md section 7). weight 0: none.
struct LatentPrior {
  Vector mean;          // [q]
  double variance = 1;
  double weight = 0;
  bool active() const { return weight > 0; }
};

// The prior's term at x[q] and, with grad, its gradient added to *grad
// (0 for an inactive prior).
double latent_prior_value(const LatentPrior& prior, const VectorRef& x, Vector* grad = nullptr);

// How IK fills a model's velocity columns (a skeleton with velocity_fps >
// 0) under IkOptions::velocity_from_previous (off by default: then they are
// free entries like the others): at a path's frame after the first, each
// velocity entry is fps (y - y_prev)
// of its pose entry, y_prev the previous frame's solved pose, so it is a
// function of the pose and not a free variable (an equality constraint,
// eliminated: the pose entry's terms in L_IK gain its velocity's, and its
// gradient fps times the velocity's). At a path's first frame, with no
// previous pose, the velocity entries are free like the others.
struct VelocityCoupling {
  double fps = 0;                   // 0: no velocity columns
  std::vector<Index> velocity;      // the varying velocity entries (indices into the varying entries)
  std::vector<Index> pose;          // each one's pose entry among the varying entries, or -1 if it is constant
  std::vector<Index> pose_column;   // each one's pose entry's column in y
  bool empty() const { return velocity.empty(); }
};

class IkSolver;
class IkStream;
namespace detail {
class WorkerPool;
}

// A frame's goals from row t of a path's arrays (the layout of
// IkSolver::solve_trajectory): targets[T, 3E] (three NaN: no position goal
// for that effector), weights[E], orientations[T, 4E] or empty (four NaN:
// no orientation goal), orientation_weights[E]. Fills goals[E] in place (no
// allocation once sized); the caller checks the arrays' shapes
// (check_path_goals).
void frame_goals(const MatrixRef& targets, Index t, const VectorRef& weights, const MatrixRef& orientations,
                 const VectorRef& orientation_weights, std::vector<IkGoal>& goals);
// std::invalid_argument unless the arrays are a path's goals for E effectors.
void check_path_goals(const MatrixRef& targets, const VectorRef& weights, const MatrixRef& orientations,
                      const VectorRef& orientation_weights, Index E);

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

class IkSolver {
 public:
  // effectors: names of the skeleton's effectors the goals refer to, in the
  // order targets are given. The model's pose layout must be the skeleton's.
  IkSolver(const ScaledGplvm& model, const Skeleton& skeleton, std::vector<std::string> effectors,
           IkOptions options = {});
  // The same over any pose prior (pose_prior.hpp): a hierarchical model's,
  // a blend of models'. The latent vector x of solve, paths and results is
  // then the prior's z. Dynamics and back constraints give starts only to
  // a FlatPrior's model.
  IkSolver(std::shared_ptr<const PosePrior> prior, const Skeleton& skeleton, std::vector<std::string> effectors,
           IkOptions options = {});

  // One pose for goals[E]; starts from (x0, y0) (the previous frame's
  // answer) and, besides the restarts, from the prior's mean when it is
  // active and from the back projection g(y0) when the model has back
  // constraints. The prior (see dynamics_prior) joins the objective.
  // previous[D]: the previous frame's solved pose, which fixes the velocity
  // columns of a model with velocities (see VelocityCoupling); null: free.
  IkResult solve(const std::vector<IkGoal>& goals, const VectorRef& x0, const VectorRef& y0, IkWorkspace& ws,
                 const LatentPrior& prior = {}, const Vector* previous = nullptr) const;

  // The pose the model gives at a fixed latent point x[q] that meets the
  // goals: the reduced formulation's projection of f(x) (no search over x);
  // previous as for solve.
  IkResult project(const std::vector<IkGoal>& goals, const VectorRef& x, IkWorkspace& ws,
                   const Vector* previous = nullptr) const;

  // The velocity columns' rule (empty without them).
  const VelocityCoupling& velocity_coupling() const { return velocity_; }
  // Sets y's velocity columns from its pose entries and previous[D] by the
  // rule (the varying ones; constant ones keep their value). Returns y.
  Vector with_velocities(const VectorRef& y, const VectorRef& previous) const;

  // The dynamics prior of the next frame given recent[p, q], the latest
  // solved latent points (row 0 the latest); inactive when the model has no
  // dynamics or fewer than `order` rows are given.
  LatentPrior dynamics_prior(const MatrixRef& recent) const;
  // The same into prior, with the caller's scratch (no allocation once sized).
  void dynamics_prior(const MatrixRef& recent, LatentPrior& prior, Vector& scratch) const;
  bool has_dynamics() const { return dynamics_ != nullptr; }
  int dynamics_order() const;

  // Targets[T, 3E] (frame t: effector e at columns 3e..3e+2; three NaN: no
  // position goal for e in that frame, which then needs an orientation
  // goal), weights[E] (0 = hard). Frame 0 starts from (x0, y0), each next frame from the
  // previous answer (temporal coherence, method.md section 4).
  // Optional orientations[T, 4E] (w, x, y, z per effector; empty: none; an
  // effector's four entries all NaN: no orientation goal for it in that
  // frame, so some effectors can be oriented and others not) with
  // orientation_weights[E] (0 = hard).
  TrajectoryResult solve_trajectory(const MatrixRef& targets, const VectorRef& weights, const VectorRef& x0,
                                    const VectorRef& y0, IkWorkspace& ws, const MatrixRef& orientations = Matrix(),
                                    const VectorRef& orientation_weights = Vector()) const;

  // Several trajectories on up to `threads` threads (0: hardware threads),
  // one workspace each; the same answers as solving them one by one.
  // orientations: empty (none), or one [T_i, 4E] matrix per trajectory.
  std::vector<TrajectoryResult> solve_trajectories(const std::vector<Matrix>& targets, const VectorRef& weights,
                                                   const VectorRef& x0, const VectorRef& y0,
                                                   unsigned threads = 0,
                                                   const std::vector<Matrix>& orientations = {},
                                                   const VectorRef& orientation_weights = Vector()) const;

  // The default start: the mean latent point of the trials' first frames and
  // its predicted pose (method.md section 4).
  Vector home_latent() const;
  Vector predicted_pose(const VectorRef& x) const;

  const PosePrior& prior() const { return *prior_; }
  Index num_candidates() const { return prior_->candidate_latent().rows(); }
  // The flat model (a FlatPrior's), or null.
  const ScaledGplvm* flat_model() const { return model_; }
  double objective_scale() const { return prior_->objective_scale(); }
  // [Q] z = latent_scales * x: the search's steps in kernel lengths.
  const Vector& latent_scales() const { return prior_->latent_scales(); }
  // Bounds on the varying pose entries: the training range widened by
  // itself; a Bounded root's entries within its own bounds (a Fixed root's
  // are set per frame, in the workspace).
  const Vector& pose_lower() const { return pose_lower_; }
  const Vector& pose_upper() const { return pose_upper_; }
  // The root's entries among the varying ones (indices into them).
  const std::vector<Index>& root_active() const { return root_active_; }
  const Skeleton& skeleton() const { return *skeleton_; }
  const std::vector<Index>& effectors() const { return effectors_; }
  const IkOptions& options() const { return options_; }
  // Length scale for tolerances: the longest effector chain's bone length sum.
  double scale() const { return scale_; }

 private:
  friend class IkWorkspace;
  friend class IkStream;
  // The constructor's parts, each in the file named after its concern: the
  // search's bounds on z and on the pose, with the data's (ik_bounds.cpp);
  // the reach stage's solver and bounds (ik_reach.cpp); the velocity
  // columns' rule (ik_velocity.cpp); the restart candidates (ik_search.cpp).
  void make_bounds();
  void make_reach();
  void make_velocity_coupling();
  void make_restart_candidates();
  void check_goals(const std::vector<IkGoal>& goals) const;
  void set_previous(IkWorkspace::Impl& w, const Vector* previous) const;
  IkResult solve_from(const std::vector<IkGoal>& goals, const VectorRef& x0, const VectorRef& y0,
                      IkWorkspace& ws) const;
  IkResult solve_reduced(const std::vector<IkGoal>& goals, const VectorRef& x0, IkWorkspace& ws) const;
  IkResult solve_joint(const std::vector<IkGoal>& goals, const VectorRef& x0, const VectorRef& y0,
                       IkWorkspace& ws) const;
  IkResult project_impl(const std::vector<IkGoal>& goals, const VectorRef& x, IkWorkspace::Impl& w) const;
  // A best answer that misses a hard goal, carried to the goals by damped
  // least squares (status Reached) where the body can meet them.
  void reach(const std::vector<IkGoal>& goals, const Vector& y0, IkResult& best, IkWorkspace::Impl& w) const;
  // The frame's bounds into the workspace: the solver's, with a Fixed root's
  // entries at y0's values.
  void frame_bounds(const VectorRef& y0, IkWorkspace::Impl& w) const;
  // Goals met first, then the lower objective (or, both unmet, the smaller
  // error: the larger of the position error over the scale and the angle).
  bool better(const IkResult& a, const IkResult& b) const;
  // Restart candidates: the prior's seeds (the training points of a dense
  // model, the inducing points and their predicted poses of a sparse one).
  Matrix train_effectors_;   // [C, 3E] effector positions of the candidates' poses
  std::shared_ptr<const DynamicsPredictor> dynamics_;  // null without dynamics
  std::shared_ptr<const DlsSolver> reach_;  // classical IK for goals beyond the pose bounds (see reach)

  std::shared_ptr<const PosePrior> prior_;
  const ScaledGplvm* model_;  // the FlatPrior's model, or null
  const Skeleton* skeleton_;
  std::vector<Index> effectors_;
  IkOptions options_;
  Vector y_fixed_;           // [D] the constant columns at their values
  Vector lower_, upper_;     // bounds on z = [x, u], u the whitened varying pose entries
  double scale_ = 1.0;
  Vector pose_lower_, pose_upper_;
  // Where a reach may put the root translation columns (see reach_margin):
  // [3 R] for the skeleton's translated joints, in pose units.
  Vector reach_lower_, reach_upper_;
  Vector reach_home_;  // [D] the home pose, f(home_latent()): a reach's last start
  std::vector<Index> root_active_;  // the root's varying entries (indices into the varying ones)
  // The pose columns a Bounded or Fixed root or the joint limits box in (a
  // reach keeps to the box): (column in y, its varying entry or -1 for a
  // constant one, kept at its value).
  std::vector<std::pair<Index, Index>> boxed_columns_;
  VelocityCoupling velocity_;
};

// Frame-by-frame IK for hosts that get one target per frame: it keeps the
// warm start (the previous answer) and, for a model with dynamics, the
// recent latent points inside. step() over a path gives exactly what
// solve_trajectory gives on it. Owns its workspace: one stream per thread.
class IkStream {
 public:
  explicit IkStream(const IkSolver& solver);  // starts at home
  IkStream(const IkSolver& solver, const VectorRef& x0, const VectorRef& y0);
  IkStream(const IkStream&) = delete;
  IkStream& operator=(const IkStream&) = delete;

  // The next frame (goals[E] as IkSolver::solve takes them).
  IkResult step(const std::vector<IkGoal>& goals);
  // The next T frames, targets[T, 3E] etc. as IkSolver::solve_trajectory
  // takes them, continuing from where the stream is.
  TrajectoryResult steps(const MatrixRef& targets, const VectorRef& weights, const MatrixRef& orientations = Matrix(),
                         const VectorRef& orientation_weights = Vector());
  // Back to the start it was made with (or a new one), forgetting the path.
  void reset();
  void reset(const VectorRef& x0, const VectorRef& y0);

  Index frames() const { return frames_; }
  const Vector& x() const { return x_; }  // the last answer (or the start)
  const Vector& y() const { return y_; }

 private:
  friend class IkSolver;
  IkStream(const IkSolver& solver, const VectorRef& x0, const VectorRef& y0, IkWorkspace* ws);
  const IkSolver* solver_;
  std::unique_ptr<IkWorkspace> own_;  // null when the caller lends a workspace
  IkWorkspace* ws_;
  Vector x0_, y0_, x_, y_;
  Matrix recent_;  // [p, q] the last solved latent points, latest first
  LatentPrior prior_;  // the next frame's dynamics prior, and its scratch
  Vector scratch_;
  Index frames_ = 0;
};

// K avatars stepped together, for hosts with several characters a frame:
// each avatar is an IkStream of its own (its warm start, recent frames and
// workspace), and a step spreads the avatars over threads that wait between
// frames (no thread is started per frame). Each avatar's answers equal its
// stream stepped alone, exactly, whatever the thread count.
class IkStreams {
 public:
  // K streams at home (or at (x0, y0)); threads 0: the hardware's.
  IkStreams(const IkSolver& solver, Index K, unsigned threads = 0);
  IkStreams(const IkSolver& solver, Index K, const VectorRef& x0, const VectorRef& y0, unsigned threads = 0);
  ~IkStreams();
  IkStreams(const IkStreams&) = delete;
  IkStreams& operator=(const IkStreams&) = delete;

  // The next frame of every avatar: row k of targets[K, 3E] and of
  // orientations[K, 4E] (or empty) are avatar k's goals, weights as
  // IkSolver::solve_trajectory takes them; results[k] its answer (resized to K).
  void step(const MatrixRef& targets, const VectorRef& weights, const MatrixRef& orientations,
            const VectorRef& orientation_weights, std::vector<IkResult>& results);
  // Every avatar back to its start, forgetting its path.
  void reset();

  Index size() const { return static_cast<Index>(streams_.size()); }
  IkStream& operator[](Index k) { return *streams_[static_cast<size_t>(k)]; }
  unsigned threads() const;
  void set_threads(unsigned threads);  // 0: the hardware's

 private:
  const IkSolver* solver_;
  std::vector<std::unique_ptr<IkStream>> streams_;
  std::vector<std::vector<IkGoal>> goals_;  // [K][E], reused every step
  std::unique_ptr<detail::WorkerPool> pool_;
};

}  // namespace gplvm_ik
