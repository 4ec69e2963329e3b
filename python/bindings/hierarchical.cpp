// Bindings of the hierarchical GP-LVM (hierarchical.hpp): the model, its
// objective over theta, the fit, and the model file's kind.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <optional>

#include "bindings.hpp"
#include "gplvm_ik/hierarchical.hpp"
#include "gplvm_ik/io.hpp"
#include "gplvm_ik/sparse.hpp"

namespace py = pybind11;
using namespace gplvm_ik;

namespace gplvm_ik::python {

void bind_hierarchical(py::module_& m) {
  py::class_<HierarchicalPart>(m, "HierarchicalPart", "One body part of a hierarchical GP-LVM.")
      .def(py::init([](std::string name, std::vector<Index> columns, const ScaledGplvm& model) {
             return HierarchicalPart{std::move(name), std::move(columns), model};
           }),
           py::arg("name"), py::arg("columns"), py::arg("model"))
      .def_readonly("name", &HierarchicalPart::name)
      .def_readonly("columns", &HierarchicalPart::columns)
      .def_readonly("model", &HierarchicalPart::model);

  py::class_<HierarchicalGplvm>(m, "HierarchicalGplvm")
      .def(py::init<std::vector<HierarchicalPart>, ScaledGplvm>(), py::arg("parts"), py::arg("root"),
           py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("parts", &HierarchicalGplvm::parts, py::return_value_policy::copy)
      .def_property_readonly("root", &HierarchicalGplvm::root, py::return_value_policy::copy)
      .def_property_readonly("num_points", &HierarchicalGplvm::num_points)
      .def_property_readonly("output_dim", &HierarchicalGplvm::output_dim)
      .def_property_readonly("root_latent_dim", &HierarchicalGplvm::root_latent_dim)
      .def_property_readonly("leaf_latent_dim", &HierarchicalGplvm::leaf_latent_dim)
      .def_property_readonly("latent_dim", &HierarchicalGplvm::latent_dim)
      .def_property_readonly("Y", &HierarchicalGplvm::Y)
      .def_property_readonly("latent", &HierarchicalGplvm::latent)
      .def_property("sequences", &HierarchicalGplvm::sequences, &HierarchicalGplvm::set_sequences)
      .def_property_readonly("trial_starts", &HierarchicalGplvm::trial_starts)
      .def_property_readonly("rig_json", &HierarchicalGplvm::rig_json)
      .def("set_rig_json", &HierarchicalGplvm::set_rig_json, py::arg("description"))
      .def("predict", &HierarchicalGplvm::predict, py::arg("X0"), py::call_guard<py::gil_scoped_release>())
      .def("save", &HierarchicalGplvm::save, py::arg("path"), py::call_guard<py::gil_scoped_release>())
      .def_static("load", &HierarchicalGplvm::load, py::arg("path"), py::call_guard<py::gil_scoped_release>())
      .def(py::pickle([](const HierarchicalGplvm& model) { return py::bytes(hierarchical_to_bytes(model)); },
                      [](const py::bytes& b) { return hierarchical_from_bytes(std::string(b)); }));

  py::class_<HierarchicalFitOptions>(m, "HierarchicalFitOptions",
                                     "The options of fit_hierarchical_gplvm (C++ gplvm_ik::HierarchicalFitOptions).")
      .def(py::init<>())
      .def_readwrite("root_latent_dim", &HierarchicalFitOptions::root_latent_dim, "q_0 (>= 1).")
      .def_readwrite("parts", &HierarchicalFitOptions::parts,
                     "(name, columns) per part: disjoint, sorted, covering every pose column.")
      .def_readwrite("part_latent_dims", &HierarchicalFitOptions::part_latent_dims,
                     "q_i per part (empty: 2 each).")
      .def_property(
          "optimizer", [](const HierarchicalFitOptions& o) { return std::string(to_string(o.optimizer)); },
          [](HierarchicalFitOptions& o, const std::string& name) { o.optimizer = optimizer_from_string(name); },
          "'scg' or 'lbfgs'.")
      .def_readwrite("minimize", &HierarchicalFitOptions::minimize, "The stopping rules (MinimizeOptions).")
      .def_readwrite("initial_kernel", &HierarchicalFitOptions::initial_kernel,
                     "Every part's starting kernel (and gamma_0's start).")
      .def_readwrite("root_alpha", &HierarchicalFitOptions::root_alpha, "alpha_0, fixed (> 0).")
      .def_readwrite("root_beta", &HierarchicalFitOptions::root_beta, "beta_0, fixed (> 0).")
      .def_readwrite("seed", &HierarchicalFitOptions::seed, "Fills latent dimensions PCA cannot.")
      .def_readwrite("sequences", &HierarchicalFitOptions::sequences,
                     "(start, stop) frame ranges of the source trials (empty: one sequence).")
      .def_readwrite("inducing", &HierarchicalFitOptions::inducing,
                     "M inducing inputs for every part and the root (0: the exact model).")
      .def_property(
          "approximation",
          [](const HierarchicalFitOptions& o) { return std::string(to_string(o.approximation)); },
          [](HierarchicalFitOptions& o, const std::string& name) {
            o.approximation = sparse_approximation_from_string(name);
          },
          "The sparse likelihood: 'vfe', 'dtc' or 'fitc' (read with inducing > 0).")
      .def_property(
          "inducing_init", [](const HierarchicalFitOptions& o) { return o.inducing_init; },
          [](HierarchicalFitOptions& o, const std::string& name) {
            validate_inducing_init(name);
            o.inducing_init = name;
          },
          "Where the inducing inputs start: 'kmeans' or 'farthest'.")
      .def("validate", &validate_hierarchical_fit_options, "Raises ValueError naming the first bad option.");

  py::class_<HierarchicalObjective>(m, "HierarchicalObjective",
                                    "The hierarchical GP-LVM's objective L(theta) with its gradient.")
      .def(py::init<const MatrixRef&, const HierarchicalFitOptions&>(), py::arg("Y"), py::arg("options"),
           py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("initial_theta", &HierarchicalObjective::initial_theta, py::return_value_policy::copy)
      .def_property_readonly("num_parts", &HierarchicalObjective::num_parts)
      .def(
          "value", [](HierarchicalObjective& f, const Vector& t) { return f(t, nullptr); }, py::arg("theta"),
          py::call_guard<py::gil_scoped_release>())
      .def(
          "value_and_gradient",
          [](HierarchicalObjective& f, const Vector& t) {
            Vector g;
            double v = 0;
            {
              py::gil_scoped_release release;
              v = f(t, &g);
            }
            return py::make_tuple(v, g);
          },
          py::arg("theta"))
      .def("root_latent", &HierarchicalObjective::root_latent, py::arg("theta"))
      .def("leaf_latent", &HierarchicalObjective::leaf_latent, py::arg("theta"))
      .def("model", &HierarchicalObjective::model, py::arg("theta"), py::call_guard<py::gil_scoped_release>());

  m.def("validate_hierarchical_parts", &validate_hierarchical_parts, py::arg("parts"), py::arg("output_dim"),
        "Checks (name, columns) parts against D pose columns; returns D. Raises ValueError naming the problem.");

  m.def(
      "fit_hierarchical_gplvm",
      [](const MatrixRef& Y, const HierarchicalFitOptions& options, const py::object& callback) {
        const IterationCallback cb = iteration_callback(callback);
        return fit_without_gil([&] { return fit_hierarchical_gplvm(Y, options, cb); });
      },
      py::arg("Y"), py::arg("options"), py::arg("callback") = py::none(),
      "Fits a hierarchical GP-LVM to Y[N, D]: (model, status, iterations, evaluations, history).");

  m.def("model_file_kind", &model_file_kind, py::arg("path"),
        "'scaled' or 'hierarchical': which model a file holds, from its header.");
}

}  // namespace gplvm_ik::python
