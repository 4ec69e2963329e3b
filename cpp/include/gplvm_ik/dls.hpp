#pragma once
// The classical IK baseline (damped least squares), no learned prior.
#include <string>
#include <vector>

#include "gplvm_ik/ik_result.hpp"
#include "gplvm_ik/skeleton.hpp"

namespace gplvm_ik {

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
    // A box on the pose entries, [D] each (empty: none; +-infinity: that
    // side free): every step is clamped into it, so a bounded root stays
    // within its bounds and a fixed one (lower = upper) where it is.
    Vector lower, upper;
  };
  DlsSolver(const Skeleton& skeleton, const VectorRef& home_pose, std::vector<std::string> effectors,
            Options options);
  DlsSolver(const Skeleton& skeleton, const VectorRef& home_pose, std::vector<std::string> effectors);

  // Targets[T, 3E] (three NaN: no position goal for that effector and
  // frame); each frame starts from the previous answer (frame 0 from home)
  // and converges to the least-change solution from home.
  TrajectoryResult solve_trajectory(const MatrixRef& targets) const;
  // The same with a reference pose per frame, homes[T, D] (empty: home):
  // frame t starts from homes row t and converges to the least change from
  // it (the nearest-pose lookup baseline: homes are looked-up training
  // poses). Optional orientation goals, orientations[T, 4E] (w, x, y, z of
  // each effector's frame in the world; a row's four entries of an effector
  // all NaN: no orientation goal for it that frame), met like the
  // positions: orientation rows join the damped least-squares system.
  TrajectoryResult solve_trajectory(const MatrixRef& targets, const MatrixRef& homes,
                                    const MatrixRef& orientations = Matrix()) const;
  IkResult solve(const MatrixRef& targets_row, const VectorRef& y0, SkeletonWorkspace& ws) const;
  // One frame from y0 toward the least change from `home` [D];
  // orientations_row [1, 4E] or empty.
  IkResult solve(const MatrixRef& targets_row, const VectorRef& y0, const VectorRef& home, SkeletonWorkspace& ws,
                 const MatrixRef& orientations_row = Matrix()) const;
  // The same within the box lower[D], upper[D] instead of Options' (the
  // learned IK's reach, whose root box changes per frame).
  IkResult solve_within(const MatrixRef& targets_row, const VectorRef& y0, const VectorRef& home,
                        SkeletonWorkspace& ws, const MatrixRef& orientations_row, const VectorRef& lower,
                        const VectorRef& upper) const;

 private:
  const Skeleton* skeleton_;
  Vector home_;
  std::vector<Index> effectors_;
  Options options_;
  double scale_ = 1.0;
};

}  // namespace gplvm_ik
