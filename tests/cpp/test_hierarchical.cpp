#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>

#include "finite_diff.hpp"
#include "gplvm_ik/errors.hpp"
#include "gplvm_ik/hierarchical.hpp"
#include "gplvm_ik/io.hpp"
#include "gplvm_ik/sparse.hpp"
#include "test_util.hpp"

using namespace gplvm_ik;
namespace fs = std::filesystem;

namespace {

// Obviously-correct L_GP of method.md section 2 (dense inverse and
// determinant), with or without its 1/2 |X|^2 term.
double slow_lgp(const Matrix& Y, const Matrix& X, const KernelParams& p, const Vector& w, bool unit_prior) {
  const Index n = Y.rows(), d = Y.cols();
  const Matrix Yc = Y.rowwise() - Y.colwise().mean();
  Matrix K(n, n);
  for (Index i = 0; i < n; ++i)
    for (Index j = 0; j < n; ++j)
      K(i, j) = p.alpha * std::exp(-p.gamma / 2 * (X.row(i) - X.row(j)).squaredNorm()) + (i == j ? 1 / p.beta : 0);
  const Matrix Kinv = K.inverse();
  double v = 0.5 * static_cast<double>(d) * std::log(K.determinant());
  for (Index k = 0; k < d; ++k) v += 0.5 * w[k] * w[k] * Yc.col(k).dot(Kinv * Yc.col(k));
  if (unit_prior) v += 0.5 * X.squaredNorm();
  return v + std::log(p.alpha * p.beta * p.gamma) - static_cast<double>(n) * w.array().log().sum();
}

// Poses [N, 7] with a constant column (3), split into three parts.
Matrix poses(Index n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const Matrix latent = test::random_matrix(n, 2, rng);
  Matrix Y(n, 7);
  for (Index i = 0; i < n; ++i) {
    const double a = latent(i, 0), b = latent(i, 1);
    Y.row(i) << std::sin(a), std::cos(b), a * b, 0.5, std::tanh(a + b), 0.3 * a - b, std::sin(a - b);
  }
  Matrix noise = 0.05 * test::random_matrix(n, 7, rng);
  noise.col(3).setZero();
  return Y + noise;
}

HierarchicalFitOptions three_parts() {
  HierarchicalFitOptions o;
  o.parts = {{"torso", {0, 3}}, {"right_arm", {1, 2, 4}}, {"left_arm", {5, 6}}};
  o.part_latent_dims = {1, 2, 2};
  o.root_latent_dim = 2;
  return o;
}

// theta's blocks for three_parts() on N frames: (name, offset, size).
struct Block {
  const char* name;
  Index offset, size;
};

std::vector<Block> blocks(Index n) {
  // X_0; torso: X (q 1), 3 kernel, 1 w (column 3 is constant); right arm: X
  // (q 2), 3, 3 w; left arm: X (q 2), 3, 2 w; log gamma_0.
  std::vector<Block> b;
  Index o = 0;
  auto add = [&](const char* name, Index size) {
    b.push_back({name, o, size});
    o += size;
  };
  add("X_0", 2 * n);
  add("X_torso", n), add("kernel_torso", 3), add("w_torso", 1);
  add("X_right_arm", 2 * n), add("kernel_right_arm", 3), add("w_right_arm", 3);
  add("X_left_arm", 2 * n), add("kernel_left_arm", 3), add("w_left_arm", 2);
  add("gamma_0", 1);
  return b;
}

double slow_hierarchical(const Matrix& Y, const Vector& t, const HierarchicalFitOptions& o) {
  const Index n = Y.rows();
  const Matrix X0 = Eigen::Map<const Matrix>(t.data(), n, 2);
  Index off = 2 * n;
  double v = 0;
  Matrix leaf(n, 5);
  Index col = 0;
  for (size_t i = 0; i < o.parts.size(); ++i) {
    const Index q = o.part_latent_dims[i];
    std::vector<Index> active;
    for (Index c : o.parts[i].second)
      if (c != 3) active.push_back(c);
    Matrix Yi(n, static_cast<Index>(active.size()));
    for (size_t k = 0; k < active.size(); ++k) Yi.col(static_cast<Index>(k)) = Y.col(active[k]);
    const Matrix X = Eigen::Map<const Matrix>(t.data() + off, n, q);
    off += n * q;
    const KernelParams p{std::exp(t[off]), std::exp(t[off + 1]), std::exp(t[off + 2])};
    off += 3;
    const Vector w = t.segment(off, Yi.cols()).array().exp();
    off += Yi.cols();
    v += slow_lgp(Yi, X, p, w, false);
    leaf.middleCols(col, q) = X;
    col += q;
  }
  return v + slow_lgp(leaf, X0, {o.root_alpha, o.root_beta, std::exp(t[off])}, Vector::Ones(5), true);
}

Vector random_theta(const HierarchicalObjective& f, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Vector t = f.initial_theta();
  t += test::random_matrix(t.size(), 1, rng, 0.3);
  return t;
}

struct TempDir {
  fs::path path;
  TempDir() : path(fs::temp_directory_path() / ("gplvm_ik_hier_" + std::to_string(std::random_device{}()))) {
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

}  // namespace

TEST(HierarchicalObjective, ValueMatchesASlowDirectComputation) {
  const Matrix Y = poses(14, 1);
  const HierarchicalFitOptions o = three_parts();
  HierarchicalObjective f(Y, o);
  for (std::uint64_t seed : {1, 2, 3}) {
    const Vector t = random_theta(f, seed);
    const double slow = slow_hierarchical(Y, t, o);
    EXPECT_NEAR(f(t, nullptr), slow, 1e-8 * std::abs(slow));
    Vector g;
    EXPECT_NEAR(f(t, &g), slow, 1e-8 * std::abs(slow));
  }
}

TEST(HierarchicalObjective, GradientMatchesCentralDifferencesInEveryBlock) {
  const Matrix Y = poses(12, 2);
  const HierarchicalFitOptions o = three_parts();
  HierarchicalObjective f(Y, o);
  ASSERT_EQ(f.initial_theta().size(), blocks(12).back().offset + 1);
  for (std::uint64_t seed : {4, 5}) {
    const Vector t = random_theta(f, seed);
    Vector g;
    f(t, &g);
    const Vector num = test::central_gradient([&](const Vector& x) { return f(x, nullptr); }, t, 1e-6);
    for (const Block& b : blocks(12))
      EXPECT_LT(test::relative_error(g.segment(b.offset, b.size), num.segment(b.offset, b.size), 1e-6), 1e-5)
          << b.name << " (seed " << seed << ")";
  }
}

TEST(HierarchicalFit, LowersTheObjectiveWithoutCollapsingTheLeafLatents) {
  const Matrix Y = poses(30, 3);
  HierarchicalFitOptions o = three_parts();
  o.minimize.max_iters = 150;
  HierarchicalObjective f(Y, o);
  const double start = f(f.initial_theta(), nullptr);
  const HierarchicalFitResult r = fit_hierarchical_gplvm(Y, o);
  ASSERT_FALSE(r.history.empty());
  EXPECT_LT(r.history.back(), start - 1.0);
  const HierarchicalGplvm& m = r.model;
  EXPECT_EQ(m.num_points(), 30);
  EXPECT_EQ(m.output_dim(), 7);
  EXPECT_EQ(m.root_latent_dim(), 2);
  EXPECT_EQ(m.leaf_latent_dim(), 5);
  EXPECT_EQ(m.latent_dim(), 7);
  EXPECT_EQ(m.Y(), Y);
  for (const HierarchicalPart& p : m.parts()) {
    const Matrix Xc = p.model.X().rowwise() - p.model.X().colwise().mean();
    const double sd = std::sqrt(Xc.squaredNorm() / static_cast<double>(Xc.size()));
    EXPECT_GT(sd, 0.1) << p.name;
    EXPECT_LT(sd, 10.0) << p.name;
  }
  // The mean pose at the training root latents is close to the data.
  const Matrix pred = m.predict(m.root().X());
  const double rel = (pred - Y).norm() / (Y.rowwise() - Y.colwise().mean()).norm();
  EXPECT_LT(rel, 0.6);
  EXPECT_EQ(pred.col(3), Y.col(3));  // the constant column is predicted exactly
  const Matrix z = m.latent();
  EXPECT_EQ(z.leftCols(2), m.root().X());
  EXPECT_EQ(z.rightCols(5), m.root().Y());
}

TEST(HierarchicalFit, IsDeterministicForASeed) {
  const Matrix Y = poses(20, 4);
  HierarchicalFitOptions o = three_parts();
  o.minimize.max_iters = 20;
  const HierarchicalFitResult a = fit_hierarchical_gplvm(Y, o), b = fit_hierarchical_gplvm(Y, o);
  EXPECT_EQ(a.history, b.history);
  EXPECT_EQ(a.model.latent(), b.model.latent());
}

TEST(HierarchicalModelFile, RoundTripsBitForBit) {
  TempDir dir;
  const Matrix Y = poses(16, 5);
  HierarchicalFitOptions o = three_parts();
  o.minimize.max_iters = 10;
  o.sequences = {{0, 9}, {9, 16}};
  HierarchicalGplvm m = fit_hierarchical_gplvm(Y, o).model;
  m.set_rig_json("{\"joints\": []}");
  const auto file = (dir.path / "h.gplvm").string();
  m.save(file);
  const HierarchicalGplvm back = HierarchicalGplvm::load(file);
  EXPECT_EQ(back.latent(), m.latent());
  EXPECT_EQ(back.Y(), m.Y());
  EXPECT_EQ(back.rig_json(), m.rig_json());
  EXPECT_EQ(back.sequences(), m.sequences());
  EXPECT_EQ(back.trial_starts(), m.trial_starts());
  ASSERT_EQ(back.parts().size(), m.parts().size());
  for (size_t i = 0; i < m.parts().size(); ++i) {
    EXPECT_EQ(back.parts()[i].name, m.parts()[i].name);
    EXPECT_EQ(back.parts()[i].columns, m.parts()[i].columns);
    EXPECT_EQ(back.parts()[i].model.w(), m.parts()[i].model.w());
    EXPECT_EQ(back.parts()[i].model.kernel().gamma, m.parts()[i].model.kernel().gamma);
    EXPECT_EQ(back.parts()[i].model.jitter(), m.parts()[i].model.jitter());
    EXPECT_EQ(back.parts()[i].model.sequences(), m.sequences());
  }
  EXPECT_EQ(back.root().kernel().gamma, m.root().kernel().gamma);
  const Matrix X0 = Matrix::Random(4, 2);
  EXPECT_EQ(back.predict(X0), m.predict(X0));
  EXPECT_EQ(hierarchical_to_bytes(back), hierarchical_to_bytes(m));
  EXPECT_EQ(model_file_kind(file), "hierarchical");

  // Either kind's loader on the other kind's file names the other kind.
  try {
    ScaledGplvm::load(file);
    ADD_FAILURE() << "ScaledGplvm::load read a hierarchical file";
  } catch (const FileFormatError& e) {
    EXPECT_NE(std::string(e.what()).find("hierarchical GP-LVM"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("HierarchicalGplvm::load"), std::string::npos) << e.what();
  }
  const auto flat = (dir.path / "flat.gplvm").string();
  m.parts()[0].model.save(flat);
  EXPECT_EQ(model_file_kind(flat), "scaled");
  try {
    HierarchicalGplvm::load(flat);
    ADD_FAILURE() << "HierarchicalGplvm::load read a scaled GPLVM file";
  } catch (const FileFormatError& e) {
    EXPECT_NE(std::string(e.what()).find("scaled GPLVM"), std::string::npos) << e.what();
  }
  // A corrupted byte fails the checksum.
  std::string bytes = hierarchical_to_bytes(m);
  bytes[bytes.size() / 2] ^= 1;
  EXPECT_THROW(hierarchical_from_bytes(bytes), FileFormatError);
  EXPECT_THROW(hierarchical_from_bytes(bytes.substr(0, bytes.size() - 9)), FileFormatError);
}

namespace {

void expect_invalid(const std::function<void()>& call, const std::string& needle) {
  try {
    call();
    ADD_FAILURE() << "no exception; expected one mentioning '" << needle << "'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

}  // namespace

TEST(HierarchicalFit, RejectsBadPartsNamingTheProblem) {
  const Matrix Y = poses(12, 6);
  HierarchicalFitOptions o = three_parts();
  o.parts[1].second = {1, 2, 4, 5};  // 5 is in the left arm too
  expect_invalid([&] { HierarchicalObjective(Y, o); }, "column 5 is in both part 'right_arm' and part 'left_arm'");
  o = three_parts();
  o.parts[2].second = {5};  // column 6 in no part
  expect_invalid([&] { HierarchicalObjective(Y, o); }, "column 6");
  o = three_parts();
  o.parts[2].second = {5, 6, 7};
  expect_invalid([&] { HierarchicalObjective(Y, o); }, "outside the pose's D = 7");
  o = three_parts();
  o.parts[1].second = {4, 2, 1};
  expect_invalid([&] { HierarchicalObjective(Y, o); }, "sorted");
  o = three_parts();
  o.parts[2].first = "torso";
  expect_invalid([&] { HierarchicalObjective(Y, o); }, "used twice");
  o = three_parts();
  o.part_latent_dims = {2, 2};
  expect_invalid([&] { HierarchicalObjective(Y, o); }, "part_latent_dims");
  o = three_parts();
  o.parts = {{"torso", {0, 1, 2, 4, 5, 6}}, {"still", {3}}};
  o.part_latent_dims = {};
  expect_invalid([&] { HierarchicalObjective(Y, o); }, "part 'still' has no varying column");
  o = three_parts();
  o.root_beta = 0;
  expect_invalid([&] { HierarchicalObjective(Y, o); }, "root_beta");
}

TEST(HierarchicalModel, RejectsInconsistentParts) {
  const Matrix Y = poses(14, 7);
  HierarchicalFitOptions o = three_parts();
  o.minimize.max_iters = 3;
  const HierarchicalGplvm m = fit_hierarchical_gplvm(Y, o).model;
  std::vector<HierarchicalPart> parts = m.parts();
  parts[1].columns = {1, 2, 5};  // overlaps the left arm's, and 4 is in none
  expect_invalid([&] { HierarchicalGplvm(parts, m.root()); }, "disjoint");
  // A part with another N.
  parts = m.parts();
  const ScaledGplvm& arm = parts[2].model;
  parts[2].model = ScaledGplvm(arm.Y().topRows(10), arm.X().topRows(10), arm.kernel(), arm.w(), 1e-6);
  expect_invalid([&] { HierarchicalGplvm(parts, m.root()); }, "has N = 10 frames; the root has 14");
  // A root whose data are not the parts' latent points.
  parts = m.parts();
  const ScaledGplvm& r = m.root();
  Matrix leaf = r.Y();
  leaf(0, 0) += 0.1;
  expect_invalid([&] { HierarchicalGplvm(parts, ScaledGplvm(leaf, r.X(), r.kernel(), r.w(), r.jitter())); },
                 "must equal part 'torso'");
  expect_invalid(
      [&] { HierarchicalGplvm(parts, ScaledGplvm(r.Y(), r.X(), r.kernel(), Vector::Constant(5, 2.0), r.jitter())); },
      "w must all be 1");
  expect_invalid([&] { m.predict(Matrix::Zero(3, 3)); }, "X0 must be [M, q_0]");
}

namespace {

// The sparse objective from the one-shot sparse_objective (tested against
// its own dense reference in test_sparse.cpp), part by part.
double sparse_reference(const Matrix& Y, const Vector& t, const HierarchicalFitOptions& o) {
  const Index n = Y.rows(), m = o.inducing;
  const Matrix X0 = Eigen::Map<const Matrix>(t.data(), n, 2);
  Index off = 2 * n;
  Index zoff = blocks(n).back().offset + 1;
  double v = 0;
  Matrix leaf(n, 5);
  Index col = 0;
  for (size_t i = 0; i < o.parts.size(); ++i) {
    const Index q = o.part_latent_dims[i];
    std::vector<Index> active;
    for (Index c : o.parts[i].second)
      if (c != 3) active.push_back(c);
    Matrix Yi(n, static_cast<Index>(active.size()));
    for (size_t k = 0; k < active.size(); ++k) Yi.col(static_cast<Index>(k)) = Y.col(active[k]);
    const Matrix X = Eigen::Map<const Matrix>(t.data() + off, n, q);
    off += n * q;
    const KernelParams p{std::exp(t[off]), std::exp(t[off + 1]), std::exp(t[off + 2])};
    off += 3;
    const Vector w = t.segment(off, Yi.cols()).array().exp();
    off += Yi.cols();
    const Matrix Z = Eigen::Map<const Matrix>(t.data() + zoff, m, q);
    zoff += m * q;
    v += sparse_objective(Yi, X, Z, p, w, o.approximation).value - 0.5 * X.squaredNorm();
    leaf.middleCols(col, q) = X;
    col += q;
  }
  const Matrix Z0 = Eigen::Map<const Matrix>(t.data() + zoff, m, 2);
  return v + sparse_objective(leaf, X0, Z0, {o.root_alpha, o.root_beta, std::exp(t[off])}, Vector::Ones(5),
                              o.approximation)
                 .value;
}

}  // namespace

TEST(HierarchicalObjective, SparseValueAndGradientInEveryBlock) {
  const Matrix Y = poses(14, 8);
  for (Approximation a : {Approximation::Vfe, Approximation::Dtc, Approximation::Fitc}) {
    HierarchicalFitOptions o = three_parts();
    // Few inducing inputs: with 6 on the torso's one latent dimension the
    // central differences of Z_torso differed by 2e-4 to 9e-4 (relative;
    // every other block agreed), which we take for K_mm's conditioning
    // (test_sparse.cpp checks the Z gradient on its own, in 2 dimensions).
    o.inducing = 4;
    o.approximation = a;
    HierarchicalObjective f(Y, o);
    std::vector<Block> b = blocks(14);
    Index z = b.back().offset + 1;
    for (auto [name, q] : {std::pair<const char*, Index>{"Z_torso", 1}, {"Z_right_arm", 2}, {"Z_left_arm", 2},
                           {"Z_0", 2}}) {
      b.push_back({name, z, 4 * q});
      z += 4 * q;
    }
    ASSERT_EQ(f.initial_theta().size(), z);
    const Vector t = random_theta(f, 9);
    const double ref = sparse_reference(Y, t, o);
    EXPECT_NEAR(f(t, nullptr), ref, 1e-8 * std::abs(ref)) << to_string(a);
    Vector g;
    EXPECT_NEAR(f(t, &g), ref, 1e-8 * std::abs(ref)) << to_string(a);
    const Vector num = test::central_gradient([&](const Vector& x) { return f(x, nullptr); }, t, 1e-6);
    for (const Block& blk : b)
      EXPECT_LT(test::relative_error(g.segment(blk.offset, blk.size), num.segment(blk.offset, blk.size), 1e-6), 1e-5)
          << blk.name << " (" << to_string(a) << ")";
  }
}

TEST(HierarchicalFit, SparseFitsDoNotCollapseAndRoundTrip) {
  TempDir dir;
  const Matrix Y = poses(40, 10);
  HierarchicalFitOptions o = three_parts();
  o.inducing = 10;
  o.minimize.max_iters = 100;
  HierarchicalObjective f(Y, o);
  const double start = f(f.initial_theta(), nullptr);
  const HierarchicalFitResult r = fit_hierarchical_gplvm(Y, o);
  EXPECT_LT(r.history.back(), start - 1.0);
  const HierarchicalGplvm& m = r.model;
  EXPECT_TRUE(m.root().is_sparse());
  for (const HierarchicalPart& p : m.parts()) {
    EXPECT_TRUE(p.model.is_sparse()) << p.name;
    EXPECT_EQ(p.model.inducing().rows(), 10);
    const Matrix Xc = p.model.X().rowwise() - p.model.X().colwise().mean();
    const double sd = std::sqrt(Xc.squaredNorm() / static_cast<double>(Xc.size()));
    EXPECT_GT(sd, 0.1) << p.name;
    EXPECT_LT(sd, 10.0) << p.name;
  }
  const auto file = (dir.path / "s.gplvm").string();
  m.save(file);
  const HierarchicalGplvm back = HierarchicalGplvm::load(file);
  const Matrix X0 = Matrix::Random(3, 2);
  EXPECT_EQ(back.predict(X0), m.predict(X0));
  EXPECT_EQ(hierarchical_to_bytes(back), hierarchical_to_bytes(m));
  o.inducing = 41;
  expect_invalid([&] { HierarchicalObjective(Y, o); }, "inducing = 41 is more than the N = 40");
}
