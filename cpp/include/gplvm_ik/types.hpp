#pragma once
// Shared Eigen aliases. Matrices are column-major (Eigen's default): a pose
// matrix Y[N, D] stores one frame per row, so a column Y.col(k) is one output
// dimension, which is what the per-dimension scales w_k act on.
#include <Eigen/Core>

namespace gplvm_ik {

using Index = Eigen::Index;
using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;
using MatrixRef = Eigen::Ref<const Eigen::MatrixXd>;
using VectorRef = Eigen::Ref<const Eigen::VectorXd>;

}  // namespace gplvm_ik
