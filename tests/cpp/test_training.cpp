#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "gplvm_ik/training.hpp"
#include "test_util.hpp"

using namespace gplvm_ik;

namespace {

// Points along a 1-D curve t -> y(t) in D = 6, plus a little noise: an arc
// turning through 270 degrees with harmonics, which no linear projection
// orders exactly (PCA's rank correlation is about 0.95); the GPLVM's smooth
// map orders it.
Matrix curve_data(const Vector& t, std::uint64_t seed, double noise_std = 0.02) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_std);
  Matrix Y(t.size(), 6);
  for (Index i = 0; i < t.size(); ++i) {
    const double a = 1.5 * M_PI * t[i];
    Y.row(i) << std::cos(a), std::sin(a), 0.0, 0.3 * std::cos(2 * a), 0.3 * std::sin(2 * a), 0.2 * std::sin(3 * a);
    for (Index k = 0; k < 6; ++k) Y(i, k) += noise(rng);
  }
  return Y;
}

Vector ranks(const Vector& v) {
  std::vector<Index> idx(v.size());
  std::iota(idx.begin(), idx.end(), 0);
  std::sort(idx.begin(), idx.end(), [&](Index a, Index b) { return v[a] < v[b]; });
  Vector r(v.size());
  for (Index i = 0; i < v.size(); ++i) r[idx[i]] = static_cast<double>(i);
  return r;
}

double spearman(const Vector& a, const Vector& b) {
  const Vector ra = ranks(a).array() - static_cast<double>(a.size() - 1) / 2.0,
               rb = ranks(b).array() - static_cast<double>(b.size() - 1) / 2.0;
  return ra.dot(rb) / (ra.norm() * rb.norm());
}

}  // namespace

TEST(Training, ScgDecreasesTheObjective) {
  const Vector t = Vector::LinSpaced(40, 0.0, 1.0);
  const Matrix Y = curve_data(t, 1);
  FitOptions o;
  o.latent_dim = 2;
  o.minimize.max_iters = 60;
  std::vector<double> seen;
  const FitResult r = fit_scaled_gplvm(Y, o, [&](const IterationInfo& info) {
    seen.push_back(info.objective);
    return true;
  });
  ASSERT_EQ(static_cast<int>(seen.size()), r.iterations);
  for (size_t i = 1; i < r.history.size(); ++i) EXPECT_LE(r.history[i], r.history[i - 1]);
  // The first iterate versus the PCA start, recomputed independently.
  SgplvmObjective obj(Y, 2);
  const Vector stdev = ((Y.rowwise() - Y.colwise().mean()).array().square().colwise().mean()).sqrt().transpose();
  const double start = obj.value(pca_latent(Y, 2), o.initial_kernel, stdev.cwiseInverse());
  EXPECT_LT(r.model.objective(), start - 10.0);
  EXPECT_NEAR(r.model.objective(), r.history.back(), 1e-8 * std::abs(r.history.back()));
}

TEST(Training, RecoversTheOrderOfA1DLatentCurve) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Vector t(60);
  for (Index i = 0; i < t.size(); ++i) t[i] = u(rng);
  const Matrix Y = curve_data(t, 4);
  FitOptions o;
  o.latent_dim = 1;
  o.minimize.max_iters = 400;
  const FitResult r = fit_scaled_gplvm(Y, o);
  const double rho = std::abs(spearman(r.model.X().col(0), t));
  const double rho_pca = std::abs(spearman(pca_latent(Y, 1).col(0), t));
  EXPECT_GT(rho, 0.99) << "rank correlation " << rho;
  EXPECT_GT(rho, rho_pca + 0.03) << "the fit must improve on its PCA start";
}

