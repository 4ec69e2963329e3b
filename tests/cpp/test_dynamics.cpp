// GPDM dynamics, back constraints and the training objective with them:
// values against a slow direct computation, every gradient against central
// differences, bad input, and the model file.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include "finite_diff.hpp"
#include "gplvm_ik/dynamics.hpp"
#include "gplvm_ik/ik.hpp"
#include "gplvm_ik/training.hpp"
#include "test_util.hpp"

using namespace gplvm_ik;
using test::central_gradient;
using test::relative_error;

namespace {

// Latent paths: smooth curves with a little noise, two sequences.
Matrix latent_paths(Index n, Index q, std::mt19937_64& rng) {
  Matrix X = test::random_matrix(n, q, rng, 0.05);
  for (Index i = 0; i < n; ++i)
    for (Index a = 0; a < q; ++a) X(i, a) += std::sin(0.3 * static_cast<double>(i) + static_cast<double>(a));
  return X;
}

// L_dyn straight from its definition, with dense matrices.
double slow_gpdm(const Matrix& X, const std::vector<Sequence>& seqs, const DynamicsKernel& k, double weight,
                 int order) {
  const Index q = X.cols();
  std::vector<Vector> in, out;
  for (const auto& [a, b] : seqs)
    for (Index t = a + order; t < b; ++t) {
      Vector u(order * q);
      for (int o = 0; o < order; ++o) u.segment(o * q, q) = X.row(t - 1 - o).transpose();
      in.push_back(u);
      out.push_back(X.row(t).transpose());
    }
  const Index m = static_cast<Index>(in.size());
  Matrix K(m, m), Xout(m, q);
  for (Index i = 0; i < m; ++i) {
    Xout.row(i) = out[i].transpose();
    for (Index j = 0; j < m; ++j)
      K(i, j) = k.alpha * std::exp(-0.5 * k.gamma * (in[i] - in[j]).squaredNorm()) + k.linear * in[i].dot(in[j]) +
                (i == j ? 1.0 / k.beta : 0.0);
  }
  const Eigen::LLT<Matrix> llt(K);
  const double logdet = 2.0 * llt.matrixL().toDenseMatrix().diagonal().array().log().sum();
  const double tr = (Xout.transpose() * llt.solve(Xout)).trace();
  return weight * (0.5 * static_cast<double>(q) * logdet + 0.5 * tr) + std::log(k.alpha * k.gamma * k.linear * k.beta);
}

Vector params_of(const DynamicsKernel& k) { return (Vector(4) << k.alpha, k.gamma, k.linear, k.beta).finished(); }
DynamicsKernel kernel_of(const Vector& v) { return DynamicsKernel{v[0], v[1], v[2], v[3]}; }

}  // namespace

TEST(Gpdm, ValueMatchesDirectComputationAndGradientsMatchCentralDifferences) {
  std::mt19937_64 rng(11);
  for (int order : {1, 2}) {
    const Index n = 40, q = 2;
    const std::vector<Sequence> seqs{{0, 18}, {18, 40}};
    const Matrix X = latent_paths(n, q, rng);
    const DynamicsKernel k{0.7, 1.3, 0.9, 50.0};
    const double weight = 2.5;
    GpdmPrior prior(seqs, n, q, order);
    EXPECT_EQ(prior.num_transitions(), 40 - 2 * order);
    DynamicsGradient g;
    const double v = prior.value_and_gradient(X, k, weight, g);
    EXPECT_NEAR(v, slow_gpdm(X, seqs, k, weight, order), 1e-9 * std::abs(v));
    EXPECT_NEAR(prior.value(X, k, weight), v, 1e-10 * std::abs(v));

    const Vector x0 = Eigen::Map<const Vector>(X.data(), X.size());
    const Vector gx = central_gradient(
        [&](const Vector& x) { return slow_gpdm(Eigen::Map<const Matrix>(x.data(), n, q), seqs, k, weight, order); },
        x0);
    EXPECT_LT(relative_error(Eigen::Map<const Vector>(g.X.data(), g.X.size()), gx), 1e-6) << "order " << order;

    const Vector p0 = params_of(k);
    const Vector gp = central_gradient([&](const Vector& p) { return slow_gpdm(X, seqs, kernel_of(p), weight, order); },
                                       p0, 1e-7);
    const Vector analytic = (Vector(4) << g.alpha, g.gamma, g.linear, g.beta).finished();
    EXPECT_LT(relative_error(analytic, gp), 1e-6) << "order " << order;
  }
}

