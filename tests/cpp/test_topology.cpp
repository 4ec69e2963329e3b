// The LLE topology prior: the weights against a direct constrained
// least-squares solve and their properties, the prior against dense
// matrices and central differences, the whole training objective with it
// (alone, with back constraints, dynamics and a sparse model), bad input,
// and fits that keep it through their file.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <random>
#include <tuple>
#include <vector>

#include "finite_diff.hpp"
#include "gplvm_ik/errors.hpp"
#include "gplvm_ik/io.hpp"
#include "gplvm_ik/topology.hpp"
#include "gplvm_ik/training.hpp"
#include "test_util.hpp"

using namespace gplvm_ik;
using test::central_gradient;
using test::relative_error;

namespace {

// W as a dense N x N matrix.
Matrix dense(const LleWeights& W) {
  Matrix M = Matrix::Zero(W.num_points(), W.num_points());
  for (Index i = 0; i < W.num_points(); ++i)
    for (Index m = 0; m < W.num_neighbors(); ++m) M(i, W.neighbors(i, m)) += W.weights(i, m);
  return M;
}

// The k nearest other rows of Y in the scaled metric, by sorting all of them.
std::vector<Index> nearest(const Matrix& Y, const Vector& scales, Index i, Index k) {
  std::vector<std::pair<double, Index>> d;
  for (Index j = 0; j < Y.rows(); ++j)
    if (j != i) d.emplace_back((scales.asDiagonal() * (Y.row(j) - Y.row(i)).transpose()).squaredNorm(), j);
  std::sort(d.begin(), d.end());
  std::vector<Index> out;
  for (Index m = 0; m < k; ++m) out.push_back(d[static_cast<size_t>(m)].second);
  return out;
}

// The LLE weights of pose i over the given neighbours written as the
// constrained least squares min |sum_j w_j (y_j - y_i)|^2 + r |w|^2 subject
// to sum_j w_j = 1, solved through its KKT system by full-pivot LU.
Vector kkt_weights(const Matrix& Y, const Vector& scales, Index i, const std::vector<Index>& nb, double reg) {
  const Index k = static_cast<Index>(nb.size());
  Matrix Z(k, Y.cols());
  for (Index m = 0; m < k; ++m) Z.row(m) = (Y.row(nb[static_cast<size_t>(m)]) - Y.row(i)) * scales.asDiagonal();
  Matrix C = Z * Z.transpose();
  const double tr = C.trace();
  C.diagonal().array() += tr > 0 ? reg * tr : reg;
  Matrix KKT = Matrix::Zero(k + 1, k + 1);
  KKT.topLeftCorner(k, k) = 2 * C;
  KKT.block(0, k, k, 1).setOnes();
  KKT.block(k, 0, 1, k).setOnes();
  Vector rhs = Vector::Zero(k + 1);
  rhs[k] = 1;
  return KKT.fullPivLu().solve(rhs).head(k);
}

double reconstruction_error(const Matrix& Y, const LleWeights& W, Index i) {
  Eigen::RowVectorXd r = Y.row(i);
  for (Index m = 0; m < W.num_neighbors(); ++m) r -= W.weights(i, m) * Y.row(W.neighbors(i, m));
  return r.norm();
}

// Poses along two noisy loops (two "trials"), D = 6.
Matrix loop_poses(Index n, std::mt19937_64& rng) {
  Matrix Y = test::random_matrix(n, 6, rng, 0.05);
  for (Index i = 0; i < n; ++i) {
    const double t = 0.25 * static_cast<double>(i % (n / 2));
    Y.row(i) += Eigen::RowVectorXd::LinSpaced(6, 0.5, 3.0).cwiseProduct(
        (Eigen::RowVectorXd(6) << std::sin(t), std::cos(t), std::sin(2 * t), 0.3 * t, std::cos(t) * std::sin(t),
         i < n / 2 ? 0.0 : 0.2)
            .finished());
  }
  return Y;
}

}  // namespace

