// The sparse scaled GPLVM (sparse.hpp): its objective against a dense
// reference, its gradients against central differences, Z = X against the
// exact model, and sparse models in prediction, files, training and IK.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <cmath>
#include <random>

#include "finite_diff.hpp"
#include "gplvm_ik/errors.hpp"
#include "gplvm_ik/ik.hpp"
#include "gplvm_ik/io.hpp"
#include "gplvm_ik/sparse.hpp"
#include "gplvm_ik/training.hpp"
#include "test_util.hpp"

using namespace gplvm_ik;

namespace {

Matrix rbf(const Matrix& A, const Matrix& B, const KernelParams& p) {
  Matrix K(A.rows(), B.rows());
  for (Index i = 0; i < A.rows(); ++i)
    for (Index j = 0; j < B.rows(); ++j) K(i, j) = p.alpha * std::exp(-p.gamma / 2 * (A.row(i) - B.row(j)).squaredNorm());
  return K;
}

// Obviously-correct sparse objective: C = Q + Lambda formed N x N.
double reference_sparse(const Matrix& Y, const Matrix& X, const Matrix& Z, const KernelParams& p, const Vector& w,
                        Approximation a) {
  const Index n = Y.rows(), d = Y.cols();
  const Matrix Yc = Y.rowwise() - Y.colwise().mean();
  const Matrix Knm = rbf(X, Z, p), Kmm = rbf(Z, Z, p);
  const Matrix Q = Knm * Kmm.inverse() * Knm.transpose();
  Matrix C = Q;
  C.diagonal().array() += 1 / p.beta;
  if (a == Approximation::Fitc) C.diagonal() += (Vector::Constant(n, p.alpha) - Q.diagonal());
  const Matrix Cinv = C.inverse();
  double v = 0.5 * static_cast<double>(d) * std::log(C.determinant());
  for (Index k = 0; k < d; ++k) v += 0.5 * w[k] * w[k] * Yc.col(k).dot(Cinv * Yc.col(k));
  if (a == Approximation::Vfe) v += 0.5 * p.beta * static_cast<double>(d) * (static_cast<double>(n) * p.alpha - Q.trace());
  return v + 0.5 * X.squaredNorm() + std::log(p.alpha * p.beta * p.gamma) - static_cast<double>(n) * w.array().log().sum();
}

struct Problem {
  Matrix Y, X, Z;
  KernelParams p;
  Vector w;
};

Problem random_problem(std::uint64_t seed, Index n = 24, Index m = 6, Index d = 5) {
  std::mt19937_64 rng(seed);
  Problem pr;
  pr.X = test::random_matrix(n, 2, rng);
  pr.Z = test::random_matrix(m, 2, rng);
  pr.Y = test::random_matrix(n, d, rng, 2.0);
  const Vector hp = test::random_positive(3, rng, 0.3, 2.0);
  pr.p = {hp[0], 5.0 + 20 * hp[1], hp[2]};
  pr.w = test::random_positive(d, rng, 0.3, 3.0);
  return pr;
}

constexpr Approximation kAll[] = {Approximation::Dtc, Approximation::Vfe, Approximation::Fitc};

}  // namespace

TEST(Sparse, EqualsTheDenseReference) {
  for (Approximation a : kAll)
    for (std::uint64_t seed = 0; seed < 4; ++seed) {
      const Problem pr = random_problem(seed);
      const SparseObjectiveResult r = sparse_objective(pr.Y, pr.X, pr.Z, pr.p, pr.w, a);
      const double ref = reference_sparse(pr.Y, pr.X, pr.Z, pr.p, pr.w, a);
      EXPECT_NEAR(r.value, ref, 1e-8 * std::abs(ref)) << to_string(a) << " seed " << seed;
    }
}

TEST(Sparse, WithZEqualToXEveryApproximationIsTheExactObjective) {
  for (std::uint64_t seed = 0; seed < 3; ++seed) {
    Problem pr = random_problem(seed, 20);
    pr.X *= 1.5;  // spread: K_mm = K_ff factors without jitter
    const ObjectiveResult exact = sgplvm_objective(pr.Y, pr.X, pr.p, pr.w);
    for (Approximation a : kAll) {
      const SparseObjectiveResult r = sparse_objective(pr.Y, pr.X, pr.X, pr.p, pr.w, a);
      EXPECT_EQ(r.jitter, 0.0);
      EXPECT_NEAR(r.value, exact.value, 1e-9 * std::abs(exact.value)) << to_string(a);
      // Moving X with Z moves the exact model's X.
      EXPECT_LT(test::relative_error(r.gradient.base.X + r.gradient.Z, exact.gradient.X), 1e-6) << to_string(a);
      EXPECT_NEAR(r.gradient.base.alpha, exact.gradient.alpha, 1e-6 * std::abs(exact.gradient.alpha) + 1e-6);
      EXPECT_NEAR(r.gradient.base.beta, exact.gradient.beta, 1e-6 * std::abs(exact.gradient.beta) + 1e-9);
      EXPECT_NEAR(r.gradient.base.gamma, exact.gradient.gamma, 1e-6 * std::abs(exact.gradient.gamma) + 1e-6);
      EXPECT_LT(test::relative_error(r.gradient.base.w, exact.gradient.w), 1e-8);
    }
  }
}

