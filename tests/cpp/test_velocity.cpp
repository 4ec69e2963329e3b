// Velocity columns: the skeleton's layout and files, and IK's rule that at
// a path's frame after the first they are fps (y - y_prev) of the pose.
#include <gtest/gtest.h>

#include <random>

#include "finite_diff.hpp"
#include "gplvm_ik/ik.hpp"
#include "test_util.hpp"

using namespace gplvm_ik;

namespace {

constexpr double kFps = 25.0;

Skeleton arm(double fps) {
  Matrix offsets(3, 3);
  offsets << 0, 0, 0, 0, 0.3, 0, 0, 0.25, 0;
  Matrix fixed = Matrix::Zero(3, 4);
  fixed.col(0).setOnes();
  return Skeleton({"base", "elbow", "wrist"}, {-1, 0, 1}, offsets, fixed, {0}, {0, 1, 2},
                  {{"tip", 2, Eigen::Vector3d(0, 0.1, 0)}}, fps);
}

// Poses along a 1-D family of the arm at kFps, each with its velocity
// (backward differences; the first frame takes the second's), and a model.
struct Fixture {
  Skeleton skeleton;
  ScaledGplvm model;
};

Fixture make_fixture() {
  Skeleton s = arm(kFps);
  const Index n = 30, P = s.pose_dim();
  Matrix Y(n, s.feature_dim()), X(n, 2);
  for (Index i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / static_cast<double>(n - 1);
    Y.row(i).head(P) << 0.01 * t, 0.0, 0.02 * t * t, std::cos(0.4 * t), std::sin(0.4 * t), 0.05 * t, 0.0,
        std::cos(0.6 * t), 0.1 * t, 0.0, std::sin(0.6 * t), std::cos(0.2 * t), 0.0, 0.03 * t, std::sin(0.2 * t);
    X.row(i) << 2 * t - 1, 0.3 * std::sin(3 * t);
  }
  for (Index i = 1; i < n; ++i) Y.row(i).tail(P) = kFps * (Y.row(i).head(P) - Y.row(i - 1).head(P));
  Y.row(0).tail(P) = Y.row(1).tail(P);
  return {s, ScaledGplvm(Y, X, {1.0, 500.0, 2.0}, Vector::Ones(s.feature_dim()))};
}

// The largest |y_v - fps (y_p - prev_p)| over the model's varying velocity entries.
double velocity_residual(const IkSolver& solver, const Vector& y, const Vector& prev) {
  const VelocityCoupling& c = solver.velocity_coupling();
  double worst = 0;
  for (size_t i = 0; i < c.velocity.size(); ++i) {
    const Index v = solver.prior().active()[static_cast<size_t>(c.velocity[i])], p = c.pose_column[i];
    worst = std::max(worst, std::abs(y[v] - c.fps * (y[p] - prev[p])));
  }
  return worst;
}

Vector varying(const IkSolver& solver, const Vector& y) {
  const auto& active = solver.prior().active();
  Vector out(static_cast<Index>(active.size()));
  for (size_t k = 0; k < active.size(); ++k) out[static_cast<Index>(k)] = y[active[k]];
  return out;
}

}  // namespace

TEST(VelocitySkeleton, VelocityColumnsFollowThePoseAndFkIgnoresThem) {
  const Skeleton plain = arm(0.0), moving = arm(kFps);
  EXPECT_FALSE(plain.has_velocities());
  EXPECT_TRUE(moving.has_velocities());
  EXPECT_EQ(moving.pose_dim(), plain.feature_dim());
  EXPECT_EQ(moving.feature_dim(), 2 * plain.feature_dim());
  const Fixture f = make_fixture();
  std::mt19937_64 rng(5);
  const Index P = moving.pose_dim();
  for (Index i : {3, 17}) {
    const Vector y = f.model.Y().row(i).transpose();
    Vector shaken = y;
    shaken.tail(P) += test::random_matrix(P, 1, rng, 3.0);  // other velocities, the same pose
    const Vector y_plain = y.head(P);
    EXPECT_EQ(moving.joint_positions(shaken), plain.joint_positions(y_plain));
    const Matrix J = moving.effector_jacobian(shaken, 0), Jp = plain.effector_jacobian(y_plain, 0);
    EXPECT_EQ(J.leftCols(P), Jp);
    EXPECT_EQ(J.rightCols(P).norm(), 0.0);
  }
  // Files: the rate round-trips; without velocity columns the file has no
  // such record (the same bytes as before velocity columns existed).
  const Skeleton back = Skeleton::from_bytes(moving.to_bytes());
  EXPECT_EQ(back.velocity_fps(), kFps);
  EXPECT_EQ(back.feature_dim(), moving.feature_dim());
  EXPECT_EQ(moving.to_bytes().size(), plain.to_bytes().size() + 8);
  EXPECT_FALSE(Skeleton::from_bytes(plain.to_bytes()).has_velocities());
  EXPECT_THROW(arm(-1.0), std::invalid_argument);
  EXPECT_THROW(arm(std::nan("")), std::invalid_argument);
}

