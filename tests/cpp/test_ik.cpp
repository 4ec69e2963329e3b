#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "finite_diff.hpp"
#include "gplvm_ik/ik.hpp"
#include "test_util.hpp"

using namespace gplvm_ik;

namespace {

// A 3-joint planar-ish arm and a model on poses along a 1-D family of it.
struct Fixture {
  Skeleton skeleton;
  ScaledGplvm model;
};

Fixture make_fixture() {
  Skeleton s = test::arm();
  const Index n = 30;
  Matrix Y(n, s.feature_dim()), X(n, 2);
  for (Index i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / static_cast<double>(n - 1);
    Y.row(i) << 0.01 * t, 0.0, 0.02 * t * t, std::cos(0.4 * t), std::sin(0.4 * t), 0.05 * t, 0.0,
        std::cos(0.6 * t), 0.1 * t, 0.0, std::sin(0.6 * t), std::cos(0.2 * t), 0.0, 0.03 * t, std::sin(0.2 * t);
    X.row(i) << 2 * t - 1, 0.3 * std::sin(3 * t);
  }
  Vector w = Vector::Ones(s.feature_dim());
  return {s, ScaledGplvm(Y, X, {1.0, 500.0, 2.0}, w)};
}

// The tip's true positions [T, 3] and orientations [T, 4] at training poses
// first, first + stride, ...: goals that some pose meets exactly.
struct PathGoals {
  Matrix targets, orientations;
};

PathGoals true_goals(const Fixture& f, Index T, Index stride, Index first) {
  SkeletonWorkspace sw(f.skeleton);
  PathGoals g{Matrix(T, 3), Matrix(T, 4)};
  for (Index t = 0; t < T; ++t) {
    const Vector y = f.model.Y().row(stride * t + first).transpose();
    g.targets.row(t) = f.skeleton.effector_position(y, 0, sw).transpose();
    const Eigen::Quaterniond q(sw.rotation[2]);
    g.orientations.row(t) << q.w(), q.x(), q.y(), q.z();
  }
  return g;
}

}  // namespace

TEST(PoseLikelihood, GradientMatchesCentralDifferences) {
  Fixture f = make_fixture();
  const PoseLikelihood like(f.model);
  PoseLikelihood::Workspace ws(like);
  std::mt19937_64 rng(21);
  const Index q = like.latent_dim(), da = like.active_dim();
  for (int trial = 0; trial < 10; ++trial) {
    Vector z(q + da);
    z.head(q) = test::random_matrix(q, 1, rng, 0.7);
    const Index i = trial * 3;
    for (Index k = 0; k < da; ++k) z[q + k] = f.model.Y()(i, like.active()[static_cast<size_t>(k)]);
    z.tail(da) += test::random_matrix(da, 1, rng, 0.05);
    Vector gx(q), gy(da);
    like.value_and_gradient(z.head(q), z.tail(da), ws, gx, gy);
    Vector analytic(q + da);
    analytic << gx, gy;
    // A step of 1e-5 (about the cube root of the machine epsilon): at 1e-6 the
    // value's rounding outweighs the truncation where L_IK is steep (trial 5,
    // |gradient| 554: relative errors 1e-7 at h = 1e-5, 1.7e-6 at 1e-6 and
    // 8e-6 at 1e-7 on one CPU: rounding, not a wrong gradient).
    const Vector numeric = test::central_gradient(
        [&](const Vector& v) { return like.value(v.head(q), v.tail(da), ws); }, z, 1e-5);
    EXPECT_LT(test::relative_error(analytic, numeric), 1e-6) << "trial " << trial;
  }
}

