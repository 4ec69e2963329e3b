#pragma once
// Error types. Bad input is std::invalid_argument (Python: ValueError);
// a kernel matrix that stays indefinite after every jitter retry is
// NumericalError (Python: gplvm_ik.NumericalError, a ValueError subclass);
// a file that cannot be written is FileWriteError (Python: OSError).
#include <stdexcept>
#include <string>
#include <utility>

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

// A file that cannot be written (a missing folder, no permission, a full
// disk). Carries the path and the C errno (0 when unknown); Python gets an
// OSError of the matching subclass (FileNotFoundError, PermissionError, ...)
// with .filename set.
class FileWriteError : public std::runtime_error {
 public:
  FileWriteError(const std::string& message, std::string path, int error_number)
      : std::runtime_error(message), path_(std::move(path)), errno_(error_number) {}
  const std::string& path() const noexcept { return path_; }
  int error_number() const noexcept { return errno_; }

 private:
  std::string path_;
  int errno_;
};

}  // namespace gplvm_ik
