// The private extension module gplvm_ik._core. Validation happens in the
// C++ core: std::invalid_argument arrives in Python as ValueError;
// NumericalError and FileFormatError get their own ValueError subclasses;
// FileWriteError is an OSError naming the path.
#include <pybind11/pybind11.h>

#include "bindings.hpp"
#include "gplvm_ik/errors.hpp"
#include "gplvm_ik/version.hpp"

namespace py = pybind11;

PYBIND11_MODULE(_core, m) {
  m.doc() = "C++ core of gplvm_ik (private: import from gplvm_ik instead)";
  m.attr("__version__") = gplvm_ik::kVersion;
  py::register_exception<gplvm_ik::NumericalError>(m, "NumericalError", PyExc_ValueError).doc() =
      "A kernel matrix K that stays indefinite after every jitter retry (docs: the mathematics,\n"
      "training). A ValueError.";
  py::register_exception<gplvm_ik::FileFormatError>(m, "FileFormatError", PyExc_ValueError).doc() =
      "A model or skeleton file that is truncated, corrupted, of another format or of an unsupported\n"
      "version; the message names the file. A ValueError.";
  // FileWriteError -> OSError(errno, message, path): Python picks the subclass
  // (FileNotFoundError, PermissionError, ...) from errno.
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const gplvm_ik::FileWriteError& e) {
      const py::object err = py::module_::import("builtins").attr("OSError")(
          e.error_number(), std::string(e.what()), e.path());
      PyErr_SetObject(PyExc_OSError, err.ptr());
    }
  });
  gplvm_ik::python::bind_gplvm(m);
  gplvm_ik::python::bind_sparse(m);
  gplvm_ik::python::bind_hierarchical(m);
  gplvm_ik::python::bind_skeleton(m);
  gplvm_ik::python::bind_ik(m);
}