TEST(Sparse, TheVariationalBoundIsNeverBelowTheExactObjective) {
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    const Problem pr = random_problem(seed, 30, 1 + static_cast<Index>(seed % 8));
    const double exact = sgplvm_objective(pr.Y, pr.X, pr.p, pr.w).value;
    EXPECT_GE(sparse_objective(pr.Y, pr.X, pr.Z, pr.p, pr.w, Approximation::Vfe).value, exact - 1e-9 * std::abs(exact))
        << seed;
  }
}

TEST(Sparse, EveryGradientMatchesCentralDifferences) {
  for (Approximation a : kAll)
    for (std::uint64_t seed = 10; seed < 13; ++seed) {
      const Problem pr = random_problem(seed);
      const Index n = pr.X.rows(), m = pr.Z.rows(), d = pr.Y.cols();
      // theta = [vec X, vec Z, log alpha, log beta, log gamma, log w]
      Vector theta(2 * n + 2 * m + 3 + d);
      theta << Eigen::Map<const Vector>(pr.X.data(), 2 * n), Eigen::Map<const Vector>(pr.Z.data(), 2 * m),
          std::log(pr.p.alpha), std::log(pr.p.beta), std::log(pr.p.gamma), pr.w.array().log().matrix();
      SparseObjective objective(pr.Y, 2, m, a);
      auto f = [&](const Vector& t, SparseGradient* g) {
        const Eigen::Map<const Matrix> X(t.data(), n, 2), Z(t.data() + 2 * n, m, 2);
        const KernelParams p{std::exp(t[2 * n + 2 * m]), std::exp(t[2 * n + 2 * m + 1]), std::exp(t[2 * n + 2 * m + 2])};
        const Vector w = t.tail(d).array().exp();
        return g ? objective.value_and_gradient(X, Z, p, w, *g) : objective.value(X, Z, p, w);
      };
      SparseGradient g;
      f(theta, &g);
      Vector analytic(theta.size());
      analytic << Eigen::Map<const Vector>(g.base.X.data(), 2 * n), Eigen::Map<const Vector>(g.Z.data(), 2 * m),
          g.base.alpha * pr.p.alpha, g.base.beta * pr.p.beta, g.base.gamma * pr.p.gamma,
          g.base.w.cwiseProduct(pr.w);
      const Vector numeric = test::central_gradient([&](const Vector& t) { return f(t, nullptr); }, theta, 1e-6);
      EXPECT_LT(test::relative_error(analytic, numeric), 1e-6) << to_string(a) << " seed " << seed;
    }
}

TEST(Sparse, TheShortPathAndTheGeneralPathAgree) {
  for (Approximation a : {Approximation::Dtc, Approximation::Vfe}) {
    const Problem pr = random_problem(31, 40, 9);
    SparseObjective fast(pr.Y, 2, 9, a), general(pr.Y, 2, 9, a, {}, true);
    SparseGradient gf, gg;
    const double vf = fast.value_and_gradient(pr.X, pr.Z, pr.p, pr.w, gf);
    const double vg = general.value_and_gradient(pr.X, pr.Z, pr.p, pr.w, gg);
    EXPECT_NEAR(vf, vg, 1e-10 * std::abs(vg));
    EXPECT_LT(test::relative_error(gf.base.X, gg.base.X), 1e-8);
    EXPECT_LT(test::relative_error(gf.Z, gg.Z), 1e-8);
    EXPECT_NEAR(gf.base.alpha, gg.base.alpha, 1e-8 * std::abs(gg.base.alpha));
    EXPECT_NEAR(gf.base.beta, gg.base.beta, 1e-8 * std::abs(gg.base.beta));
    EXPECT_NEAR(gf.base.gamma, gg.base.gamma, 1e-8 * std::abs(gg.base.gamma));
  }
}