TEST(LleWeights, MatchADirectConstrainedLeastSquaresSolveOverTheNearestPoses) {
  std::mt19937_64 rng(2);
  const Index n = 40, k = 5;
  const Matrix Y = loop_poses(n, rng);
  const Vector scales = test::random_positive(6, rng, 0.5, 2.0);
  const LleWeights W = lle_weights(Y, k, scales);
  ASSERT_EQ(W.num_points(), n);
  ASSERT_EQ(W.num_neighbors(), k);
  for (Index i = 0; i < n; ++i) {
    const std::vector<Index> want = nearest(Y, scales, i, k);
    for (Index m = 0; m < k; ++m) EXPECT_EQ(W.neighbors(i, m), want[static_cast<size_t>(m)]) << i;
    EXPECT_NEAR(W.weights.row(i).sum(), 1.0, 1e-13);
    const Vector kkt = kkt_weights(Y, scales, i, want, kLleRegularization);
    EXPECT_LT((W.weights.row(i).transpose() - kkt).norm(), 1e-10 * kkt.norm()) << i;
  }
  // The dense form of the sparse rows sums to 1 too (no neighbour listed twice).
  EXPECT_LT((dense(W).rowwise().sum().array() - 1.0).abs().maxCoeff(), 1e-13);
}

// Enough rows for several blocks and threads, spread far apart, in
// clusters of ten near-copies with k = 7: the product form of the distances
// (|a|^2 + |b|^2 - 2 a.b) cannot rank the copies, so which seven are the
// nearest must come from the candidates' exact differences.
TEST(LleWeights, FindTheNearestPosesAcrossBlocksAndThreadsAmongNearCopies) {
  std::mt19937_64 rng(3);
  const Index n = 310, d = 12, k = 7;
  Matrix Y(n, d);
  const Matrix centres = 1000.0 * test::random_matrix(n / 10 + 1, d, rng);
  for (Index i = 0; i < n; ++i) Y.row(i) = centres.row(i / 10) + test::random_matrix(1, d, rng, 1e-5);
  Y.row(100) = Y.row(37);  // and one exact duplicate
  const Vector scales = test::random_positive(d, rng, 0.5, 2.0);
  const LleWeights W = lle_weights(Y, k, scales);
  for (Index i = 0; i < n; ++i) {
    const std::vector<Index> want = nearest(Y, scales, i, k);
    for (Index m = 0; m < k; ++m) ASSERT_EQ(W.neighbors(i, m), want[static_cast<size_t>(m)]) << i << " " << m;
  }
  EXPECT_EQ(W.neighbors(37, 0), 100);
  EXPECT_EQ(W.neighbors(100, 0), 37);
}

TEST(LleWeights, ReconstructAPoseInTheAffineSpanOfItsNeighbours) {
  std::mt19937_64 rng(4);
  const Index k = 4;
  // Pose 0 is an affine (not convex: one weight negative) combination of
  // poses 1..4, which are near it; the rest are far away. Its differences
  // to them are then linearly dependent (C c = 0): the local Gram is
  // singular whenever a pose lies in the span, so a (tiny) regularisation
  // is needed to solve at all; it picks w = c.
  Matrix Y = 10.0 + 5.0 * test::random_matrix(20, 6, rng).array();
  Y.topRows(5) = test::random_matrix(5, 6, rng, 0.3);
  const Vector c = (Vector(4) << 0.5, 0.4, 0.3, -0.2).finished();
  Y.row(0) = c.transpose() * Y.middleRows(1, 4);
  const Vector ones = Vector::Ones(6);
  const LleWeights exact = lle_weights(Y, k, ones, 1e-12);
  EXPECT_LT(reconstruction_error(Y, exact, 0), 1e-9 * Y.row(0).norm());
  for (Index m = 0; m < k; ++m) EXPECT_NEAR(exact.weights(0, m), c[exact.neighbors(0, m) - 1], 1e-8);
  // The default regularisation trades a little reconstruction for smaller w.
  const LleWeights reg = lle_weights(Y, k, ones);
  EXPECT_GT(reconstruction_error(Y, reg, 0), 1e-3 * reconstruction_error(Y, exact, 0) + 1e-8);
  EXPECT_LT(reconstruction_error(Y, reg, 0), 1e-1 * Y.row(0).norm());
  // A pose at the centroid of its neighbours is reconstructed exactly even
  // with the default regularisation (uniform weights minimise both terms).
  Y.row(0) = Y.middleRows(1, 4).colwise().mean();
  const LleWeights centroid = lle_weights(Y, k, ones);
  EXPECT_LT(reconstruction_error(Y, centroid, 0), 1e-12);
  for (Index m = 0; m < k; ++m) EXPECT_NEAR(centroid.weights(0, m), 0.25, 1e-12);
}