TEST(Gpdm, BadSequencesAndParametersGiveClearErrors) {
  EXPECT_THROW(GpdmPrior({{0, 10}, {5, 20}}, 20, 2), std::invalid_argument);  // overlap
  EXPECT_THROW(GpdmPrior({{0, 25}}, 20, 2), std::invalid_argument);           // past the data
  EXPECT_THROW(GpdmPrior({{0, 1}, {1, 20}}, 20, 2), std::invalid_argument);   // one-frame sequence
  EXPECT_THROW(GpdmPrior({{0, 2}, {2, 20}}, 20, 2, 2), std::invalid_argument); // too short for order 2
  EXPECT_THROW(GpdmPrior({{0, 20}}, 20, 2, 3), std::invalid_argument);
  try {
    validate_sequences({{0, 10}, {5, 20}}, 20);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("overlaps"), std::string::npos) << e.what();
  }
  // A stop far below its start (a corrupt file, found by libFuzzer): an
  // error, not a signed overflow computing its length.
  EXPECT_THROW(validate_sequences({{327680, std::numeric_limits<Index>::min() + 8}}, 400000), std::invalid_argument);
  GpdmPrior prior({{0, 20}}, 20, 2);
  const Matrix X = Matrix::Zero(20, 2);
  EXPECT_THROW(prior.value(X, DynamicsKernel{-1, 1, 1, 1}, 1.0), std::invalid_argument);
  EXPECT_THROW(prior.value(Matrix::Zero(19, 2), DynamicsKernel{}, 1.0), std::invalid_argument);
}

TEST(Gpdm, PredictorMatchesTheGaussianProcessPosterior) {
  std::mt19937_64 rng(3);
  const Index n = 30, q = 2;
  const Matrix X = latent_paths(n, q, rng);
  for (int order : {1, 2}) {
    DynamicsSpec spec;
    spec.kind = DynamicsKind::Gpdm;
    spec.order = order;
    spec.weight = 1.0;
    spec.kernel = DynamicsKernel{0.8, 2.0, 0.5, 400.0};
    const std::vector<Sequence> seqs{{0, 12}, {12, n}};
    const DynamicsPredictor pred(X, seqs, spec);
    // The posterior written out densely.
    GpdmPrior prior(seqs, n, q, order);
    Matrix U, Xout;
    prior.gather_inputs(X, U, Xout);
    const DynamicsKernel& k = spec.kernel;
    auto kern = [&](const Vector& a, const Vector& b) {
      return k.alpha * std::exp(-0.5 * k.gamma * (a - b).squaredNorm()) + k.linear * a.dot(b);
    };
    Matrix K(U.rows(), U.rows());
    for (Index i = 0; i < U.rows(); ++i)
      for (Index j = 0; j < U.rows(); ++j) K(i, j) = kern(U.row(i), U.row(j)) + (i == j ? 1.0 / k.beta : 0.0);
    const Matrix recent = test::random_matrix(order, q, rng, 0.7);
    Vector u(order * q);
    for (int o = 0; o < order; ++o) u.segment(o * q, q) = recent.row(o).transpose();
    Vector ku(U.rows());
    for (Index i = 0; i < U.rows(); ++i) ku[i] = kern(U.row(i), u);
    const Vector want_mean = Xout.transpose() * K.llt().solve(ku);
    const double want_var = kern(u, u) + 1.0 / k.beta - ku.dot(K.llt().solve(ku));
    Vector mean(q), scratch = pred.make_scratch();
    const double var = pred.predict(recent, mean, scratch);
    EXPECT_LT((mean - want_mean).norm(), 1e-8 * (1 + want_mean.norm())) << order;
    EXPECT_NEAR(var, want_var, 1e-8 * want_var) << order;
    // The next point of a training path is predicted well; far away, poorly.
    Matrix at_train(order, q);
    for (int o = 0; o < order; ++o) at_train.row(o) = X.row(19 - o);
    pred.predict(at_train, mean, scratch);
    EXPECT_LT((mean - X.row(20).transpose()).norm(), 0.2);
    const Matrix far = Matrix::Constant(order, q, 10.0);
    EXPECT_GT(pred.predict(far, mean, scratch), 0.5);
    EXPECT_THROW(pred.predict(Matrix::Zero(order, q + 1), mean, scratch), std::invalid_argument);
  }
}

