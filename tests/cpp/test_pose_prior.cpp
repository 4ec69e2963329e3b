// The IK's pose priors (pose_prior.hpp): a blend's and a hierarchical
// model's density with its gradient by central differences, a blend whose
// weight is all one model's is that model exactly, and IkSolver over a
// hierarchical model meets its goals.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

#include "finite_diff.hpp"
#include "gplvm_ik/hierarchical.hpp"
#include "gplvm_ik/ik.hpp"
#include "test_util.hpp"

using namespace gplvm_ik;

namespace {

// Poses along a 1-D family of test::arm().
Matrix poses(Index n, double bend) {
  Matrix Y(n, 15);
  for (Index i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / static_cast<double>(n - 1);
    Y.row(i) << 0.01 * t, 0.0, 0.02 * t * t, std::cos(0.4 * t), std::sin(0.4 * t), 0.05 * t, 0.0,
        std::cos(bend * t), 0.1 * t, 0.0, std::sin(bend * t), std::cos(0.2 * t), 0.0, 0.03 * t, std::sin(0.2 * t);
  }
  return Y;
}

Matrix latent(Index n, Index q, double phase) {
  Matrix X(n, q);
  for (Index i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / static_cast<double>(n - 1);
    for (Index a = 0; a < q; ++a) X(i, a) = a == 0 ? 2 * t - 1 : 0.3 * std::sin(3 * t + phase * static_cast<double>(a));
  }
  return X;
}

// A hierarchical model by hand: the root's translation and rotation (7
// columns) one part, the elbow and wrist (8 columns) the other.
HierarchicalGplvm hierarchical(Index n) {
  const Matrix Y = poses(n, 0.6);
  std::vector<Index> torso{0, 1, 2, 3, 4, 5, 6}, limb{7, 8, 9, 10, 11, 12, 13, 14};
  auto part = [&](const std::vector<Index>& cols, double phase) {
    Matrix Yp(n, static_cast<Index>(cols.size()));
    for (size_t c = 0; c < cols.size(); ++c) Yp.col(static_cast<Index>(c)) = Y.col(cols[c]);
    return ScaledGplvm(Yp, latent(n, 2, phase), {1.0, 50.0, 2.0}, Vector::Ones(Yp.cols()));
  };
  std::vector<HierarchicalPart> parts;
  parts.push_back({"torso", torso, part(torso, 0.5)});
  parts.push_back({"limb", limb, part(limb, 1.5)});
  Matrix leaf(n, 4);
  leaf << parts[0].model.X(), parts[1].model.X();
  ScaledGplvm root(leaf, latent(n, 2, 2.5), {1.0, 100.0, 1.0}, Vector::Ones(4));
  return HierarchicalGplvm(std::move(parts), std::move(root));
}

void expect_gradient(const PosePrior& prior, const Vector& z, const Vector& ya) {
  const auto ws = prior.workspace();
  Vector gz(prior.latent_dim()), gy(prior.active_dim());
  const double value = prior.value_and_gradient(z, ya, *ws, gz, gy);
  EXPECT_NEAR(prior.value(z, ya, *ws), value, 1e-12 * (1 + std::abs(value)));
  const Vector nz = test::central_gradient([&](const Vector& v) { return prior.value(v, ya, *ws); }, z, 1e-5);
  const Vector ny = test::central_gradient([&](const Vector& v) { return prior.value(z, v, *ws); }, ya, 1e-5);
  EXPECT_LT(test::relative_error(gz, nz), 1e-6);
  EXPECT_LT(test::relative_error(gy, ny), 1e-6);
}

// A pose near the prior's centre at z: whitened noise of 0.3.
Vector near_centre(const PosePrior& prior, const Vector& z, std::mt19937_64& rng) {
  const auto ws = prior.workspace();
  prior.predict(z, *ws);
  const Vector noise = test::random_matrix(prior.active_dim(), 1, rng, 0.3);
  return ws->f + noise.cwiseQuotient(ws->prec.cwiseSqrt());
}

}  // namespace

