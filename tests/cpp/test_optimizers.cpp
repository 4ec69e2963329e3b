#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <cmath>
#include <random>

#include "gplvm_ik/training.hpp"
#include "test_util.hpp"

using namespace gplvm_ik;

namespace {

// f = 1/2 x^T H x - b^T x with eigenvalues spread over [1, cond].
struct Quadratic {
  Matrix H;
  Vector b;
  Quadratic(Index n, double cond, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    const Matrix Q = test::random_matrix(n, n, rng).householderQr().householderQ();
    Vector eig(n);
    for (Index i = 0; i < n; ++i) eig[i] = std::pow(cond, static_cast<double>(i) / static_cast<double>(n - 1));
    H = Q * eig.asDiagonal() * Q.transpose();
    b = test::random_matrix(n, 1, rng);
  }
  ObjectiveFunction function() const {
    return [this](const Vector& x, Vector* g) {
      const Vector Hx = H * x;
      if (g) *g = Hx - b;
      return 0.5 * x.dot(Hx) - b.dot(x);
    };
  }
};

double rosenbrock(const Vector& x, Vector* g) {
  if (g) {
    g->resize(2);
    (*g)[0] = -2 * (1 - x[0]) - 400 * x[0] * (x[1] - x[0] * x[0]);
    (*g)[1] = 200 * (x[1] - x[0] * x[0]);
  }
  return (1 - x[0]) * (1 - x[0]) + 100 * (x[1] - x[0] * x[0]) * (x[1] - x[0] * x[0]);
}

}  // namespace

TEST(Scg, IsConjugateNotSteepestDescentOnIllConditionedQuadratic) {
  // Steepest descent needs on the order of cond * log(1/tol) iterations here
  // (the classic port bug that saves the old gradient after recomputing it
  // took 5162); conjugate directions need a small multiple of n (120).
  const Index n = 40;
  const Quadratic quad(n, 1e3, 5);
  MinimizeOptions o;
  o.max_iters = 2000;
  o.gtol = 1e-5;  // function-value acceptance limits SCG to about sqrt(eps)
  o.xtol = 0;
  o.ftol = 0;
  const MinimizeResult r = scg_minimize(quad.function(), Vector::Zero(n), o);
  EXPECT_EQ(r.status, MinimizeStatus::GradientTolerance) << "iterations " << r.iterations;
  EXPECT_LT(r.iterations, 5 * n);
  const Vector xstar = quad.H.ldlt().solve(quad.b);
  EXPECT_LT((r.x - xstar).norm(), 1e-4 * xstar.norm());
}

TEST(Scg, MinimisesRosenbrockMonotonically) {
  MinimizeOptions o;
  o.max_iters = 5000;
  o.gtol = 1e-9;
  Vector x0(2);
  x0 << -1.2, 1.0;
  const MinimizeResult r = scg_minimize(rosenbrock, x0, o);
  EXPECT_NEAR(r.x[0], 1.0, 1e-5);
  EXPECT_NEAR(r.x[1], 1.0, 1e-5);
  for (size_t i = 1; i < r.history.size(); ++i) EXPECT_LE(r.history[i], r.history[i - 1]);
}

TEST(Lbfgs, MinimisesRosenbrock) {
  MinimizeOptions o;
  o.max_iters = 1000;
  o.gtol = 1e-9;
  o.ftol = 1e-15;
  o.xtol = 1e-15;
  Vector x0(2);
  x0 << -1.2, 1.0;
  const MinimizeResult r = lbfgs_minimize(rosenbrock, x0, o);
  EXPECT_NEAR(r.x[0], 1.0, 1e-5);
  EXPECT_NEAR(r.x[1], 1.0, 1e-5);
}

TEST(Optimizers, CallbackStopsAndExceptionsPropagate) {
  MinimizeOptions o;
  o.max_iters = 1000;
  Vector x0(2);
  x0 << -1.2, 1.0;
  int calls = 0;
  const auto stop_at_3 = [&](const IterationInfo& info) {
    ++calls;
    EXPECT_EQ(info.iteration, calls);
    return info.iteration < 3;
  };
  EXPECT_EQ(scg_minimize(rosenbrock, x0, o, stop_at_3).status, MinimizeStatus::Stopped);
  EXPECT_EQ(calls, 3);
  calls = 0;
  EXPECT_EQ(lbfgs_minimize(rosenbrock, x0, o, stop_at_3).status, MinimizeStatus::Stopped);
  const auto thrower = [](const IterationInfo&) -> bool { throw std::runtime_error("interrupted"); };
  EXPECT_THROW(scg_minimize(rosenbrock, x0, o, thrower), std::runtime_error);
  EXPECT_THROW(lbfgs_minimize(rosenbrock, x0, o, thrower), std::runtime_error);
}

TEST(Optimizers, RejectInfiniteStart) {
  const ObjectiveFunction inf = [](const Vector&, Vector* g) {
    if (g) g->setZero(2);
    return INFINITY;
  };
  EXPECT_THROW(scg_minimize(inf, Vector::Zero(2), {}), std::invalid_argument);
  EXPECT_THROW(lbfgs_minimize(inf, Vector::Zero(2), {}), std::invalid_argument);
}
