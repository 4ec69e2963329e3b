#pragma once
// Seeded random inputs shared by the C++ tests.
#include <random>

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

}  // namespace gplvm_ik::test