TEST(PoseLikelihood, MatchesThePredictiveDensity) {
  Fixture f = make_fixture();
  const PoseLikelihood like(f.model);
  PoseLikelihood::Workspace ws(like);
  const Matrix Xn = (Matrix(1, 2) << 0.1, -0.2).finished();
  const Prediction p = f.model.predict(Xn);
  const auto& act = like.active();
  Vector y(like.active_dim());
  for (Index k = 0; k < like.active_dim(); ++k) y[k] = p.mean(0, act[static_cast<size_t>(k)]) + 0.01;
  // |W (y - f)|^2 / (2 s2) + Da/2 ln s2 + |x|^2 / 2 with W = I here.
  const double s2 = p.variance[0];
  const double da = static_cast<double>(like.active_dim());
  const double expected = da * 1e-4 / (2 * s2) + 0.5 * da * std::log(s2) +
                          0.5 * Xn.squaredNorm();
  EXPECT_NEAR(like.value(Xn.row(0).transpose(), y, ws), expected, 1e-9 * std::abs(expected));
}

TEST(IkSolver, MeetsReachableTargetsAndFlagsUnreachableOnes) {
  Fixture f = make_fixture();
  IkSolver solver(f.model, f.skeleton, {"tip"});
  IkWorkspace ws(solver);
  const Vector x0 = solver.home_latent(), y0 = solver.predicted_pose(x0);
  const Eigen::Vector3d reachable = f.skeleton.effector_positions(f.model.Y().row(12), 0).row(0).transpose();
  IkResult r = solver.solve({{reachable, 0.0}}, x0, y0, ws);
  EXPECT_NE(r.status, IkStatus::Infeasible);
  EXPECT_LT(r.error, 1e-6);
  r = solver.solve({{Eigen::Vector3d(5.0, 0, 0), 0.0}}, x0, y0, ws);
  EXPECT_EQ(r.status, IkStatus::Infeasible);
  EXPECT_GT(r.error, 4.0);
  EXPECT_TRUE(r.y.allFinite());
  // Only moving the root 4.4 m meets it, which the reach margin (half the
  // arm) refuses; a margin of 100 arms lets the root fly there.
  IkOptions loose;
  loose.reach_margin = 100;
  const IkSolver flying(f.model, f.skeleton, {"tip"}, loose);
  IkWorkspace wf(flying);
  const IkResult flown = flying.solve({{Eigen::Vector3d(5.0, 0, 0), 0.0}}, x0, y0, wf);
  EXPECT_EQ(flown.status, IkStatus::Reached);
  EXPECT_GT(flown.y.head(3).norm(), 4.0);
  // A soft goal pulls toward the target without an equality.
  r = solver.solve({{Eigen::Vector3d(5.0, 0, 0), 10.0}}, x0, y0, ws);
  EXPECT_NE(r.status, IkStatus::Infeasible);
  EXPECT_THROW(solver.solve({{Eigen::Vector3d(NAN, 0, 0), 0.0}}, x0, y0, ws), std::invalid_argument);
  EXPECT_THROW(solver.solve({}, x0, y0, ws), std::invalid_argument);
  IkOptions bad;
  bad.reach_margin = -1;
  EXPECT_THROW(IkSolver(f.model, f.skeleton, {"tip"}, bad), std::invalid_argument);
  bad.reach_margin = NAN;
  EXPECT_THROW(IkSolver(f.model, f.skeleton, {"tip"}, bad), std::invalid_argument);
}

