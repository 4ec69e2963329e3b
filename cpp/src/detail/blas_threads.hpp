#pragma once
// OpenBLAS before 0.3.27 threads even small factorisations, which costs more
// than it gains on a small machine (measured here on 2 cores with 0.3.21:
// dpotrf at N = 100 takes 0.059 ms on 2 threads and 0.025 ms on 1, at N = 250
// 0.44 and 0.30 ms, at N = 500 1.51 and 1.33 ms; dpotri at N = 100 0.106 and
// 0.079 ms, and from N ~ 200 on its threads pay). Below a size this guard runs the calls in its scope
// single-threaded, then restores the thread count it found. Guards nest: an
// inner one finds a single thread and leaves it alone. OpenBLAS's entry points are looked up as weak
// symbols, so with any other LAPACK the guard does nothing.
#include "gplvm_ik/types.hpp"

#if defined(__ELF__)
extern "C" {
void openblas_set_num_threads(int) __attribute__((weak));
int openblas_get_num_threads(void) __attribute__((weak));
}
#endif

namespace gplvm_ik::detail {

// Matrix orders up to which a whole L_GP evaluation, or its dpotrf, runs
// single-threaded.
inline constexpr Index kSerialMax = 160;
inline constexpr Index kSerialPotrfMax = 512;

class SmallProblemBlasThreads {
 public:
  SmallProblemBlasThreads(Index n, Index max_serial) {
#if defined(__ELF__)
    if (n <= max_serial && openblas_set_num_threads && openblas_get_num_threads) {
      const int current = openblas_get_num_threads();
      if (current > 1) {
        restore_ = current;
        openblas_set_num_threads(1);
      }
    }
#else
    (void)n;
    (void)max_serial;
#endif
  }
  ~SmallProblemBlasThreads() {
#if defined(__ELF__)
    if (restore_ > 1) openblas_set_num_threads(restore_);
#endif
  }
  SmallProblemBlasThreads(const SmallProblemBlasThreads&) = delete;
  SmallProblemBlasThreads& operator=(const SmallProblemBlasThreads&) = delete;

 private:
  int restore_ = 0;
};

// Everything in its scope single-threaded, whatever the size: for results
// that must not depend on the thread count (a model built from its
// parameters gives bit-identical K^-1 in every process, so IK answers match
// across processes, machines' thread settings and Dask workers).
class SerialBlas : public SmallProblemBlasThreads {
 public:
  SerialBlas() : SmallProblemBlasThreads(0, 0) {}
};

}  // namespace gplvm_ik::detail
