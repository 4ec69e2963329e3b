#pragma once
// Seeded random inputs and a small skeleton shared by the C++ tests.
#include <random>

#include "gplvm_ik/skeleton.hpp"
#include "gplvm_ik/types.hpp"

namespace gplvm_ik::test {

inline Matrix random_matrix(Index rows, Index cols, std::mt19937_64& rng, double scale = 1.0) {
  std::normal_distribution<double> n(0.0, scale);
  Matrix m(rows, cols);
  for (Index i = 0; i < m.size(); ++i) m.data()[i] = n(rng);
  return m;
}

inline Vector random_positive(Index size, std::mt19937_64& rng, double lo, double hi) {
  std::uniform_real_distribution<double> u(lo, hi);
  Vector v(size);
  for (Index i = 0; i < size; ++i) v[i] = u(rng);
  return v;
}

// A 3-joint planar-ish arm (base translated and rotated, elbow, wrist) with
// an effector "tip" 0.1 past the wrist.
inline Skeleton arm() {
  Matrix offsets(3, 3);
  offsets << 0, 0, 0, 0, 0.3, 0, 0, 0.25, 0;
  Matrix fixed = Matrix::Zero(3, 4);
  fixed.col(0).setOnes();
  return Skeleton({"base", "elbow", "wrist"}, {-1, 0, 1}, offsets, fixed, {0}, {0, 1, 2},
                  {{"tip", 2, Eigen::Vector3d(0, 0.1, 0)}});
}

}  // namespace gplvm_ik::test