TEST(IkSolver, AGoalBeyondThePoseBoundsThatClassicalIkMeetsIsReached) {
  // The base turned 1.2 rad about z: far outside the training family, whose
  // base turns by at most 0.4 rad about x, so beyond the search's pose
  // bounds (the training range widened by itself), and within the arm's
  // reach, which DLS meets.
  Fixture f = make_fixture();
  Vector far = f.model.Y().row(15).transpose();
  far.segment<4>(3) << std::cos(0.6), 0.0, 0.0, std::sin(0.6);
  const Eigen::Vector3d target = f.skeleton.effector_positions(far.transpose(), 0).row(0).transpose();
  const DlsSolver dls(f.skeleton, f.model.mean(), {"tip"});
  SkeletonWorkspace sw(f.skeleton);
  const IkResult classical = dls.solve(target.transpose(), f.model.mean(), sw);
  ASSERT_NE(classical.status, IkStatus::Infeasible);
  for (const IkFormulation form : {IkFormulation::Reduced, IkFormulation::Joint}) {
    IkOptions o;
    o.formulation = form;
    IkSolver solver(f.model, f.skeleton, {"tip"}, o);
    IkWorkspace ws(solver);
    const Vector x0 = solver.home_latent(), y0 = solver.predicted_pose(x0);
    const IkResult r = solver.solve({{target, 0.0}}, x0, y0, ws);
    EXPECT_EQ(r.status, IkStatus::Reached) << to_string(r.status);
    EXPECT_LT(r.error, 1e-5 * solver.scale());
    const double met = (f.skeleton.effector_positions(r.y.transpose(), 0).row(0).transpose() - target).norm();
    EXPECT_LT(met, 1e-5 * solver.scale());  // measured on the pose returned
    EXPECT_TRUE(std::isfinite(r.objective));
    // A training pose's goal is met; the reduced search meets it itself
    // (the joint one's SLSQP ends short of it from home on this arm, which
    // the classical step then finishes).
    const Eigen::Vector3d inside = f.skeleton.effector_positions(f.model.Y().row(12), 0).row(0).transpose();
    const IkResult in = solver.solve({{inside, 0.0}}, x0, y0, ws);
    EXPECT_NE(in.status, IkStatus::Infeasible);
    EXPECT_LT(in.error, 1e-5 * solver.scale());
    if (form == IkFormulation::Reduced) {
      EXPECT_NE(in.status, IkStatus::Reached);
    }
  }
}

TEST(IkSolver, ABoundedOrFixedRootAndJointLimitsHoldInBothFormulations) {
  // The far target of MeetsReachableTargetsAndFlagsUnreachableOnes: met
  // free only by moving the root 4.4 m (with a loose reach margin).
  // Bounded, the root stays within its training range widened by 10% and
  // the pad; fixed, at y0's; with the limits every joint within its range
  // widened by 10%; the frame is missed.
  Fixture f = make_fixture();
  const Matrix& Y = f.model.Y();
  for (const IkFormulation form : {IkFormulation::Reduced, IkFormulation::Joint})
    for (const RootMode mode : {RootMode::Bounded, RootMode::Fixed}) {
      IkOptions o;
      o.formulation = form;
      o.root = mode;
      o.root_pad = 0.05;
      o.joint_limits = true;
      o.reach_margin = 100;  // so only the bounds keep the root home
      IkSolver solver(f.model, f.skeleton, {"tip"}, o);
      IkWorkspace ws(solver);
      const Vector x0 = solver.home_latent(), y0 = solver.predicted_pose(x0);
      const IkResult r = solver.solve({{Eigen::Vector3d(5.0, 0, 0), 0.0}}, x0, y0, ws);
      EXPECT_EQ(r.status, IkStatus::Infeasible) << to_string(r.status);
      for (Index c = 0; c < f.skeleton.feature_dim(); ++c) {
        const double lo = Y.col(c).minCoeff(), hi = Y.col(c).maxCoeff();
        const double pad = 0.1 * (hi - lo) + (c < 3 ? 0.05 : 0.0) + 1e-12;
        if (mode == RootMode::Fixed && c < 7) {
          EXPECT_NEAR(r.y[c], y0[c], 1e-12) << c;
        } else {
          EXPECT_GE(r.y[c], lo - pad) << c;
          EXPECT_LE(r.y[c], hi + pad) << c;
        }
      }
      // Free of bounds the same solver's root flies to the target.
      IkOptions free = o;
      free.root = RootMode::Free;
      free.joint_limits = false;
      const IkSolver flying(f.model, f.skeleton, {"tip"}, free);
      IkWorkspace wf(flying);
      EXPECT_GT(flying.solve({{Eigen::Vector3d(5.0, 0, 0), 0.0}}, x0, y0, wf).y.head(3).norm(), 4.0);
    }
  IkOptions bad;
  bad.limit_margin = -0.5;
  EXPECT_THROW(IkSolver(f.model, f.skeleton, {"tip"}, bad), std::invalid_argument);
  bad = IkOptions();
  bad.root_margin = NAN;
  EXPECT_THROW(IkSolver(f.model, f.skeleton, {"tip"}, bad), std::invalid_argument);
  EXPECT_EQ(root_mode_from_string("bounded"), RootMode::Bounded);
  EXPECT_THROW(root_mode_from_string("floating"), std::invalid_argument);
}