TEST(LatentPrior, GradientMatchesCentralDifferences) {
  LatentPrior p;
  p.mean = (Vector(3) << 0.3, -0.2, 1.0).finished();
  p.variance = 0.07;
  p.weight = 4.0;
  const Vector x = (Vector(3) << -0.4, 0.5, 0.9).finished();
  Vector g = Vector::Zero(3);
  latent_prior_value(p, x, &g);
  const Vector num = central_gradient([&](const Vector& v) { return latent_prior_value(p, v); }, x);
  EXPECT_LT(relative_error(g, num), 1e-7);
  p.weight = 0;
  EXPECT_EQ(latent_prior_value(p, x), 0.0);
}

TEST(BackConstraints, KernelAndDefaultWidth) {
  std::mt19937_64 rng(5);
  const Matrix Y = test::random_matrix(30, 4, rng);
  const Vector w = (Vector(4) << 1.0, 2.0, 0.0, 0.5).finished();
  const double gamma = default_back_constraint_gamma(Y, w);
  EXPECT_GT(gamma, 0);
  const Matrix K = back_constraint_kernel(Y, Y.topRows(7), w, gamma);
  ASSERT_EQ(K.rows(), 30);
  ASSERT_EQ(K.cols(), 7);
  for (Index i = 0; i < 30; ++i)
    for (Index j = 0; j < 7; ++j) {
      const double d2 = (w.asDiagonal() * (Y.row(i) - Y.row(j)).transpose()).squaredNorm();
      EXPECT_NEAR(K(i, j), std::exp(-0.5 * gamma * d2), 1e-12);
    }
  EXPECT_THROW(back_constraint_kernel(Y, Matrix::Zero(2, 3), w, gamma), std::invalid_argument);
}

// Whole-body poses have columns that barely vary about a large value (a
// hinge's off-axis quaternion entries: std 1e-9 about 0.99). Weighted by
// 1/std, such a column's entries are 1e9; expanding |a - b|^2 about the
// origin then loses the distances to rounding and K_bc is indefinite (the
// fit started from garbage and stopped with X at 1e146). The kernel must
// match the direct distances and be positive semi-definite, and the fit
// must keep its start, X = K_bc A, at the PCA latent points.
TEST(BackConstraints, KernelStaysExactForColumnsThatBarelyVaryAboutALargeValue) {
  std::mt19937_64 rng(11);
  const Index n = 60;
  Matrix Y = test::random_matrix(n, 4, rng, 0.05);
  for (Index i = 0; i < n; ++i) {
    const double s = static_cast<double>(i);
    Y.row(i).head(2) += Eigen::RowVector2d(std::sin(0.2 * s), std::cos(0.2 * s));
    Y(i, 2) = 0.99 + 1e-9 * Y(i, 2);  // varies, but barely
  }
  const Eigen::ArrayXd sd = (Y.rowwise() - Y.colwise().mean()).array().square().colwise().mean().sqrt();
  const Vector w = sd.inverse().matrix();
  const double gamma = default_back_constraint_gamma(Y, w);
  const Matrix K = back_constraint_kernel(Y, Y, w, gamma);
  for (Index i = 0; i < n; ++i)
    for (Index j = 0; j < n; ++j) {
      const double d2 = (w.asDiagonal() * (Y.row(i) - Y.row(j)).transpose()).squaredNorm();
      ASSERT_NEAR(K(i, j), std::exp(-0.5 * gamma * d2), 1e-9) << i << ", " << j;
    }
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Matrix>(K).eigenvalues().minCoeff(), -1e-9);

  FitOptions o;
  o.back_constraints = BackConstraintKind::Rbf;
  TrainingObjective f(Y, o);
  const Vector& t0 = f.initial_theta();
  ASSERT_TRUE(t0.allFinite());
  const Matrix X0 = pca_latent(Y, 2, o.seed);
  EXPECT_LT((f.latent(t0) - X0).cwiseAbs().maxCoeff(), 0.05);
  Vector g;
  EXPECT_TRUE(std::isfinite(f(t0, &g)));
  EXPECT_TRUE(g.allFinite());
  o.minimize.max_iters = 40;
  const FitResult r = fit_scaled_gplvm(Y, o);
  EXPECT_LT(r.model.X().cwiseAbs().maxCoeff(), 10.0);
}

