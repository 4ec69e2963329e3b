// Bindings of the sparse objective and the inducing-point initialisation.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <memory>

#include "bindings.hpp"
#include "gplvm_ik/sparse.hpp"

namespace py = pybind11;
using namespace gplvm_ik;

namespace gplvm_ik::python {

void bind_sparse(py::module_& m) {
  m.def(
      "sparse_objective",
      [](const MatrixRef& Y, const MatrixRef& X, const MatrixRef& Z, double alpha, double beta, double gamma,
         const VectorRef& w, const std::string& approximation) {
        // One workspace per thread, kept while the shapes and the
        // approximation stay the same: repeated calls allocate nothing.
        thread_local std::unique_ptr<SparseObjective> workspace;
        thread_local Matrix cached_Y;
        thread_local SparseGradient grad;
        double value = 0, jitter = 0;
        {
          py::gil_scoped_release release;
          const Approximation a = sparse_approximation_from_string(approximation);
          if (X.cols() < 1)
            throw std::invalid_argument("X must be [N, q] with q >= 1; got [" + std::to_string(X.rows()) + ", 0]");
          const bool same = workspace && workspace->approximation() == a && workspace->latent_dim() == X.cols() &&
                            workspace->num_inducing() == Z.rows() && cached_Y.rows() == Y.rows() &&
                            cached_Y.cols() == Y.cols() && cached_Y == Y;
          if (!same) {
            workspace = std::make_unique<SparseObjective>(Y, X.cols(), Z.rows(), a);
            cached_Y = Y;
          }
          value = workspace->value_and_gradient(X, Z, {alpha, beta, gamma}, w, grad);
          jitter = workspace->last_jitter();
        }
        py::dict d;
        d["X"] = grad.base.X;
        d["Z"] = grad.Z;
        d["alpha"] = grad.base.alpha;
        d["beta"] = grad.base.beta;
        d["gamma"] = grad.base.gamma;
        d["w"] = grad.base.w;
        return py::make_tuple(value, d, jitter);
      },
      py::arg("Y"), py::arg("X"), py::arg("Z"), py::arg("alpha"), py::arg("beta"), py::arg("gamma"), py::arg("w"),
      py::arg("approximation") = "vfe",
      "The sparse objective (sparse.hpp) and its gradient: (value, {X, Z, alpha, beta, gamma, w}, K_mm jitter).");
  m.def("initial_inducing", &initial_inducing, py::arg("X"), py::arg("num_inducing"), py::arg("method") = "kmeans",
        py::arg("seed") = 0, py::call_guard<py::gil_scoped_release>(),
        "Inducing inputs [M, q] from latent points X: 'kmeans' or 'farthest' (see sparse.hpp).");
}

}  // namespace gplvm_ik::python
