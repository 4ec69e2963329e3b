#include "gplvm_ik/blas.hpp"

#include <stdexcept>
#include <string>

#include "detail/blas_threads.hpp"

namespace gplvm_ik {

int blas_threads() {
#if defined(__ELF__)
  if (openblas_get_num_threads) return openblas_get_num_threads();
#endif
  return 0;
}

bool set_blas_threads(int n) {
  if (n < 1) throw std::invalid_argument("the BLAS thread count must be >= 1; got " + std::to_string(n));
#if defined(__ELF__)
  if (openblas_set_num_threads) {
    openblas_set_num_threads(n);
    return true;
  }
#endif
  return false;
}

}  // namespace gplvm_ik
