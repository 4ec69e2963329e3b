// The private extension module gplvm_ik._core. Validation happens in the
// C++ core: std::invalid_argument arrives in Python as ValueError;
// NumericalError and FileFormatError get their own ValueError subclasses.
#include <pybind11/pybind11.h>

#include "bindings.hpp"
#include "gplvm_ik/errors.hpp"
#include "gplvm_ik/version.hpp"

namespace py = pybind11;

PYBIND11_MODULE(_core, m) {
  m.doc() = "C++ core of gplvm_ik (private: import from gplvm_ik instead)";
  m.attr("__version__") = gplvm_ik::kVersion;
  py::register_exception<gplvm_ik::NumericalError>(m, "NumericalError", PyExc_ValueError);
  py::register_exception<gplvm_ik::FileFormatError>(m, "FileFormatError", PyExc_ValueError);
  gplvm_ik::python::bind_gplvm(m);
  gplvm_ik::python::bind_skeleton(m);
  gplvm_ik::python::bind_ik(m);
}
