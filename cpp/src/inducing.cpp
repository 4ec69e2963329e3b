// Initial inducing inputs for sparse models (sparse.hpp): k-means or a
// farthest-point subset of the (PCA) latent points.
#include <limits>
#include <string>
#include <vector>

#include "detail/random.hpp"
#include "detail/validate.hpp"
#include "gplvm_ik/sparse.hpp"

namespace gplvm_ik {

namespace {

// Squared distances from every row of X to the point c, min-folded into d.
void fold_distances(const MatrixRef& X, const Eigen::RowVectorXd& c, Vector& d) {
  for (Index i = 0; i < X.rows(); ++i) d[i] = std::min(d[i], (X.row(i) - c).squaredNorm());
}

Matrix farthest_points(const MatrixRef& X, Index m) {
  const Index n = X.rows();
  Matrix Z(m, X.cols());
  Index first = 0;
  (X.rowwise() - X.colwise().mean()).rowwise().squaredNorm().minCoeff(&first);
  Vector d = Vector::Constant(n, std::numeric_limits<double>::infinity());
  Index next = first;
  for (Index k = 0; k < m; ++k) {
    Z.row(k) = X.row(next);
    fold_distances(X, Z.row(k), d);
    d.maxCoeff(&next);
  }
  return Z;
}

Matrix kmeans(const MatrixRef& X, Index m, std::uint64_t seed) {
  const Index n = X.rows(), q = X.cols();
  detail::SplitMix64 rng(seed ^ 0x6b6d65616e73ull);
  // k-means++ seeding: each next centre drawn with probability ~ d^2.
  Matrix Z(m, q);
  Vector d = Vector::Constant(n, std::numeric_limits<double>::infinity());
  Z.row(0) = X.row(static_cast<Index>(rng.next() % static_cast<std::uint64_t>(n)));
  fold_distances(X, Z.row(0), d);
  for (Index k = 1; k < m; ++k) {
    const double total = d.sum();
    Index pick = 0;
    if (total > 0) {
      double u = rng.uniform() * total;
      for (pick = 0; pick < n - 1 && u > d[pick]; ++pick) u -= d[pick];
    } else {
      pick = static_cast<Index>(rng.next() % static_cast<std::uint64_t>(n));
    }
    Z.row(k) = X.row(pick);
    fold_distances(X, Z.row(k), d);
  }
  // Lloyd iterations.
  std::vector<Index> label(static_cast<size_t>(n), -1);
  Matrix sum(m, q);
  Vector count(m);
  for (int it = 0; it < 50; ++it) {
    bool changed = false;
    for (Index i = 0; i < n; ++i) {
      Index best = 0;
      (Z.rowwise() - X.row(i)).rowwise().squaredNorm().minCoeff(&best);
      if (label[static_cast<size_t>(i)] != best) changed = true;
      label[static_cast<size_t>(i)] = best;
    }
    if (!changed) break;
    sum.setZero();
    count.setZero();
    for (Index i = 0; i < n; ++i) {
      sum.row(label[static_cast<size_t>(i)]) += X.row(i);
      count[label[static_cast<size_t>(i)]] += 1;
    }
    for (Index k = 0; k < m; ++k)
      if (count[k] > 0) Z.row(k) = sum.row(k) / count[k];  // an empty cluster keeps its centre
  }
  return Z;
}

}  // namespace

void validate_inducing_init(const std::string& method) {
  if (method != "kmeans" && method != "farthest")
    detail::fail("inducing_init must be 'kmeans' or 'farthest'; got '" + method + "'");
}

Matrix initial_inducing(const MatrixRef& X, Index num_inducing, const std::string& method, std::uint64_t seed) {
  if (X.rows() < 1 || X.cols() < 1) detail::fail("X must be [N, q] with N, q >= 1; got " + detail::shape_of(X));
  detail::require_finite("X", X);
  if (num_inducing < 1 || num_inducing > X.rows()) {
    detail::fail("the number of inducing points must be in [1, N = " + std::to_string(X.rows()) + "]; got " +
                 std::to_string(num_inducing));
  }
  validate_inducing_init(method);
  if (method == "kmeans") return kmeans(X, num_inducing, seed);
  return farthest_points(X, num_inducing);
}

}  // namespace gplvm_ik
