#pragma once
// OpenBLAS before 0.3.27 threads even small factorisations, which costs more
// than it gains on a small machine (measured here on 2 cores with 0.3.21:
// dpotrf at N = 100 takes 0.059 ms on 2 threads and 0.025 ms on 1, at N = 250
// 0.44 and 0.30 ms, at N = 500 1.51 and 1.33 ms; dpotri at N = 100 0.106 and
// 0.079 ms, and from N ~ 200 on its threads pay). Below a size this guard runs
// the calls in its scope single-threaded: it is a SerialBlas (blas.hpp), so it
// joins the process-wide count of serial sections, and the thread count comes
// back only when the last of them, on any thread, ends. With any other LAPACK
// it does nothing.
#include <optional>

#include "gplvm_ik/blas.hpp"
#include "gplvm_ik/types.hpp"

namespace gplvm_ik::detail {

// Matrix orders up to which a whole L_GP evaluation, or its dpotrf, runs
// single-threaded.
inline constexpr Index kSerialMax = 160;
inline constexpr Index kSerialPotrfMax = 512;

class SmallProblemBlasThreads {
 public:
  SmallProblemBlasThreads(Index n, Index max_serial) {
    if (n <= max_serial) serial_.emplace();
  }

 private:
  std::optional<SerialBlas> serial_;
};

// The number of live SerialBlas guards in the process (for tests).
int serial_blas_users();

}  // namespace gplvm_ik::detail
