#pragma once
// Error types. Bad input is std::invalid_argument (Python: ValueError);
// a kernel matrix that stays indefinite after every jitter retry is
// NumericalError (Python: gplvm_ik.NumericalError, a ValueError subclass).
#include <stdexcept>
#include <string>

namespace gplvm_ik {

class NumericalError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A model or skeleton file that is truncated, corrupted, of another format
// or of an unsupported version.
class FileFormatError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace gplvm_ik