TEST(DlsSolver, KeepsEveryStepInItsBox) {
  Fixture f = make_fixture();
  DlsSolver::Options o;
  const Index D = f.skeleton.feature_dim();
  o.lower = Vector::Constant(D, -std::numeric_limits<double>::infinity());
  o.upper = Vector::Constant(D, std::numeric_limits<double>::infinity());
  o.lower.head(3).setConstant(-0.1);
  o.upper.head(3).setConstant(0.1);
  const DlsSolver dls(f.skeleton, f.model.mean(), {"tip"}, o);
  SkeletonWorkspace sw(f.skeleton);
  const IkResult r = dls.solve(Eigen::RowVector3d(5.0, 0, 0), f.model.mean(), sw);
  EXPECT_EQ(r.status, IkStatus::Infeasible);
  EXPECT_LE(r.y.head(3).cwiseAbs().maxCoeff(), 0.1 + 1e-15);
  const DlsSolver unboxed(f.skeleton, f.model.mean(), {"tip"});
  EXPECT_NE(unboxed.solve(Eigen::RowVector3d(5.0, 0, 0), f.model.mean(), sw).status, IkStatus::Infeasible);
  DlsSolver::Options wrong = o;
  wrong.lower = Vector::Zero(3);
  EXPECT_THROW(DlsSolver(f.skeleton, f.model.mean(), {"tip"}, wrong), std::invalid_argument);
  wrong = o;
  wrong.lower[5] = 1.0;
  wrong.upper[5] = 0.0;
  EXPECT_THROW(DlsSolver(f.skeleton, f.model.mean(), {"tip"}, wrong), std::invalid_argument);
  wrong = o;
  wrong.lower[4] = NAN;
  EXPECT_THROW(DlsSolver(f.skeleton, f.model.mean(), {"tip"}, wrong), std::invalid_argument);
}

TEST(IkSolver, MeetsOrientationGoalsInBothFormulations) {
  Fixture f = make_fixture();
  for (IkFormulation form : {IkFormulation::Reduced, IkFormulation::Joint}) {
    IkOptions o;
    o.formulation = form;
    o.restarts = 0;
    IkSolver solver(f.model, f.skeleton, {"tip"}, o);
    IkWorkspace ws(solver);
    // Position and orientation of a training pose's hand: reachable together.
    const Vector y_true = f.model.Y().row(17).transpose();
    SkeletonWorkspace sw(f.skeleton);
    IkGoal g;
    g.target = f.skeleton.effector_position(y_true, 0, sw);
    g.has_orientation = true;
    g.orientation = Eigen::Quaterniond(sw.rotation[2]);
    const Vector x0 = f.model.X().row(12).transpose(), y0 = f.model.Y().row(12).transpose();
    const IkResult r = solver.solve({g}, x0, y0, ws);
    EXPECT_NE(r.status, IkStatus::Infeasible) << static_cast<int>(form);
    EXPECT_LT(r.error, 1e-6);
    EXPECT_LT(r.orientation_error, 1e-5);
    // Without the orientation goal the hand is free to turn.
    IkGoal p = g;
    p.has_orientation = false;
    const IkResult free = solver.solve({p}, x0, y0, ws);
    EXPECT_LT(free.error, 1e-6);
    EXPECT_LE(free.objective, r.objective + 1e-6 * std::abs(r.objective) + 1e-6);  // fewer goals: no worse
  }
}

