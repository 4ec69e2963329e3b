#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "detail/cross_product.hpp"
#include "detail/packed_symmetric.hpp"
#include "detail/rbf.hpp"
#include "gplvm_ik/kernel.hpp"
#include "test_util.hpp"

using namespace gplvm_ik;

TEST(Kernel, MatchesFormulaEntryByEntry) {
  std::mt19937_64 rng(1);
  const Matrix X = test::random_matrix(7, 3, rng);
  const KernelParams p{1.7, 40.0, 0.6};
  const Matrix K = kernel_matrix(X, p, 1e-3);
  for (Index i = 0; i < 7; ++i)
    for (Index j = 0; j < 7; ++j) {
      double d2 = 0;
      for (Index c = 0; c < 3; ++c) d2 += (X(i, c) - X(j, c)) * (X(i, c) - X(j, c));
      const double expected = p.alpha * std::exp(-p.gamma / 2 * d2) + (i == j ? 1 / p.beta + 1e-3 : 0.0);
      EXPECT_NEAR(K(i, j), expected, 1e-15);
    }
}

TEST(Kernel, CrossKernelHasNoNoise) {
  std::mt19937_64 rng(2);
  const Matrix X = test::random_matrix(4, 2, rng);
  const Matrix Kx = cross_kernel(X, X, {2.0, 10.0, 1.0});
  EXPECT_DOUBLE_EQ(Kx(1, 1), 2.0);
}

TEST(Kernel, RejectsBadParameters) {
  const Matrix X = Matrix::Zero(3, 2);
  EXPECT_THROW(kernel_matrix(X, {0.0, 1.0, 1.0}), std::invalid_argument);
  EXPECT_THROW(kernel_matrix(X, {1.0, -1.0, 1.0}), std::invalid_argument);
  EXPECT_THROW(kernel_matrix(X, {1.0, 1.0, NAN}), std::invalid_argument);
  EXPECT_THROW(cross_kernel(X, Matrix::Zero(2, 3), {1.0, 1.0, 1.0}), std::invalid_argument);
}

TEST(Kernel, FastExpIsWithinTwoUlpOfStdExp) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> wide(-745.0, 0.0), narrow(-5.0, 0.0);
  double worst = 0.0;
  for (int i = 0; i < 200000; ++i) {
    const double x = i % 2 ? wide(rng) : narrow(rng);
    const double expected = std::exp(x);
    const double got = detail::exp_nonpositive(x);
    if (x < -708.0) {
      EXPECT_EQ(got, 0.0) << x;
    } else {
      worst = std::max(worst, std::abs(got - expected) / expected);
    }
  }
  EXPECT_LT(worst, 2 * std::numeric_limits<double>::epsilon());
  EXPECT_EQ(detail::exp_nonpositive(0.0), 1.0);
}

TEST(Kernel, VectorisedFillMatchesKernelMatrix) {
  std::mt19937_64 rng(4);
  for (Index q : {1, 2, 5}) {
    const Matrix X = test::random_matrix(37, q, rng);
    Matrix E = Matrix::Zero(37, 37);
    Vector scratch(37);
    detail::rbf_lower(X, 0.8, E.data(), E.outerStride(), scratch.data());
    const Matrix K = cross_kernel(X, X, {1.0, 1.0, 0.8});
    EXPECT_LT((E.triangularView<Eigen::Lower>().toDenseMatrix() - Matrix(K.triangularView<Eigen::Lower>())).cwiseAbs().maxCoeff(), 1e-15);
  }
}

// The tiled symmetric product of IK's K^-1 k: both code paths against a
// plain dense product, for sizes with every remainder modulo the tile (4),
// and with an upper triangle that disagrees (only the lower is read).
TEST(PackedSymmetric, MatchesDenseProductOnBothPaths) {
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  for (Index n : {1, 2, 3, 4, 5, 7, 8, 13, 64, 250, 251}) {
    Matrix S(n, n);
    for (Index j = 0; j < n; ++j)
      for (Index i = j; i < n; ++i) S(i, j) = S(j, i) = normal(rng);
    Matrix lower_only = S;
    for (Index j = 1; j < n; ++j)
      for (Index i = 0; i < j; ++i) lower_only(i, j) = 1e6;  // ignored
    const detail::PackedSymmetric packed(lower_only);
    ASSERT_EQ(packed.size(), n);
    ASSERT_EQ(packed.padded_size() % 4, 0);
    ASSERT_LT(packed.padded_size() - n, 4);
    Vector k = Vector::Zero(packed.padded_size());
    for (Index i = 0; i < n; ++i) k[i] = normal(rng);
    const Vector want = S * k.head(n);
    for (bool simd : {true, false}) {
      Vector out = Vector::Constant(packed.padded_size(), 123.0);  // overwritten, not added to
      packed.multiply(k.data(), out.data(), simd);
      EXPECT_LE((out.head(n) - want).norm(), 1e-13 * (1.0 + want.norm())) << "n = " << n << " simd " << simd;
      EXPECT_EQ(out.tail(packed.padded_size() - n).norm(), 0.0) << "padding must stay zero";
    }
  }
}

// The thin product of IK's f(x) and df/dx: both code paths against Eigen,
// for every ragged row count modulo 4, odd and even column counts, and 1
// to 6 right-hand columns (the AVX2 path works in groups of 4).
TEST(CrossProduct, MatchesEigenOnBothPaths) {
  std::mt19937_64 rng(11);
  for (Index n : {1, 3, 4, 5, 8, 250, 251})
    for (Index m : {1, 2, 5, 47})
      for (Index p : {1, 2, 3, 4, 5, 6}) {
        const Matrix A = test::random_matrix(n, m, rng), B = test::random_matrix(n, p, rng);
        const Matrix want = A.transpose() * B;
        for (bool simd : {true, false}) {
          Matrix out = Matrix::Constant(m, p, 123.0);
          detail::cross_product(A.data(), n, m, B.data(), p, out.data(), simd);
          EXPECT_LE((out - want).norm(), 1e-13 * (1.0 + want.norm())) << n << " x " << m << " by " << p << " simd " << simd;
        }
      }
}

// One latent point's kernel column equals the formula entry by entry.
TEST(Kernel, ColumnOfOnePointMatchesFormula) {
  std::mt19937_64 rng(12);
  for (Index n : {1, 7, 250}) {
    const Matrix X = test::random_matrix(n, 3, rng);
    const Vector x = test::random_matrix(3, 1, rng);
    Vector k(n);
    detail::rbf_column(X, x.data(), 0.7, 1.9, k.data());
    for (Index i = 0; i < n; ++i)
      EXPECT_NEAR(k[i], 1.9 * std::exp(-0.35 * (X.row(i).transpose() - x).squaredNorm()), 4e-16 * 1.9) << i;
  }
}