TEST(LleWeights, DuplicatePosesAndSingularLocalGramsGiveFiniteWeights) {
  std::mt19937_64 rng(6);
  Matrix Y = test::random_matrix(30, 3, rng);
  Y.row(7) = Y.row(3);
  Y.row(12) = Y.row(3);  // pose 3 has two exact duplicates
  for (Index i = 20; i < 24; ++i) Y.row(i) = Y.row(19);  // five copies of one pose
  const Vector ones = Vector::Ones(3);
  const LleWeights W = lle_weights(Y, 4, ones);  // k > D: every local Gram is singular
  EXPECT_TRUE(W.weights.allFinite());
  EXPECT_LT((W.weights.rowwise().sum().array() - 1.0).abs().maxCoeff(), 1e-13);
  // Duplicates are at distance 0: the nearest neighbours, lowest index first.
  EXPECT_EQ(W.neighbors(3, 0), 7);
  EXPECT_EQ(W.neighbors(3, 1), 12);
  EXPECT_EQ(W.neighbors(7, 0), 3);
  // Pose 19's neighbours are all copies of it: C = 0, uniform weights.
  for (Index m = 0; m < 4; ++m) {
    EXPECT_EQ(W.neighbors(19, m), 20 + m);
    EXPECT_DOUBLE_EQ(W.weights(19, m), 0.25);
  }
  for (Index i : {3, 7, 19}) {
    std::vector<Index> row;
    for (Index m = 0; m < 4; ++m) row.push_back(W.neighbors(i, m));
    const Vector kkt = kkt_weights(Y, ones, i, row, kLleRegularization);
    EXPECT_LT((W.weights.row(i).transpose() - kkt).norm(), 1e-10) << i;
  }
  // Without regularisation a singular local Gram is an error, not NaNs.
  EXPECT_THROW(lle_weights(Y, 4, ones, 0.0), NumericalError);
}

TEST(LleWeights, AreInvariantToTranslatingThePosesAndIgnoreColumnsOfScaleZero) {
  std::mt19937_64 rng(8);
  const Matrix Y = loop_poses(36, rng);
  const Vector scales = test::random_positive(6, rng, 0.5, 2.0);
  const LleWeights W = lle_weights(Y, 6, scales);
  const Eigen::RowVectorXd shift = 3.0 * test::random_matrix(1, 6, rng);
  const LleWeights moved = lle_weights(Y.rowwise() + shift, 6, scales);
  EXPECT_EQ(moved.neighbors, W.neighbors);
  EXPECT_LT((moved.weights - W.weights).cwiseAbs().maxCoeff(), 1e-9);
  // A column of scale 0 takes no part: changing it changes nothing.
  Vector s0 = scales;
  s0[2] = 0;
  Matrix Y2 = Y;
  Y2.col(2) = test::random_matrix(36, 1, rng, 100.0);
  const LleWeights a = lle_weights(Y, 6, s0), b = lle_weights(Y2, 6, s0);
  EXPECT_EQ(a.neighbors, b.neighbors);
  EXPECT_EQ(a.weights, b.weights);
  EXPECT_NE(a.neighbors, W.neighbors);  // and it did matter with its scale
}

TEST(TopologyPrior, IsZeroForAffineImagesOfPosesOnAQDimensionalSubspace) {
  std::mt19937_64 rng(10);
  const Index n = 50, q = 2, d = 7;
  // Y = X0 M + c: poses on a 2-dim affine subspace of R^7; X an affine
  // image of X0 (so of Y).
  const Matrix X0 = test::random_matrix(n, q, rng);
  const Matrix M = test::random_matrix(q, d, rng);
  const Eigen::RowVectorXd c = test::random_matrix(1, d, rng);
  const Matrix Y = (X0 * M).rowwise() + c;
  const Matrix A = test::random_matrix(q, q, rng);
  const Eigen::RowVectorXd b = test::random_matrix(1, q, rng);
  const Matrix X = (X0 * A).rowwise() + b;
  // k = 5 > q + 1 neighbours: every local Gram is singular (rank q); a tiny
  // regularisation picks the reconstruction that is exact on the subspace.
  TopologyPrior prior(lle_weights(Y, 5, Vector::Ones(d), 1e-12));
  EXPECT_LT(prior.value(X, 1.0), 1e-14 * X.squaredNorm());
  // Not for any X: a random one, or a nonlinear image of X0.
  EXPECT_GT(prior.value(test::random_matrix(n, q, rng), 1.0), 1.0);
  const Matrix bent = X0.array().square().matrix();
  EXPECT_GT(prior.value(bent, 1.0), 1e-3 * bent.squaredNorm());
}

