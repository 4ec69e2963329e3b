#pragma once
// Argument checks shared by the public entry points. Each throws
// std::invalid_argument with a message naming the argument and its shape.
#include <sstream>
#include <stdexcept>
#include <string>

#include "gplvm_ik/types.hpp"

namespace gplvm_ik::detail {

template <typename Derived>
std::string shape_of(const Eigen::DenseBase<Derived>& m) {
  std::ostringstream s;
  s << "[" << m.rows() << ", " << m.cols() << "]";
  return s.str();
}

[[noreturn]] inline void fail(const std::string& message) { throw std::invalid_argument(message); }

// Throws unless every entry is finite; names the first bad entry.
template <typename Derived>
void require_finite(const std::string& name, const Eigen::DenseBase<Derived>& m) {
  for (Index j = 0; j < m.cols(); ++j)
    for (Index i = 0; i < m.rows(); ++i)
      if (!std::isfinite(m(i, j))) {
        std::ostringstream s;
        s << name << " must be finite; entry [" << i << ", " << j << "] is " << m(i, j);
        fail(s.str());
      }
}

inline void require_positive(const std::string& name, double v) {
  if (!(std::isfinite(v) && v > 0)) {
    std::ostringstream s;
    s << name << " must be finite and > 0; got " << v;
    fail(s.str());
  }
}

}  // namespace gplvm_ik::detail
