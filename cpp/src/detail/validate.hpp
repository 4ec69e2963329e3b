#pragma once
// Argument checks shared by the public entry points. Each throws
// std::invalid_argument with a message naming the argument and its shape.
#include <cmath>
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

// Position goals of a path, targets[T, 3E]: per frame and effector three
// finite numbers or three NaN (no position goal for it in that frame).
template <typename Derived>
void check_position_goals(const Eigen::DenseBase<Derived>& targets, Index E) {
  for (Index t = 0; t < targets.rows(); ++t)
    for (Index e = 0; e < E; ++e) {
      const auto p = targets.derived().row(t).template segment<3>(3 * e);
      if (p.allFinite() || p.array().isNaN().all()) continue;
      std::ostringstream s;
      s << "targets must be finite (or three NaN: no position goal); frame " << t << ", effector " << e << " is ["
        << p[0] << ", " << p[1] << ", " << p[2] << "]";
      fail(s.str());
    }
}

// Orientation goals of a path, orientations[T, 4E]: per frame and effector
// either a finite unit quaternion (w, x, y, z) or all four entries NaN
// (no orientation goal for that effector in that frame).
template <typename Derived>
void check_orientation_goals(const Eigen::DenseBase<Derived>& o, Index T, Index E) {
  if (o.rows() != T || o.cols() != 4 * E) {
    std::ostringstream s;
    s << "orientations must be [T, 4 E] = [" << T << ", " << 4 * E << "]; got " << shape_of(o);
    fail(s.str());
  }
  for (Index t = 0; t < T; ++t)
    for (Index e = 0; e < E; ++e) {
      const auto q = o.derived().row(t).template segment<4>(4 * e);
      if (q.array().isNaN().all()) continue;
      if (!q.allFinite() || !(std::abs(q.norm() - 1.0) < 1e-6)) {
        std::ostringstream s;
        s << "orientations: frame " << t << ", effector " << e << " must be a finite unit quaternion (w, x, y, z) or "
          << "four NaN (no orientation goal); got [" << q[0] << ", " << q[1] << ", " << q[2] << ", " << q[3] << "]";
        fail(s.str());
      }
    }
}

}  // namespace gplvm_ik::detail
