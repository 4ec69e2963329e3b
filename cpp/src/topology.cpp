#include "gplvm_ik/topology.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>
#include <vector>

#include "detail/parallel.hpp"
#include "detail/validate.hpp"
#include "gplvm_ik/errors.hpp"

namespace gplvm_ik {

const char* to_string(TopologyKind kind) { return kind == TopologyKind::Lle ? "lle" : "none"; }

TopologyKind topology_from_string(const std::string& name) {
  if (name == "none" || name.empty()) return TopologyKind::None;
  if (name == "lle") return TopologyKind::Lle;
  detail::fail("topology must be None or 'lle'; got '" + name + "'");
}

namespace {

void check_neighbors(Index k, Index n) {
  if (k < 1 || k >= n) {
    std::ostringstream s;
    s << "topology_neighbors must be >= 1 and < N = " << n << " (the training frames); got " << k;
    detail::fail(s.str());
  }
}

void check_lambda(double lambda) {
  if (!(std::isfinite(lambda) && lambda >= 0)) {
    std::ostringstream s;
    s << "topology_weight (lambda) must be finite and >= 0; got " << lambda;
    detail::fail(s.str());
  }
}

}  // namespace

void validate_topology(const TopologySpec& spec, Index num_points) {
  if (!spec.enabled()) return;
  check_neighbors(spec.neighbors, num_points);
  check_lambda(spec.weight);
}

LleWeights lle_weights(const MatrixRef& Y, Index k, const VectorRef& scales, double regularization) {
  const Index n = Y.rows(), d = Y.cols();
  if (n < 2 || d < 1) detail::fail("Y must be [N, D] with N >= 2 and D >= 1; got " + detail::shape_of(Y));
  detail::require_finite("Y", Y);
  check_neighbors(k, n);
  if (scales.size() != d) {
    std::ostringstream s;
    s << "scales must have D = " << d << " entries; got " << scales.size();
    detail::fail(s.str());
  }
  for (Index c = 0; c < d; ++c)
    if (!(std::isfinite(scales[c]) && scales[c] >= 0)) {
      std::ostringstream s;
      s << "scales must be finite and >= 0; entry " << c << " is " << scales[c];
      detail::fail(s.str());
    }
  if (!(scales.array() > 0).any()) detail::fail("scales must have at least one entry > 0");
  if (!(std::isfinite(regularization) && regularization >= 0)) {
    std::ostringstream s;
    s << "the LLE regularization must be finite and >= 0; got " << regularization;
    detail::fail(s.str());
  }

  // The scaled poses, one per column (contiguous), columns of scale 0 left
  // out, centred (distances do not change; the norms below get smaller).
  std::vector<Index> used;
  for (Index c = 0; c < d; ++c)
    if (scales[c] > 0) used.push_back(c);
  const Index du = static_cast<Index>(used.size());
  Matrix S(du, n);
  for (Index r = 0; r < du; ++r) {
    const Index c = used[static_cast<size_t>(r)];
    S.row(r) = scales[c] * (Y.col(c).array() - Y.col(c).mean()).matrix().transpose();
  }
  const Vector norms = S.colwise().squaredNorm().transpose();
  const double largest = norms.maxCoeff();

  LleWeights W;
  W.neighbors.resize(n, k);
  W.weights.resize(n, k);
  // Candidates by |a|^2 + |b|^2 - 2 a.b from one product per block of rows
  // (a few GFLOP/s more than differences), then the k nearest among them by
  // the differences themselves, so duplicate poses are at distance exactly
  // 0 and ties go by index. `slack` bounds the product form's rounding
  // error twice over: every true k-nearest pose is a candidate. Rows are
  // independent: the answer does not depend on the thread count.
  constexpr Index kBlock = 64;
  constexpr double kEps = std::numeric_limits<double>::epsilon();
  std::vector<int> failed(static_cast<size_t>(n), 0);
  const double work = static_cast<double>(n) * static_cast<double>(n) * static_cast<double>(du);
  detail::parallel_parts(n, detail::loop_threads(work), [&](int, Index begin, Index end) {
    Matrix G(n, kBlock);
    Vector approx(n);
    std::vector<double> others(static_cast<size_t>(n));
    std::vector<Index> near;
    std::vector<double> exact(static_cast<size_t>(n));
    Matrix Z(du, k), C(k, k);
    const Vector ones = Vector::Ones(k);
    for (Index b0 = begin; b0 < end; b0 += kBlock) {
      const Index nb = std::min(kBlock, end - b0);
      G.leftCols(nb).noalias() = S.transpose() * S.middleCols(b0, nb);
      for (Index r = 0; r < nb; ++r) {
        const Index i = b0 + r;
        approx = (norms.array() + norms[i] - 2.0 * G.col(r).array()).matrix();
        approx[i] = std::numeric_limits<double>::infinity();  // not its own neighbour
        std::copy(approx.data(), approx.data() + n, others.begin());
        std::nth_element(others.begin(), others.begin() + (k - 1), others.end());
        const double slack = 16.0 * static_cast<double>(du + 4) * kEps * (norms[i] + largest);
        const double cut = others[static_cast<size_t>(k - 1)] + slack;
        near.clear();
        for (Index j = 0; j < n; ++j)
          if (approx[j] <= cut) {
            near.push_back(j);
            exact[static_cast<size_t>(j)] = (S.col(j) - S.col(i)).squaredNorm();
          }
        std::partial_sort(near.begin(), near.begin() + k, near.end(), [&](Index a, Index b) {
          const double da = exact[static_cast<size_t>(a)], db = exact[static_cast<size_t>(b)];
          return da < db || (da == db && a < b);
        });
        for (Index m = 0; m < k; ++m) {
          const Index j = near[static_cast<size_t>(m)];
          W.neighbors(i, m) = j;
          Z.col(m) = S.col(j) - S.col(i);
        }
        // C = Z^T Z by dot products: the same sums whatever BLAS is linked.
        for (Index b = 0; b < k; ++b)
          for (Index a = b; a < k; ++a) C(a, b) = C(b, a) = Z.col(a).dot(Z.col(b));
        const double trace = C.trace();
        C.diagonal().array() += trace > 0 ? regularization * trace : regularization;
        const Eigen::LLT<Matrix> llt(C);
        if (llt.info() != Eigen::Success) {
          failed[static_cast<size_t>(i)] = 1;
          continue;
        }
        const Vector w = llt.solve(ones);
        W.weights.row(i) = (w / w.sum()).transpose();
      }
    }
  });
  const auto bad = std::find(failed.begin(), failed.end(), 1);
  if (bad != failed.end())
    throw NumericalError("the local Gram matrix of pose " + std::to_string(bad - failed.begin()) +
                         " is singular (its neighbours are degenerate); use an LLE regularization > 0");
  return W;
}

TopologyPrior::TopologyPrior(LleWeights weights) : W_(std::move(weights)) {
  if (W_.neighbors.rows() != W_.weights.rows() || W_.neighbors.cols() != W_.weights.cols()) {
    std::ostringstream s;
    s << "LLE neighbors and weights must have one shape [N, k]; got " << detail::shape_of(W_.neighbors) << " and "
      << detail::shape_of(W_.weights);
    detail::fail(s.str());
  }
  const Index n = W_.num_points();
  if (n < 1 || W_.num_neighbors() < 1)
    detail::fail("LLE weights must be [N, k] with N, k >= 1; got " + detail::shape_of(W_.weights));
  detail::require_finite("LLE weights", W_.weights);
  for (Index i = 0; i < W_.neighbors.size(); ++i)
    if (W_.neighbors.data()[i] < 0 || W_.neighbors.data()[i] >= n) {
      std::ostringstream s;
      s << "LLE neighbor indices must lie in [0, N = " << n << "); got " << W_.neighbors.data()[i];
      detail::fail(s.str());
    }
}

void TopologyPrior::residual(const MatrixRef& X, double lambda) {
  const Index n = W_.num_points(), k = W_.num_neighbors();
  if (X.rows() != n || X.cols() < 1) {
    std::ostringstream s;
    s << "X must be [N, q] with N = " << n << " (the LLE weights' rows) and q >= 1; got " << detail::shape_of(X);
    detail::fail(s.str());
  }
  detail::require_finite("X", X);
  check_lambda(lambda);
  R_ = X;
  for (Index a = 0; a < X.cols(); ++a)
    for (Index m = 0; m < k; ++m)
      for (Index i = 0; i < n; ++i) R_(i, a) -= W_.weights(i, m) * X(W_.neighbors(i, m), a);
}

double TopologyPrior::value(const MatrixRef& X, double lambda) {
  residual(X, lambda);
  return 0.5 * lambda * R_.squaredNorm();
}

double TopologyPrior::value_and_gradient(const MatrixRef& X, double lambda, Matrix& grad) {
  const double v = value(X, lambda);
  const Index n = W_.num_points(), k = W_.num_neighbors();
  // (I - W)^T R: R itself, and each row's residual sent back, weighted, to
  // the neighbours it was reconstructed from.
  grad = lambda * R_;
  for (Index a = 0; a < X.cols(); ++a)
    for (Index m = 0; m < k; ++m)
      for (Index i = 0; i < n; ++i) grad(W_.neighbors(i, m), a) -= lambda * W_.weights(i, m) * R_(i, a);
  return v;
}

}  // namespace gplvm_ik
