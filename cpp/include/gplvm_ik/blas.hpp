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
// set it before starting threads that fit models. While a SerialBlas is
// alive anywhere in the process the count stays 1 and n is what the last
// one out restores.
bool set_blas_threads(int n);

// One BLAS thread for the whole process while any SerialBlas is alive, on
// any thread: the first one in saves OpenBLAS's thread count and sets 1,
// the last one out restores it; nested and concurrent guards count, in any
// order. The library's own single-threaded sections (small factorisations,
// a model's construction) join the same count, and so does Python's
// gplvm_ik.selection.serial_blas(), so no guard can restore a count while
// another still needs one thread. With another BLAS it does nothing.
class SerialBlas {
 public:
  SerialBlas();
  ~SerialBlas();
  SerialBlas(const SerialBlas&) = delete;
  SerialBlas& operator=(const SerialBlas&) = delete;

 private:
  bool joined_ = false;
};

}  // namespace gplvm_ik