// The whole training objective: dL/dA (back constraints), dL/dX through
// the dynamics and the topology prior (with back constraints it reaches A
// through K_bc, with dynamics the two add, with a sparse model it adds to
// the sparse objective's), and the dynamics kernel's log parameters.
TEST(TrainingObjective, GradientMatchesCentralDifferencesForEveryModelKind) {
  std::mt19937_64 rng(21);
  const Index n = 36, d = 5;
  Matrix Y = test::random_matrix(n, d, rng, 0.1);
  for (Index i = 0; i < n; ++i) {
    const double s = static_cast<double>(i);
    Y.row(i).head(3) += Eigen::RowVector3d(std::sin(0.2 * s), std::cos(0.2 * s), 0.1 * s);
  }
  struct Kind {
    BackConstraintKind bc;
    DynamicsKind dyn;
    int order;
    TopologyKind topology = TopologyKind::None;
    Index inducing = 0;
  };
  const auto bc = BackConstraintKind::Rbf, no_bc = BackConstraintKind::None;
  const auto gpdm = DynamicsKind::Gpdm, no_dyn = DynamicsKind::None;
  const auto lle = TopologyKind::Lle;
  for (const Kind kind : {Kind{bc, no_dyn, 1}, Kind{no_bc, gpdm, 1}, Kind{no_bc, DynamicsKind::Balanced, 2},
                          Kind{bc, gpdm, 1}, Kind{no_bc, no_dyn, 1, lle}, Kind{bc, no_dyn, 1, lle},
                          Kind{no_bc, gpdm, 1, lle}, Kind{bc, gpdm, 1, lle}, Kind{no_bc, no_dyn, 1, lle, 8}}) {
    FitOptions o;
    o.latent_dim = 2;
    o.sequences = {{0, 16}, {16, n}};
    o.back_constraints = kind.bc;
    o.dynamics = kind.dyn;
    o.dynamics_order = kind.order;
    o.topology = kind.topology;
    o.topology_neighbors = 6;
    o.topology_weight = 40.0;  // large enough that the prior's part of the gradient is not lost in L_GP's
    o.inducing = kind.inducing;
    TrainingObjective f(Y, o);
    Vector theta = f.initial_theta() + test::random_matrix(f.initial_theta().size(), 1, rng, 0.05);
    Vector g;
    const double v = f(theta, &g);
    ASSERT_TRUE(std::isfinite(v));
    EXPECT_NEAR(f(theta, nullptr), v, 1e-9 * std::abs(v));
    const Vector num = central_gradient([&](const Vector& t) { return f(t, nullptr); }, theta, 1e-6);
    EXPECT_LT(relative_error(g, num), 1e-5) << "bc " << static_cast<int>(kind.bc) << " dyn "
                                            << static_cast<int>(kind.dyn) << " topology "
                                            << static_cast<int>(kind.topology) << " inducing " << kind.inducing;
  }
}

TEST(TrainingObjective, FitsKeepTheirStructureThroughTheModelFile) {
  std::mt19937_64 rng(8);
  const Index n = 40;
  Matrix Y = test::random_matrix(n, 4, rng, 0.05);
  for (Index i = 0; i < n; ++i) {
    const double s = static_cast<double>(i);
    Y.row(i) += Eigen::RowVector4d(std::sin(0.2 * s), std::cos(0.2 * s), 0.3, 0.1 * static_cast<double>(i % 20));
  }
  FitOptions o;
  o.minimize.max_iters = 30;
  o.sequences = {{0, 20}, {20, n}};
  o.back_constraints = BackConstraintKind::Rbf;
  o.dynamics = DynamicsKind::Balanced;
  const FitResult r = fit_scaled_gplvm(Y, o);
  const ScaledGplvm& m = r.model;
  EXPECT_EQ(m.sequences(), o.sequences);
  EXPECT_EQ(m.trial_starts(), (std::vector<Index>{0, 20}));
  EXPECT_EQ(m.dynamics().kind, DynamicsKind::Balanced);
  EXPECT_DOUBLE_EQ(m.dynamics().weight, 4.0 / 2.0);
  ASSERT_TRUE(m.back_constraints().enabled());
  // The back projection of the training poses is the latent points.
  EXPECT_LT((m.back_project(Y) - m.X()).norm(), 1e-9 * (1 + m.X().norm()));

  const std::string path = ::testing::TempDir() + "dyn_bc.gplvm";
  m.save(path);
  const ScaledGplvm back = ScaledGplvm::load(path);
  std::remove(path.c_str());
  EXPECT_EQ(back.sequences(), m.sequences());
  EXPECT_EQ(back.dynamics().kind, m.dynamics().kind);
  EXPECT_EQ(back.dynamics().kernel.beta, m.dynamics().kernel.beta);
  EXPECT_EQ(back.back_constraints().A, m.back_constraints().A);
  EXPECT_EQ(back.back_project(Y.topRows(3)), m.back_project(Y.topRows(3)));
}