TEST(Training, ScgAndLbfgsReachTheSameOptimum) {
  // A small, well-posed problem (enough noise that beta stays moderate).
  const Index n = 10;
  std::mt19937_64 rng(6);
  std::normal_distribution<double> noise(0.0, 0.1);
  Matrix Y(n, 3);
  for (Index i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / static_cast<double>(n - 1), a = 1.2 * t;
    Y.row(i) << std::cos(a) + noise(rng), std::sin(a) + noise(rng), t * t + noise(rng);
  }
  FitOptions o;
  o.latent_dim = 1;
  o.minimize.max_iters = 5000;
  o.minimize.gtol = 1e-5;
  o.minimize.ftol = 1e-15;
  o.minimize.xtol = 1e-15;
  const FitResult scg = fit_scaled_gplvm(Y, o);
  o.optimizer = Optimizer::Lbfgs;
  const FitResult lbfgs = fit_scaled_gplvm(Y, o);
  EXPECT_EQ(scg.status, FitStatus::Converged);
  EXPECT_EQ(lbfgs.status, FitStatus::Converged);
  EXPECT_NEAR(scg.model.objective(), lbfgs.model.objective(), 1e-8 * std::abs(scg.model.objective()));
  EXPECT_LT((scg.model.X() - lbfgs.model.X()).cwiseAbs().maxCoeff(), 1e-4);
  // alpha, beta and w have one exactly flat direction (alpha c, beta / c,
  // w sqrt(c)); gamma and alpha * beta do not move along it.
  EXPECT_NEAR(scg.model.kernel().gamma, lbfgs.model.kernel().gamma, 1e-4 * scg.model.kernel().gamma);
  const double ab_scg = scg.model.kernel().alpha * scg.model.kernel().beta;
  const double ab_lbfgs = lbfgs.model.kernel().alpha * lbfgs.model.kernel().beta;
  EXPECT_NEAR(ab_scg, ab_lbfgs, 1e-4 * ab_scg);
}

TEST(Training, IsDeterministic) {
  const Matrix Y = curve_data(Vector::LinSpaced(25, 0.0, 1.0), 2);
  FitOptions o;
  o.minimize.max_iters = 30;
  const FitResult a = fit_scaled_gplvm(Y, o), b = fit_scaled_gplvm(Y, o);
  EXPECT_EQ(a.model.X(), b.model.X());
  EXPECT_EQ(a.model.w(), b.model.w());
}

TEST(Training, RejectsBadInput) {
  const Matrix Y = curve_data(Vector::LinSpaced(10, 0.0, 1.0), 2);
  FitOptions o;
  o.latent_dim = 2;
  EXPECT_THROW(fit_scaled_gplvm(Y.topRows(2), o), std::invalid_argument);  // N <= q
  o.latent_dim = 0;
  EXPECT_THROW(fit_scaled_gplvm(Y, o), std::invalid_argument);
  o.latent_dim = 2;
  Matrix bad = Y;
  bad(3, 3) = NAN;
  EXPECT_THROW(fit_scaled_gplvm(bad, o), std::invalid_argument);
  try {
    fit_scaled_gplvm(Matrix::Constant(10, 3, 0.25), o);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("no varying column"), std::string::npos) << e.what();
  }
  EXPECT_THROW(fit_scaled_gplvm(Matrix(10, 0), o), std::invalid_argument);
  EXPECT_THROW(optimizer_from_string("adam"), std::invalid_argument);
}

TEST(Training, ConstantColumnsAreLeftOutAndPredictedExactly) {
  const Matrix Y0 = curve_data(Vector::LinSpaced(30, 0.0, 1.0), 5);
  Matrix Y(Y0.rows(), Y0.cols() + 2);
  Y << Y0.leftCols(2), Matrix::Constant(30, 1, 0.1), Y0.rightCols(4), Matrix::Zero(30, 1);
  FitOptions o;
  o.minimize.max_iters = 40;
  const FitResult with = fit_scaled_gplvm(Y, o);
  const FitResult without = fit_scaled_gplvm(Y0, o);
  // The constant columns change nothing: same latent points, same L_GP.
  EXPECT_LT((with.model.X() - without.model.X()).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_NEAR(with.model.objective(), without.model.objective(), 1e-9 * std::abs(without.model.objective()));
  EXPECT_EQ(with.model.active_columns(), (std::vector<Index>{0, 1, 3, 4, 5, 6}));
  const Prediction p = with.model.predict(Matrix::Random(4, 2));
  for (Index i = 0; i < 4; ++i) {
    EXPECT_NEAR(p.mean(i, 2), 0.1, 1e-15);
    EXPECT_EQ(p.mean(i, 7), 0.0);
  }
}
