#pragma once
// out = A^T B for a tall A[n, m] and a thin B[n, p] (both column-major,
// leading dimension n; out[m, p] with leading dimension m): the pass over
// the GP's A = K^-1 Yc in every IK evaluation, which gives the predicted
// pose f(x) = mu + A^T k and its Jacobian df/dx (from A^T (k . X)) at once.
// Dispatches at run time to an AVX2 + FMA build where the CPU has it
// (simd = false: the portable loop, for tests). No allocation.
#include "gplvm_ik/types.hpp"

namespace gplvm_ik::detail {

void cross_product(const double* A, Index n, Index m, const double* B, Index p, double* out, bool simd = true);

}  // namespace gplvm_ik::detail