TEST(Sparse, CoincidingInducingPointsGetJitterOrAClearError) {
  Problem pr = random_problem(5);
  pr.Z.row(1) = pr.Z.row(0);  // K_mm singular
  const SparseObjectiveResult r = sparse_objective(pr.Y, pr.X, pr.Z, pr.p, pr.w, Approximation::Vfe);
  EXPECT_GT(r.jitter, 0.0);
  EXPECT_TRUE(std::isfinite(r.value));
  SparseObjective o(pr.Y, 2, pr.Z.rows(), Approximation::Vfe);
  EXPECT_THROW(o.value_at_jitter(pr.X, pr.Z, pr.p, pr.w, 0.0), NumericalError);
  EXPECT_THROW(SparseObjective(pr.Y, 2, 0, Approximation::Vfe), std::invalid_argument);
  EXPECT_THROW(SparseObjective(pr.Y, 2, pr.Y.rows() + 1, Approximation::Vfe), std::invalid_argument);
  EXPECT_THROW(SparseObjective(pr.Y, 2, 3, Approximation::Exact), std::invalid_argument);
  EXPECT_THROW(o.value(pr.X, pr.Z.topRows(2), pr.p, pr.w), std::invalid_argument);
  EXPECT_THROW(approximation_from_string("sor"), std::invalid_argument);
}

TEST(Sparse, AModelWithZEqualToXPredictsAsTheExactModel) {
  Problem pr = random_problem(3, 20);
  pr.X *= 1.5;
  const ScaledGplvm exact(pr.Y, pr.X, pr.p, pr.w);
  const Matrix Xn = Matrix::Random(7, 2);
  const Prediction e = exact.predict(Xn);
  for (Approximation a : kAll) {
    const ScaledGplvm sparse(pr.Y, pr.X, pr.p, pr.w, 0.0, pr.X, a);
    EXPECT_TRUE(sparse.is_sparse());
    EXPECT_NEAR(sparse.objective(), exact.objective(), 1e-9 * std::abs(exact.objective()));
    const Prediction s = sparse.predict(Xn);
    EXPECT_LT((s.mean - e.mean).norm(), 1e-7 * e.mean.norm()) << to_string(a);
    EXPECT_LT((s.variance - e.variance).norm(), 1e-7 * e.variance.norm()) << to_string(a);
  }
}

TEST(Sparse, ModelsRoundTripThroughTheirFilesAndRefuseStructure) {
  const Problem pr = random_problem(8, 30, 5);
  const ScaledGplvm model(pr.Y, pr.X, pr.p, pr.w, 0.0, pr.Z, Approximation::Fitc);
  const ScaledGplvm back = model_from_bytes(model_to_bytes(model));
  EXPECT_EQ(back.approximation(), Approximation::Fitc);
  EXPECT_EQ(back.inducing(), pr.Z);
  EXPECT_DOUBLE_EQ(back.objective(), model.objective());
  const Matrix Xn = Matrix::Random(4, 2);
  EXPECT_EQ(back.predict(Xn).mean, model.predict(Xn).mean);
  ScaledGplvm copy = model;
  DynamicsSpec dyn;
  dyn.kind = DynamicsKind::Gpdm;
  EXPECT_THROW(copy.set_dynamics(dyn), std::invalid_argument);
}

TEST(Sparse, FitLearnsZAndIkMeetsItsGoalsFromTheInducingPoints) {
  // Poses along a 1-D family of the test arm; a sparse fit with 8 inducing points.
  Matrix offsets(3, 3);
  offsets << 0, 0, 0, 0, 0.3, 0, 0, 0.25, 0;
  Matrix fixed = Matrix::Zero(3, 4);
  fixed.col(0).setOnes();
  const Skeleton s({"base", "elbow", "wrist"}, {-1, 0, 1}, offsets, fixed, {0}, {0, 1, 2},
                   {{"tip", 2, Eigen::Vector3d(0, 0.1, 0)}});
  const Index n = 120;
  Matrix Y(n, s.feature_dim());
  for (Index i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / static_cast<double>(n - 1);
    Y.row(i) << 0.01 * t, 0.0, 0.02 * t * t, std::cos(0.4 * t), std::sin(0.4 * t), 0.05 * t, 0.0,
        std::cos(0.6 * t), 0.1 * t, 0.0, std::sin(0.6 * t), std::cos(0.2 * t), 0.0, 0.03 * t, std::sin(0.2 * t);
  }
  FitOptions o;
  o.minimize.max_iters = 60;
  o.inducing = 8;
  const FitResult fit = fit_scaled_gplvm(Y, o);
  ASSERT_TRUE(fit.model.is_sparse());
  EXPECT_EQ(fit.model.inducing().rows(), 8);
  EXPECT_LT(fit.history.back(), fit.history.front());
  EXPECT_EQ(fit.model.predict(fit.model.X().topRows(3)).mean.rows(), 3);
  const Matrix Z0 = initial_inducing(pca_latent(Y, 2, 0), 8, "kmeans", 0);
  EXPECT_GT((fit.model.inducing() - Z0).norm(), 1e-6);  // Z was learned
  IkSolver solver(fit.model, s, {"tip"});
  EXPECT_EQ(solver.num_candidates(), 8);  // restarts come from the inducing points, not the N frames
  IkWorkspace ws(solver);
  const Vector x0 = solver.home_latent(), y0 = solver.predicted_pose(x0);
  for (Index i : {10, 60, 110}) {
    const Eigen::Vector3d target = s.effector_positions(Y.row(i), 0).row(0).transpose();
    const IkResult r = solver.solve({{target, 0.0}}, x0, y0, ws);
    EXPECT_NE(r.status, IkStatus::Infeasible) << i;
    EXPECT_LT(r.error, 1e-6) << i;
  }
  FitOptions bad = o;
  bad.back_constraints = BackConstraintKind::Rbf;
  EXPECT_THROW(fit_scaled_gplvm(Y, bad), std::invalid_argument);
}

