#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <cmath>
#include <random>

#include "finite_diff.hpp"
#include "gplvm_ik/errors.hpp"
#include "gplvm_ik/scaled_gplvm.hpp"
#include "test_util.hpp"

using namespace gplvm_ik;

namespace {

// Obviously-correct L_GP from method.md section 2, with dense Eigen algebra.
double reference_objective(const Matrix& Y, const Matrix& X, const KernelParams& p, const Vector& w) {
  const Index n = Y.rows(), d = Y.cols();
  const Matrix Yc = Y.rowwise() - Y.colwise().mean();
  Matrix K(n, n);
  for (Index i = 0; i < n; ++i)
    for (Index j = 0; j < n; ++j)
      K(i, j) = p.alpha * std::exp(-p.gamma / 2 * (X.row(i) - X.row(j)).squaredNorm()) + (i == j ? 1 / p.beta : 0);
  const Matrix Kinv = K.inverse();
  double v = 0.5 * static_cast<double>(d) * std::log(K.determinant());
  for (Index k = 0; k < d; ++k) v += 0.5 * w[k] * w[k] * Yc.col(k).dot(Kinv * Yc.col(k));
  v += 0.5 * X.squaredNorm() + std::log(p.alpha * p.beta * p.gamma) - static_cast<double>(n) * w.array().log().sum();
  return v;
}

struct Problem {
  Matrix Y, X;
  KernelParams p;
  Vector w;
};

Problem random_problem(std::uint64_t seed, Index n = 12, Index d = 5, Index q = 2) {
  std::mt19937_64 rng(seed);
  Problem pr;
  pr.X = test::random_matrix(n, q, rng);
  pr.Y = test::random_matrix(n, d, rng, 2.0);
  const Vector hp = test::random_positive(3, rng, 0.3, 2.0);
  pr.p = {hp[0], 5.0 + 20 * hp[1], hp[2]};
  pr.w = test::random_positive(d, rng, 0.3, 3.0);
  return pr;
}

}  // namespace

TEST(Objective, EqualsDenseReference) {
  for (std::uint64_t seed = 0; seed < 5; ++seed) {
    const Problem pr = random_problem(seed);
    const ObjectiveResult r = sgplvm_objective(pr.Y, pr.X, pr.p, pr.w);
    EXPECT_NEAR(r.value, reference_objective(pr.Y, pr.X, pr.p, pr.w), 1e-9 * std::abs(r.value)) << seed;
    EXPECT_EQ(r.jitter, 0.0);
  }
}

TEST(Objective, ValueOnlyEqualsValueWithGradient) {
  const Problem pr = random_problem(11, 30, 7, 3);
  SgplvmObjective obj(pr.Y, 3);
  SgplvmGradient g;
  const double with_grad = obj.value_and_gradient(pr.X, pr.p, pr.w, g);
  EXPECT_DOUBLE_EQ(obj.value(pr.X, pr.p, pr.w), with_grad);
}

TEST(Objective, GradientsMatchCentralDifferences) {
  for (std::uint64_t seed = 100; seed < 105; ++seed) {
    const Problem pr = random_problem(seed, 15, 6, seed % 2 ? 2 : 3);
    const Index n = pr.X.rows(), q = pr.X.cols(), d = pr.Y.cols();
    const ObjectiveResult r = sgplvm_objective(pr.Y, pr.X, pr.p, pr.w);
    // Pack every raw parameter into one vector and differentiate L_GP.
    Vector theta(n * q + 3 + d);
    theta << Eigen::Map<const Vector>(pr.X.data(), n * q), pr.p.alpha, pr.p.beta, pr.p.gamma, pr.w;
    Vector analytic(theta.size());
    analytic << Eigen::Map<const Vector>(r.gradient.X.data(), n * q), r.gradient.alpha, r.gradient.beta,
        r.gradient.gamma, r.gradient.w;
    SgplvmObjective obj(pr.Y, q);
    auto f = [&](const Vector& t) {
      const Eigen::Map<const Matrix> X(t.data(), n, q);
      return obj.value(X, {t[n * q], t[n * q + 1], t[n * q + 2]}, t.tail(d));
    };
    const Vector numeric = test::central_gradient(f, theta);
    EXPECT_LT(test::relative_error(analytic, numeric), 1e-6) << "seed " << seed;
    // Each block on its own, so one bad block cannot hide behind large ones.
    EXPECT_LT(test::relative_error(analytic.head(n * q), numeric.head(n * q)), 1e-6);
    for (Index k = n * q; k < theta.size(); ++k)
      EXPECT_NEAR(analytic[k], numeric[k], 1e-6 * std::max(1.0, std::abs(numeric[k]))) << "parameter " << k;
  }
}

