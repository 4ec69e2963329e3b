#include "gplvm_ik/blas.hpp"

#include <mutex>
#include <stdexcept>
#include <string>

#include "detail/blas_threads.hpp"

// OpenBLAS's entry points, looked up as weak symbols: with any other LAPACK
// they are null and the thread count is left alone.
#if defined(__ELF__)
extern "C" {
void openblas_set_num_threads(int) __attribute__((weak));
int openblas_get_num_threads(void) __attribute__((weak));
}
#endif

namespace gplvm_ik {

namespace {

bool have_openblas() {
#if defined(__ELF__)
  return openblas_set_num_threads && openblas_get_num_threads;
#else
  return false;
#endif
}

int get_threads() {
#if defined(__ELF__)
  if (openblas_get_num_threads) return openblas_get_num_threads();
#endif
  return 0;
}

void set_threads(int n) {
#if defined(__ELF__)
  if (openblas_set_num_threads) openblas_set_num_threads(n);
#else
  (void)n;
#endif
}

// The process-wide count of live SerialBlas guards and the thread count the
// first one found, under one mutex.
struct SerialState {
  std::mutex mutex;
  int users = 0;
  int saved = 0;
};

SerialState& serial_state() {
  static SerialState state;
  return state;
}

}  // namespace

int blas_threads() { return get_threads(); }

bool set_blas_threads(int n) {
  if (n < 1) throw std::invalid_argument("the BLAS thread count must be >= 1; got " + std::to_string(n));
  if (!have_openblas()) return false;
  SerialState& s = serial_state();
  const std::lock_guard<std::mutex> lock(s.mutex);
  if (s.users > 0) s.saved = n;  // serial sections are running: the last one out sets it
  else set_threads(n);
  return true;
}

SerialBlas::SerialBlas() {
  if (!have_openblas()) return;
  SerialState& s = serial_state();
  const std::lock_guard<std::mutex> lock(s.mutex);
  if (s.users++ == 0) {
    s.saved = get_threads();
    if (s.saved > 1) set_threads(1);
  }
  joined_ = true;
}

SerialBlas::~SerialBlas() {
  if (!joined_) return;
  SerialState& s = serial_state();
  const std::lock_guard<std::mutex> lock(s.mutex);
  if (--s.users == 0 && s.saved > 1) set_threads(s.saved);
}

namespace detail {

int serial_blas_users() {
  SerialState& s = serial_state();
  const std::lock_guard<std::mutex> lock(s.mutex);
  return s.users;
}

}  // namespace detail

}  // namespace gplvm_ik