TEST(Sparse, InducingInitialisationsPickSpreadPoints) {
  std::mt19937_64 rng(4);
  const Matrix X = test::random_matrix(200, 2, rng);
  for (const char* method : {"kmeans", "farthest"}) {
    const Matrix Z = initial_inducing(X, 10, method, 1);
    ASSERT_EQ(Z.rows(), 10);
    double closest = 1e300;
    for (Index i = 0; i < 10; ++i)
      for (Index j = 0; j < i; ++j) closest = std::min(closest, (Z.row(i) - Z.row(j)).norm());
    EXPECT_GT(closest, 0.05) << method;  // no two centres coincide
    EXPECT_EQ(Z, initial_inducing(X, 10, method, 1)) << method;  // deterministic for a seed
  }
  // Farthest points include the extremes of the cloud.
  const Matrix F = initial_inducing(X, 10, "farthest", 0);
  Index far = 0;
  X.rowwise().norm().maxCoeff(&far);
  double d = 1e300;
  for (Index i = 0; i < 10; ++i) d = std::min(d, (F.row(i) - X.row(far)).norm());
  EXPECT_LT(d, 0.6);
  EXPECT_THROW(initial_inducing(X, 0, "kmeans"), std::invalid_argument);
  EXPECT_THROW(initial_inducing(X, 5, "random"), std::invalid_argument);
}

TEST(Sparse, LargeProblemsSplitOverThreadsKeepTheirGradients) {
  // Large enough that the kernel fill and the chain rule split over the
  // cores (detail::loop_threads): spot-checked against central differences.
  Problem pr = random_problem(41, 16000, 16, 3);
  for (Index i = 0; i < 16; ++i) pr.Z.row(i) << -1.5 + static_cast<double>(i % 4), -1.5 + static_cast<double>(i / 4);
  // A grid: a well-conditioned K_mm, so that central differences of a value of
  // about 1e6 resolve the gradient.
  SparseObjective objective(pr.Y, 2, 16, Approximation::Vfe);
  SparseGradient g;
  objective.value_and_gradient(pr.X, pr.Z, pr.p, pr.w, g);
  SparseGradient again;
  objective.value_and_gradient(pr.X, pr.Z, pr.p, pr.w, again);
  EXPECT_EQ(g.base.X, again.base.X);  // the same split every time
  EXPECT_EQ(g.Z, again.Z);
  const double h = 1e-4;
  for (const auto& [row, col] : {std::pair<Index, Index>{0, 0}, {7999, 1}, {15999, 0}}) {
    Matrix Xp = pr.X, Xm = pr.X;
    Xp(row, col) += h;
    Xm(row, col) -= h;
    const double numeric = (objective.value(Xp, pr.Z, pr.p, pr.w) - objective.value(Xm, pr.Z, pr.p, pr.w)) / (2 * h);
    EXPECT_NEAR(g.base.X(row, col), numeric, 1e-5 * std::max(1.0, std::abs(numeric))) << row;
  }
  for (const auto& [row, col] : {std::pair<Index, Index>{0, 1}, {15, 0}}) {
    Matrix Zp = pr.Z, Zm = pr.Z;
    Zp(row, col) += h;
    Zm(row, col) -= h;
    const double numeric = (objective.value(pr.X, Zp, pr.p, pr.w) - objective.value(pr.X, Zm, pr.p, pr.w)) / (2 * h);
    EXPECT_NEAR(g.Z(row, col), numeric, 1e-5 * std::max(1.0, std::abs(numeric))) << row;
  }
}
