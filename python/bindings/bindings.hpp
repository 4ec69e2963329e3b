#pragma once
// Shared declarations of the _core module's per-area binding functions.
#include <pybind11/pybind11.h>

namespace gplvm_ik::python {

void bind_gplvm(pybind11::module_& m);
void bind_skeleton(pybind11::module_& m);
void bind_ik(pybind11::module_& m);
void bind_sparse(pybind11::module_& m);
void bind_hierarchical(pybind11::module_& m);

}  // namespace gplvm_ik::python