TEST(TopologyPrior, ValueAndGradientMatchDenseMatricesAndCentralDifferences) {
  std::mt19937_64 rng(12);
  const Index n = 30, q = 3;
  const Matrix Y = loop_poses(n, rng);
  const LleWeights W = lle_weights(Y, 5, Vector::Ones(6));
  const Matrix Wd = dense(W), IW = Matrix::Identity(n, n) - Wd;
  TopologyPrior prior(W);
  const double lambda = 2.7;
  const Matrix X = test::random_matrix(n, q, rng);
  Matrix g;
  const double v = prior.value_and_gradient(X, lambda, g);
  EXPECT_NEAR(v, 0.5 * lambda * (IW * X).squaredNorm(), 1e-12 * v);
  EXPECT_NEAR(prior.value(X, lambda), v, 1e-14 * v);
  const Matrix want = lambda * IW.transpose() * IW * X;
  EXPECT_LT((g - want).norm(), 1e-12 * want.norm());
  const Vector x0 = Eigen::Map<const Vector>(X.data(), X.size());
  const Vector num = central_gradient(
      [&](const Vector& x) { return prior.value(Eigen::Map<const Matrix>(x.data(), n, q), lambda); }, x0);
  EXPECT_LT(relative_error(Eigen::Map<const Vector>(g.data(), g.size()), num), 1e-7);
  EXPECT_EQ(prior.value(X, 0.0), 0.0);
}

TEST(TopologyPrior, BadInputGivesErrorsNamingTheValue) {
  std::mt19937_64 rng(14);
  const Matrix Y = test::random_matrix(10, 3, rng);
  const Vector ones = Vector::Ones(3);
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message([&] { lle_weights(Y, 0, ones); }).find("got 0"), std::string::npos);
  EXPECT_NE(message([&] { lle_weights(Y, 10, ones); }).find("< N = 10"), std::string::npos);
  EXPECT_NE(message([&] { lle_weights(Y, 3, Vector::Ones(4)); }).find("D = 3"), std::string::npos);
  EXPECT_NE(message([&] { lle_weights(Y, 3, -ones); }).find("-1"), std::string::npos);
  EXPECT_NE(message([&] { lle_weights(Y, 3, Vector::Zero(3)); }).find("at least one"), std::string::npos);
  EXPECT_NE(message([&] { lle_weights(Y, 3, ones, -1.0); }).find("regularization"), std::string::npos);
  Matrix Ybad = Y;
  Ybad(2, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(message([&] { lle_weights(Ybad, 3, ones); }).find("finite"), std::string::npos);
  TopologyPrior prior(lle_weights(Y, 3, ones));
  EXPECT_NE(message([&] { prior.value(Matrix::Zero(10, 2), -0.5); }).find("-0.5"), std::string::npos);
  EXPECT_NE(message([&] { prior.value(Matrix::Zero(10, 2), std::numeric_limits<double>::infinity()); }).find("inf"),
            std::string::npos);
  EXPECT_NE(message([&] { prior.value(Matrix::Zero(9, 2), 1.0); }).find("[9, 2]"), std::string::npos);
  LleWeights broken = lle_weights(Y, 3, ones);
  broken.neighbors(4, 1) = 10;
  EXPECT_THROW(TopologyPrior{broken}, std::invalid_argument);

  FitOptions o;
  o.topology = TopologyKind::Lle;
  o.topology_neighbors = 10;
  EXPECT_NE(message([&] { TrainingObjective(Y, o); }).find("got 10"), std::string::npos);
  o.topology_neighbors = 3;
  o.topology_weight = -2.0;
  EXPECT_NE(message([&] { TrainingObjective(Y, o); }).find("got -2"), std::string::npos);
  o.topology_weight = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(message([&] { TrainingObjective(Y, o); }).find("nan"), std::string::npos);
  EXPECT_EQ(topology_from_string("lle"), TopologyKind::Lle);
  EXPECT_NE(message([&] { topology_from_string("isomap"); }).find("'isomap'"), std::string::npos);
}

