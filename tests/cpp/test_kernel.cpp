#include <gtest/gtest.h>

#include <cmath>
#include <random>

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