TEST(VelocityIk, TheProjectionMinimisesOverTheCoupledPoseExactly) {
  // With a previous pose the velocity entries are functions of the pose:
  // the projection's pose must be the minimiser of L_IK over that set, so
  // the reduced objective L(x, y*(x)) has the envelope gradient dL_IK/dx at
  // fixed y* (central differences), and y* obeys the rule exactly.
  const Fixture f = make_fixture();
  IkOptions o;
  o.restarts = 0;
  o.velocity_from_previous = true;
  const IkSolver solver(f.model, f.skeleton, {"tip"}, o);
  ASSERT_FALSE(solver.velocity_coupling().empty());
  IkWorkspace ws(solver);
  const auto lw = solver.prior().workspace();
  std::mt19937_64 rng(8);
  const Index q = 2;
  for (Index i : {6, 14, 23}) {
    const Vector prev = f.model.Y().row(i - 1).transpose();
    const std::vector<IkGoal> goals = {{f.skeleton.effector_positions(f.model.Y().row(i), 0).row(0).transpose(), 0.0}};
    const Vector x = f.model.X().row(i).transpose() + test::random_matrix(q, 1, rng, 0.05);
    const IkResult r = solver.project(goals, x, ws, &prev);
    ASSERT_EQ(r.status, IkStatus::Converged);
    EXPECT_LT(velocity_residual(solver, r.y, prev), 1e-12);
    Vector gx(q), gy(solver.prior().active_dim());
    solver.prior().value_and_gradient(x, varying(solver, r.y), *lw, gx, gy);
    const Vector numeric = test::central_gradient(
        [&](const Vector& v) { return solver.project(goals, v, ws, &prev).objective; }, x, 1e-5);
    EXPECT_LT(test::relative_error(gx, numeric), 1e-5) << "frame " << i;
    // Without a previous pose (a path's first frame) the velocities are free:
    // the projection leaves them at f(x), which FK does not see.
    const IkResult first = solver.project(goals, x, ws);
    const Vector f_x = solver.predicted_pose(x);
    for (Index v : solver.velocity_coupling().velocity) {
      const Index col = solver.prior().active()[static_cast<size_t>(v)];
      EXPECT_NEAR(first.y[col], f_x[col], 1e-12 * (1 + std::abs(f_x[col])));
    }
    EXPECT_GT(velocity_residual(solver, first.y, prev), 1e-3);
  }
}

TEST(VelocityIk, PathsKeepTheirVelocitiesConsistentInBothFormulations) {
  const Fixture f = make_fixture();
  const Matrix targets = f.skeleton.effector_positions(f.model.Y().middleRows(3, 20), 0);
  double objective[2] = {0, 0};
  for (IkFormulation form : {IkFormulation::Reduced, IkFormulation::Joint}) {
    IkOptions o;
    o.formulation = form;
    o.velocity_from_previous = true;
    const IkSolver solver(f.model, f.skeleton, {"tip"}, o);
    IkWorkspace ws(solver);
    const Vector x0 = solver.home_latent(), y0 = solver.predicted_pose(x0);
    const TrajectoryResult path = solver.solve_trajectory(targets, Vector::Zero(1), x0, y0, ws);
    for (Index t = 1; t < path.Y.rows(); ++t) {
      EXPECT_NE(path.statuses[static_cast<size_t>(t)], IkStatus::Infeasible) << t;
      EXPECT_LT(path.errors[t], 1e-6);
      const Vector y = path.Y.row(t).transpose(), prev = path.Y.row(t - 1).transpose();
      EXPECT_LT(velocity_residual(solver, y, prev), 1e-12) << "frame " << t;
      EXPECT_EQ(solver.with_velocities(y, prev), y);
    }
    // A stream gives the same frames.
    IkStream stream(solver);
    for (Index t = 0; t < targets.rows(); ++t) {
      const IkResult r = stream.step({{targets.row(t).transpose(), 0.0}});
      EXPECT_EQ(r.y, path.Y.row(t).transpose()) << t;
    }
    // One frame from the same start: both formulations find the same optimum.
    const Vector prev = path.Y.row(9).transpose();
    const IkResult one = solver.solve({{targets.row(10).transpose(), 0.0}}, path.X.row(9).transpose(), prev, ws,
                                      LatentPrior(), &prev);
    EXPECT_LT(velocity_residual(solver, one.y, prev), 1e-12);
    objective[form == IkFormulation::Joint] = one.objective;
  }
  EXPECT_NEAR(objective[1], objective[0], 1e-5 * std::abs(objective[0]) + 1e-6);
}

TEST(VelocityIk, WithVelocitiesAppliesTheRuleAndChecksShapes) {
  const Fixture f = make_fixture();
  const IkSolver solver(f.model, f.skeleton, {"tip"});  // the rule applies whatever the path option
  const Vector y = f.model.Y().row(10).transpose(), prev = f.model.Y().row(4).transpose();
  const Vector out = solver.with_velocities(y, prev);
  EXPECT_LT(velocity_residual(solver, out, prev), 1e-12);
  EXPECT_EQ(out.head(f.skeleton.pose_dim()), y.head(f.skeleton.pose_dim()));
  EXPECT_THROW(solver.with_velocities(y.head(5), prev), std::invalid_argument);
  IkWorkspace ws(solver);
  const Vector bad = Vector::Zero(4);
  EXPECT_THROW(solver.project({{Eigen::Vector3d(0, 0.5, 0), 0.0}}, solver.home_latent(), ws, &bad),
               std::invalid_argument);
}

TEST(VelocityIk, TheFreeRuleOfTheDefaultLeavesThemToTheModelAlongAPath) {
  const Fixture f = make_fixture();
  const IkSolver solver(f.model, f.skeleton, {"tip"});
  EXPECT_FALSE(solver.options().velocity_from_previous);
  IkWorkspace ws(solver);
  const Matrix targets = f.skeleton.effector_positions(f.model.Y().middleRows(3, 12), 0);
  Vector x = solver.home_latent(), y = solver.predicted_pose(x);
  const TrajectoryResult path = solver.solve_trajectory(targets, Vector::Zero(1), x, y, ws);
  for (Index t = 0; t < targets.rows(); ++t) {  // each frame as one solve from the previous answer, no rule
    const IkResult r = solver.solve({{targets.row(t).transpose(), 0.0}}, x, y, ws);
    EXPECT_EQ(r.y, path.Y.row(t).transpose()) << t;
    x = r.x;
    y = r.y;
  }
}
