#pragma once
// The BLAS thread count. A fit's numbers depend on it (floating-point
// order), so callers that need the same model in every process (a
// cross-validated model selection whose folds run in parallel threads,
// processes or cluster workers) fix it, typically to 1.

namespace gplvm_ik {

// OpenBLAS's current thread count; 0 when the library is linked against
// another BLAS (whose threads this cannot see).
int blas_threads();

// Sets OpenBLAS's thread count (n >= 1) for the whole process and returns
// true; false, doing nothing, with another BLAS. Not a per-thread setting:
// set it before starting threads that fit models.
bool set_blas_threads(int n);

}  // namespace gplvm_ik