TEST(IkStream, StepsGiveWhatSolveTrajectoryGivesAndResetStartsOver) {
  Fixture f = make_fixture();
  IkSolver solver(f.model, f.skeleton, {"tip"});
  const Matrix targets = f.skeleton.effector_positions(f.model.Y().middleRows(3, 20), 0);
  IkWorkspace ws(solver);
  const Vector x0 = solver.home_latent(), y0 = solver.predicted_pose(x0);
  const TrajectoryResult path = solver.solve_trajectory(targets, Vector::Zero(1), x0, y0, ws);
  IkStream stream(solver);
  for (int pass = 0; pass < 2; ++pass) {
    for (Index t = 0; t < targets.rows(); ++t) {
      const IkResult r = stream.step({{targets.row(t).transpose(), 0.0}});
      EXPECT_EQ(r.x, path.X.row(t).transpose()) << t;
      EXPECT_EQ(r.y, path.Y.row(t).transpose()) << t;
    }
    EXPECT_EQ(stream.frames(), targets.rows());
    stream.reset();
    EXPECT_EQ(stream.frames(), 0);
    EXPECT_EQ(stream.x(), x0);
  }
  EXPECT_THROW(stream.reset(Vector::Zero(3), y0), std::invalid_argument);
}

TEST(IkSolver, AZeroBudgetReturnsTheWarmStartProjectedOntoTheGoal) {
  Fixture f = make_fixture();
  IkOptions o;
  o.max_seconds = 0.0;
  IkSolver budget(f.model, f.skeleton, {"tip"}, o), free(f.model, f.skeleton, {"tip"});
  IkWorkspace wb(budget), wf(free);
  const Vector x0 = f.model.X().row(10).transpose(), y0 = f.model.Y().row(10).transpose();
  const Eigen::Vector3d target = f.skeleton.effector_positions(f.model.Y().row(12), 0).row(0).transpose();
  const IkResult r = budget.solve({{target, 0.0}}, x0, y0, wb);
  EXPECT_EQ(r.status, IkStatus::Deadline);
  EXPECT_LT(r.error, 1e-6);
  const IkResult p = free.project({{target, 0.0}}, x0, wf);
  EXPECT_EQ(r.x, x0);
  EXPECT_EQ(r.y, p.y);
  // Without a budget the search moves on from there.
  const IkResult s = free.solve({{target, 0.0}}, x0, y0, wf);
  EXPECT_NE(s.status, IkStatus::Deadline);
  EXPECT_LE(s.objective, r.objective + 1e-9);
}

TEST(DlsSolver, MeetsPositionAndOrientationGoals) {
  Fixture f = make_fixture();
  const Vector home = f.model.Y().row(0).transpose();
  const DlsSolver dls(f.skeleton, home, {"tip"});
  const Index T = 5;
  const auto [targets, orientations] = true_goals(f, T, 5, 3);
  const TrajectoryResult with = dls.solve_trajectory(targets, Matrix(), orientations);
  const Matrix Q = f.skeleton.effector_orientations(with.Y, 0);
  for (Index t = 0; t < T; ++t) {
    EXPECT_NE(with.statuses[static_cast<size_t>(t)], IkStatus::Infeasible);
    EXPECT_LT(with.errors[t], 1e-7);
    EXPECT_LT(with.orientation_errors[t], 1e-6);
    // The reported angle is the true one: FK's orientation against the goal.
    const double dot = std::abs(Q.row(t).dot(orientations.row(t)));
    EXPECT_LT(2 * std::acos(std::min(1.0, dot)), 1e-5);
  }
  // A frame whose orientation is four NaN has no orientation goal: the
  // answer is the position-only one for that frame.
  Matrix some = orientations;
  some.row(2).setConstant(std::numeric_limits<double>::quiet_NaN());
  const TrajectoryResult partial = dls.solve_trajectory(targets.topRows(3), Matrix(), some.topRows(3));
  const TrajectoryResult free = dls.solve_trajectory(targets.topRows(3));
  EXPECT_EQ(partial.orientation_errors[2], 0.0);
  EXPECT_LT((partial.Y.row(0) - with.Y.row(0)).norm(), 1e-9);
  EXPECT_GT((free.Y.row(0) - with.Y.row(0)).norm(), 1e-6);  // the goal changed the answer
  Matrix bad = orientations;
  bad(1, 2) = std::numeric_limits<double>::quiet_NaN();  // one NaN of four: an error, not "no goal"
  EXPECT_THROW(dls.solve_trajectory(targets, Matrix(), bad), std::invalid_argument);
  bad = orientations;
  bad.row(1) *= 2.0;  // not a unit quaternion
  EXPECT_THROW(dls.solve_trajectory(targets, Matrix(), bad), std::invalid_argument);
}

