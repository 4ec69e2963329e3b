#pragma once
// A symmetric matrix stored as the 4 x 4 tiles of its lower triangle, for
// the one N^2 product of every IK evaluation, v = K^-1 k(x): each entry is
// read once and used twice (v_i += S_ij k_j and v_j += S_ij k_i), so the
// product moves half the memory of a full matrix-vector product. The
// products are memory-bound, so half the bytes is about half the time (and
// at N = 500 the half fits the 2 MB L2 cache where the whole does not).
#include <vector>

#include "gplvm_ik/types.hpp"

namespace gplvm_ik::detail {

class PackedSymmetric {
 public:
  PackedSymmetric() = default;
  // Reads the lower triangle of S (N x N); the upper is taken to mirror it.
  explicit PackedSymmetric(const Matrix& S);

  Index size() const { return n_; }
  // N rounded up to whole tiles: the length of the vectors multiply takes.
  Index padded_size() const { return 4 * blocks_; }
  // out = S k for k and out of padded_size() entries, k zero past N (out
  // is then zero there too); out must not alias k. Dispatches at run time
  // to an AVX2 + FMA build where the CPU has it (simd = false: the
  // portable loop, for tests). No allocation.
  void multiply(const double* k, double* out, bool simd = true) const;

 private:
  Index n_ = 0, blocks_ = 0;  // blocks_ = ceil(N / 4)
  // Block column b holds tiles (b, b), (b + 1, b), ...; tile (r, b) stores
  // S[4r + i, 4b + c] at 4c + i (column-major), zero past N.
  std::vector<double> tiles_;
};

}  // namespace gplvm_ik::detail