TEST(Objective, JitterRescuesCoincidentPoints) {
  // Two identical latent points and a tiny noise: K is numerically singular.
  Matrix X(3, 1);
  X << 0.0, 0.0, 1.0;
  Matrix Y(3, 2);
  Y << 1, 2, 1.5, 2.5, 0, 1;
  const ObjectiveResult r = sgplvm_objective(Y, X, {1.0, 1e18, 1.0}, Vector::Ones(2));
  EXPECT_GT(r.jitter, 0.0);
  EXPECT_TRUE(std::isfinite(r.value));
}

TEST(Objective, NoJitterAllowedGivesClearError) {
  Matrix X(3, 1);
  X << 0.0, 0.0, 1.0;
  const Matrix Y = Matrix::Random(3, 2);
  SgplvmObjective obj(Y, 1, JitterPolicy{1e-10, 10.0, 1e-11});  // no retry allowed
  try {
    obj.value(X, {1.0, 1e18, 1.0}, Vector::Ones(2));
    FAIL() << "expected NumericalError";
  } catch (const NumericalError& e) {
    EXPECT_NE(std::string(e.what()).find("not positive definite"), std::string::npos);
  }
}

TEST(Objective, RejectsBadInput) {
  const Problem pr = random_problem(3);
  Matrix bad = pr.Y;
  bad(2, 1) = NAN;
  EXPECT_THROW(sgplvm_objective(bad, pr.X, pr.p, pr.w), std::invalid_argument);
  bad(2, 1) = INFINITY;
  EXPECT_THROW(sgplvm_objective(bad, pr.X, pr.p, pr.w), std::invalid_argument);
  EXPECT_THROW(sgplvm_objective(pr.Y, pr.X.topRows(5), pr.p, pr.w), std::invalid_argument);
  EXPECT_THROW(sgplvm_objective(pr.Y, pr.X, {-1, 1, 1}, pr.w), std::invalid_argument);
  EXPECT_THROW(sgplvm_objective(pr.Y, pr.X, pr.p, pr.w.head(2)), std::invalid_argument);
  Vector w = pr.w;
  w[0] = 0;
  EXPECT_THROW(sgplvm_objective(pr.Y, pr.X, pr.p, w), std::invalid_argument);
  EXPECT_THROW(sgplvm_objective(Matrix(12, 0), pr.X, pr.p, Vector(0)), std::invalid_argument);
  try {
    sgplvm_objective(pr.Y, pr.X.topRows(5), pr.p, pr.w);
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("[5, 2]"), std::string::npos) << e.what();
  }
}

TEST(Model, PredictionAtTrainingPointsIsNearData) {
  const Problem pr = random_problem(7, 20, 4, 2);
  const KernelParams p{1.0, 1e4, 1.0};
  const ScaledGplvm model(pr.Y, pr.X, p, pr.w);
  const Prediction pred = model.predict(pr.X);
  // At the training points k(x_i) = K - I/beta, so f = Y - K^-1 Yc / beta exactly.
  const Matrix Yc = pr.Y.rowwise() - pr.Y.colwise().mean();
  const Matrix expected = pr.Y - kernel_matrix(pr.X, p).llt().solve(Yc) / p.beta;
  EXPECT_LT((pred.mean - expected).cwiseAbs().maxCoeff(), 1e-8 * pr.Y.cwiseAbs().maxCoeff());
  EXPECT_TRUE((pred.variance.array() >= 1.0 / p.beta * (1 - 1e-9)).all());
  // Far from the data the prediction falls back to the mean and prior variance.
  const Prediction far = model.predict(Matrix::Constant(1, 2, 50.0));
  EXPECT_LT((far.mean.row(0).transpose() - model.mean()).norm(), 1e-9);
  EXPECT_NEAR(far.variance[0], p.alpha + 1 / p.beta, 1e-12);
  EXPECT_NEAR(model.objective(), sgplvm_objective(pr.Y, pr.X, p, pr.w).value, 1e-9 * std::abs(model.objective()));
  EXPECT_THROW(model.predict(Matrix::Zero(2, 3)), std::invalid_argument);
}

TEST(Model, KernelInverseAndFactorAgree) {
  const Problem pr = random_problem(8, 16, 3, 2);
  const ScaledGplvm model(pr.Y, pr.X, pr.p, pr.w);
  const Matrix K = kernel_matrix(pr.X, pr.p);
  EXPECT_LT((model.chol_lower() * model.chol_lower().transpose() - K).norm(), 1e-10 * K.norm());
  EXPECT_LT((model.kernel_inverse() * K - Matrix::Identity(16, 16)).norm(), 1e-8);
  const Matrix Yc = pr.Y.rowwise() - pr.Y.colwise().mean();
  EXPECT_LT((K * model.alpha_matrix() - Yc).norm(), 1e-9 * Yc.norm());
}