TEST(PosePrior, BlendAndHierarchicalGradientsMatchCentralDifferences) {
  const Index n = 25;
  const ScaledGplvm a(poses(n, 0.6), latent(n, 2, 0.0), {1.0, 50.0, 2.0}, Vector::Ones(15));
  const ScaledGplvm b(poses(n, 0.9), latent(n, 3, 1.0), {0.8, 40.0, 1.5}, Vector::Constant(15, 1.3));
  const HierarchicalGplvm h = hierarchical(n);
  const auto flat_a = std::make_shared<const FlatPrior>(a), flat_b = std::make_shared<const FlatPrior>(b);
  const BlendPrior blend({flat_a, flat_b}, {0.3, 0.7});
  const HierarchicalPrior hier(h);
  ASSERT_EQ(blend.latent_dim(), 5);
  ASSERT_EQ(hier.latent_dim(), 6);
  std::mt19937_64 rng(26);
  for (int trial = 0; trial < 5; ++trial) {
    const Index i = 3 + 4 * trial;
    Vector zb(5);
    zb << a.X().row(i).transpose(), b.X().row(i).transpose();
    zb += test::random_matrix(5, 1, rng, 0.05);
    expect_gradient(blend, zb, near_centre(blend, zb, rng));
    const Vector zh = h.latent().row(i).transpose() + test::random_matrix(6, 1, rng, 0.05);
    expect_gradient(hier, zh, near_centre(hier, zh, rng));
  }
}

TEST(PosePrior, ABlendWithAllTheWeightOnOneModelIsThatModelsIkExactly) {
  const Index n = 30;
  const Skeleton s = test::arm();
  const ScaledGplvm a(poses(n, 0.6), latent(n, 2, 0.0), {1.0, 500.0, 2.0}, Vector::Ones(15));
  const ScaledGplvm b(poses(n, 0.9), latent(n, 3, 1.0), {1.0, 300.0, 1.5}, Vector::Ones(15));
  const auto blend = std::make_shared<const BlendPrior>(
      std::vector<std::shared_ptr<const PosePrior>>{std::make_shared<const FlatPrior>(b),
                                                    std::make_shared<const FlatPrior>(a)},
      std::vector<double>{0.0, 2.0});
  ASSERT_EQ(blend->kept(), std::vector<Index>{1});
  const IkSolver alone(a, s, {"tip"}), blended(blend, s, {"tip"});
  IkWorkspace wa(alone), wb(blended);
  SkeletonWorkspace sw(s);
  for (Index i : {4, 13, 27}) {
    const Vector y = poses(n, 0.8).row(i).transpose();
    const std::vector<IkGoal> goals{{s.effector_position(y, 0, sw), 0.0}};
    const IkResult r = alone.solve(goals, alone.home_latent(), alone.predicted_pose(alone.home_latent()), wa);
    const IkResult q = blended.solve(goals, blended.home_latent(), blended.predicted_pose(blended.home_latent()), wb);
    EXPECT_EQ(r.status, q.status);
    EXPECT_EQ(r.x, q.x);
    EXPECT_EQ(r.y, q.y);
    EXPECT_EQ(r.objective, q.objective);
  }
  auto blend_of_a = [&](std::vector<double> w) { return BlendPrior({std::make_shared<const FlatPrior>(a)}, w); };
  EXPECT_THROW(blend_of_a({0.0}), std::invalid_argument);
  EXPECT_THROW((blend_of_a({1.0, 1.0})), std::invalid_argument);
  EXPECT_THROW(blend_of_a({-1.0}), std::invalid_argument);
}

TEST(PosePrior, IkUnderAHierarchicalModelMeetsItsGoalsInBothFormulations) {
  const Index n = 30;
  const Skeleton s = test::arm();
  const HierarchicalGplvm h = hierarchical(n);
  SkeletonWorkspace sw(s);
  for (IkFormulation f : {IkFormulation::Reduced, IkFormulation::Joint}) {
    IkOptions o;
    o.formulation = f;
    const IkSolver solver(std::make_shared<const HierarchicalPrior>(h), s, {"tip"}, o);
    IkWorkspace ws(solver);
    for (Index i : {5, 17, 26}) {
      const Vector y = poses(n, 0.65).row(i).transpose();
      const std::vector<IkGoal> goals{{s.effector_position(y, 0, sw), 0.0}};
      const IkResult r = solver.solve(goals, solver.home_latent(), solver.predicted_pose(solver.home_latent()), ws);
      EXPECT_NE(r.status, IkStatus::Infeasible);
      EXPECT_LT(r.error, 1e-5 * solver.scale());
      EXPECT_EQ(r.x.size(), 6);
      EXPECT_TRUE(std::isfinite(r.objective));
    }
  }
}