TEST(IkStream, AnOrientationRowOfNanIsNoOrientationGoal) {
  Fixture f = make_fixture();
  IkOptions o;
  o.restarts = 0;
  const IkSolver solver(f.model, f.skeleton, {"tip"}, o);
  const Index T = 4;
  const auto [targets, orientations] = true_goals(f, T, 6, 2);
  const Vector w = Vector::Zero(1), ow = Vector::Zero(1);
  const Vector x0 = solver.home_latent(), y0 = solver.predicted_pose(x0);
  IkWorkspace ws(solver);
  Matrix none = orientations;
  none.setConstant(std::numeric_limits<double>::quiet_NaN());
  const TrajectoryResult a = solver.solve_trajectory(targets, w, x0, y0, ws, none, ow);
  const TrajectoryResult b = solver.solve_trajectory(targets, w, x0, y0, ws);
  EXPECT_EQ(a.Y, b.Y);
  EXPECT_EQ(a.X, b.X);
  const TrajectoryResult c = solver.solve_trajectory(targets, w, x0, y0, ws, orientations, ow);
  for (Index t = 0; t < T; ++t) EXPECT_LT(c.orientation_errors[t], 1e-5);
  // solve_trajectories with orientations per path gives the same frames.
  const auto many = solver.solve_trajectories({targets, targets}, w, x0, y0, 2, {orientations, Matrix()}, ow);
  EXPECT_EQ(many[0].Y, c.Y);
  EXPECT_EQ(many[1].Y, b.Y);
  EXPECT_THROW(solver.solve_trajectories({targets}, w, x0, y0, 1, {orientations, orientations}, ow),
               std::invalid_argument);
}

TEST(IkStream, ATargetOfNanIsNoPositionGoal) {
  Fixture f = make_fixture();
  IkOptions o;
  o.restarts = 0;
  const IkSolver solver(f.model, f.skeleton, {"tip"}, o);
  const Index T = 3;
  const Matrix orientations = true_goals(f, T, 7, 4).orientations;
  const Matrix targets = Matrix::Constant(T, 3, std::numeric_limits<double>::quiet_NaN());
  const Vector w = Vector::Zero(1), ow = Vector::Zero(1);
  const Vector x0 = solver.home_latent(), y0 = solver.predicted_pose(x0);
  IkWorkspace ws(solver);
  // Only the orientation is a goal: it is met, and the position is free.
  const TrajectoryResult r = solver.solve_trajectory(targets, w, x0, y0, ws, orientations, ow);
  const Matrix Q = f.skeleton.effector_orientations(r.Y, 0);
  for (Index t = 0; t < T; ++t) {
    EXPECT_NE(r.statuses[static_cast<size_t>(t)], IkStatus::Infeasible);
    EXPECT_LT(2 * std::acos(std::min(1.0, std::abs(Q.row(t).dot(orientations.row(t))))), 1e-5);
    EXPECT_EQ(r.errors[t], 0.0);  // no position goal to miss
  }
  // DLS likewise.
  const DlsSolver dls(f.skeleton, f.model.Y().row(0).transpose(), {"tip"});
  const TrajectoryResult d = dls.solve_trajectory(targets, Matrix(), orientations);
  for (Index t = 0; t < T; ++t) EXPECT_LT(d.orientation_errors[t], 1e-6);
  // Neither a position nor an orientation: an error, as is a partly NaN target.
  EXPECT_THROW(solver.solve_trajectory(targets, w, x0, y0, ws), std::invalid_argument);
  Matrix partly = targets;
  partly(1, 0) = 0.1;
  EXPECT_THROW(solver.solve_trajectory(partly, w, x0, y0, ws, orientations, ow), std::invalid_argument);
  EXPECT_THROW(dls.solve_trajectory(partly, Matrix(), orientations), std::invalid_argument);
}

