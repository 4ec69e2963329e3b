#pragma once
// Shared declarations of the _core module's per-area binding functions, and
// the glue of the fits they bind.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>
#include <utility>

#include "gplvm_ik/optimizers.hpp"
#include "gplvm_ik/training.hpp"

namespace gplvm_ik::python {

// A Python callable (or None) as a fit's IterationCallback: called with the
// GIL after every iteration, True or None to go on. `callback` must outlive
// the fit (the binding's argument does).
inline IterationCallback iteration_callback(const pybind11::object& callback) {
  if (callback.is_none()) return {};
  const pybind11::handle fn = callback;
  return [fn](const IterationInfo& info) {
    pybind11::gil_scoped_acquire gil;
    const pybind11::object r = fn(info);  // a Python exception propagates as error_already_set
    return r.is_none() ? true : r.cast<bool>();
  };
}

// fit() (a FitResult-like result) run without the GIL, as the tuple
// (model, status, iterations, evaluations, history).
template <class Fit>
pybind11::tuple fit_without_gil(Fit&& fit) {
  std::optional<decltype(fit())> result;
  {
    pybind11::gil_scoped_release release;
    result.emplace(fit());
  }
  return pybind11::make_tuple(std::move(result->model), to_string(result->status), result->iterations,
                              result->evaluations, result->history);
}

void bind_gplvm(pybind11::module_& m);
void bind_skeleton(pybind11::module_& m);
void bind_ik(pybind11::module_& m);
void bind_sparse(pybind11::module_& m);
void bind_hierarchical(pybind11::module_& m);

}  // namespace gplvm_ik::python