// The training objective with the prior is the one without it plus L_topo
// at X(theta), and its gradient differs by exactly that of theta ->
// L_topo(X(theta)): a sharper check of the prior's part than the whole
// objective's central differences (test_dynamics.cpp, every model kind),
// where it is small against L_GP's.
TEST(TrainingObjective, WithATopologyPriorAddsItsValueAndGradientThroughX) {
  std::mt19937_64 rng(16);
  const Index n = 36;
  Matrix Y = loop_poses(n, rng);
  Y.col(4).setConstant(0.7);  // a constant column: left out of the metric
  for (const auto& [bc, dyn, inducing] : {std::tuple{BackConstraintKind::None, DynamicsKind::None, Index{0}},
                                          std::tuple{BackConstraintKind::Rbf, DynamicsKind::Gpdm, Index{0}},
                                          std::tuple{BackConstraintKind::None, DynamicsKind::None, Index{8}}}) {
    FitOptions o;
    o.sequences = {{0, n / 2}, {n / 2, n}};
    o.back_constraints = bc;
    o.dynamics = dyn;
    o.inducing = inducing;
    FitOptions with = o;
    with.topology = TopologyKind::Lle;
    with.topology_neighbors = 6;
    with.topology_weight = 40.0;
    TrainingObjective f(Y, with), f0(Y, o);
    const Vector theta = f.initial_theta() + test::random_matrix(f.initial_theta().size(), 1, rng, 0.05);
    Vector g, g0;
    const double v = f(theta, &g), v0 = f0(theta, &g0);
    TopologyPrior prior(topology_prior_weights(Y, 6));
    EXPECT_NEAR(v, v0 + prior.value(f.latent(theta), 40.0), 1e-9 * std::abs(v));
    const Vector topo = central_gradient([&](const Vector& t) { return prior.value(f.latent(t), 40.0); }, theta);
    EXPECT_GT(topo.norm(), 0.1);
    EXPECT_LT(relative_error(Vector(g - g0), topo), 1e-6) << "bc " << static_cast<int>(bc) << " dyn "
                                                         << static_cast<int>(dyn) << " inducing " << inducing;
  }
}

TEST(TrainingObjective, TheDefaultTopologyWeightIsTheActiveDimensionsOverQ) {
  std::mt19937_64 rng(18);
  Matrix Y = loop_poses(30, rng);
  Y.col(1).setConstant(-2.0);  // D_a = 5
  FitOptions o;
  o.topology = TopologyKind::Lle;
  o.minimize.max_iters = 3;
  const FitResult r = fit_scaled_gplvm(Y, o);
  EXPECT_EQ(r.model.topology().kind, TopologyKind::Lle);
  EXPECT_EQ(r.model.topology().neighbors, kDefaultTopologyNeighbors);
  EXPECT_DOUBLE_EQ(r.model.topology().weight, 5.0 / 2.0);
  EXPECT_DOUBLE_EQ(default_topology_weight(5, 2), 2.5);
}

TEST(TrainingObjective, TopologyFitsAreDeterministicDifferFromPlainOnesAndKeepTheirSpecInTheFile) {
  std::mt19937_64 rng(20);
  const Index n = 40;
  const Matrix Y = loop_poses(n, rng);
  FitOptions o;
  o.minimize.max_iters = 40;
  o.sequences = {{0, 20}, {20, n}};
  o.topology = TopologyKind::Lle;
  o.topology_neighbors = 6;
  o.topology_weight = 3.5;
  const FitResult a = fit_scaled_gplvm(Y, o), b = fit_scaled_gplvm(Y, o);
  EXPECT_EQ(a.model.X(), b.model.X());
  FitOptions plain = o;
  plain.topology = TopologyKind::None;
  const FitResult p = fit_scaled_gplvm(Y, plain);
  EXPECT_GT((a.model.X() - p.model.X()).norm(), 1e-3 * p.model.X().norm());
  EXPECT_FALSE(p.model.topology().enabled());
  // The prior did its job: L_topo is lower at the topology fit's X.
  TopologyPrior prior(topology_prior_weights(Y, 6));
  EXPECT_LT(prior.value(a.model.X(), 1.0), prior.value(p.model.X(), 1.0));

  const ScaledGplvm back = model_from_bytes(model_to_bytes(a.model));
  EXPECT_EQ(back.topology().kind, TopologyKind::Lle);
  EXPECT_EQ(back.topology().neighbors, 6);
  EXPECT_EQ(back.topology().weight, 3.5);
  EXPECT_EQ(back.X(), a.model.X());
  const std::string path = ::testing::TempDir() + "topology.gplvm";
  p.model.save(path);
  EXPECT_FALSE(ScaledGplvm::load(path).topology().enabled());
  std::remove(path.c_str());

  // Combined with back constraints and dynamics, all three are kept.
  o.back_constraints = BackConstraintKind::Rbf;
  o.dynamics = DynamicsKind::Gpdm;
  o.minimize.max_iters = 10;
  const ScaledGplvm both = model_from_bytes(model_to_bytes(fit_scaled_gplvm(Y, o).model));
  EXPECT_TRUE(both.back_constraints().enabled());
  EXPECT_TRUE(both.dynamics().enabled());
  EXPECT_EQ(both.topology().weight, 3.5);
  // A saved spec that does not fit the data is a format error.
  ScaledGplvm m = a.model;
  EXPECT_THROW(m.set_topology(TopologySpec{TopologyKind::Lle, n, 1.0}), std::invalid_argument);
}