TEST(IkStreams, EachAvatarGetsWhatItsOwnStreamGivesOnAnyThreadCount) {
  // Four avatars on four different paths (training tips, each shifted a
  // little), stepped together on 1, 2 and 3 threads: every answer is the
  // one its own IkStream gives, bit for bit.
  Fixture f = make_fixture();
  const IkSolver solver(f.model, f.skeleton, {"tip"});
  const Index K = 4, T = 6;
  std::vector<Matrix> paths;
  for (Index k = 0; k < K; ++k) {
    Matrix p = true_goals(f, T, 3, k).targets;
    p.col(1).array() += 0.01 * static_cast<double>(k);
    paths.push_back(p);
  }
  std::vector<TrajectoryResult> alone;
  for (Index k = 0; k < K; ++k) {
    IkStream s(solver);
    alone.push_back(s.steps(paths[static_cast<size_t>(k)], Vector::Zero(1)));
  }
  for (unsigned threads : {1u, 2u, 3u}) {
    IkStreams streams(solver, K, threads);
    EXPECT_EQ(streams.threads(), threads);
    std::vector<IkResult> results;
    for (int pass = 0; pass < 2; ++pass) {  // the second after reset(): the same again
      for (Index t = 0; t < T; ++t) {
        Matrix frame(K, 3);
        for (Index k = 0; k < K; ++k) frame.row(k) = paths[static_cast<size_t>(k)].row(t);
        streams.step(frame, Vector::Zero(1), Matrix(), Vector(), results);
        ASSERT_EQ(results.size(), static_cast<size_t>(K));
        for (Index k = 0; k < K; ++k) {
          const TrajectoryResult& a = alone[static_cast<size_t>(k)];
          EXPECT_EQ(results[static_cast<size_t>(k)].x, a.X.row(t).transpose()) << threads << " " << k << " " << t;
          EXPECT_EQ(results[static_cast<size_t>(k)].y, a.Y.row(t).transpose());
          EXPECT_EQ(results[static_cast<size_t>(k)].status, a.statuses[static_cast<size_t>(t)]);
        }
      }
      EXPECT_EQ(streams[0].frames(), T);
      streams.reset();
      EXPECT_EQ(streams[0].frames(), 0);
    }
  }
}

TEST(IkStreams, BadShapesAndCountsAreRefusedNamingWhat) {
  Fixture f = make_fixture();
  const IkSolver solver(f.model, f.skeleton, {"tip"});
  EXPECT_THROW(IkStreams(solver, 0), std::invalid_argument);
  IkStreams streams(solver, 2, 2);
  std::vector<IkResult> results;
  try {
    streams.step(Matrix::Zero(3, 3), Vector::Zero(1), Matrix(), Vector(), results);
    FAIL() << "three rows for two avatars";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("one row per avatar"), std::string::npos) << e.what();
  }
  EXPECT_THROW(streams.step(Matrix::Zero(2, 6), Vector::Zero(1), Matrix(), Vector(), results), std::invalid_argument);
  Matrix nan = Matrix::Zero(2, 3);
  nan(1, 0) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(streams.step(nan, Vector::Zero(1), Matrix(), Vector(), results), std::invalid_argument);
  // A failed step changes no avatar; the next good one still runs on both threads.
  const Matrix good = true_goals(f, 2, 5, 0).targets;
  streams.step(good, Vector::Zero(1), Matrix(), Vector(), results);
  EXPECT_EQ(streams[1].frames(), 1);
  EXPECT_LT(results[1].error, 1e-6);
}
