// Bindings of the scaled GPLVM: the objective, the model and training.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <memory>
#include <optional>

#include "bindings.hpp"
#include "gplvm_ik/blas.hpp"
#include "gplvm_ik/dynamics.hpp"
#include "gplvm_ik/io.hpp"
#include "gplvm_ik/scaled_gplvm.hpp"
#include "gplvm_ik/topology.hpp"
#include "gplvm_ik/training.hpp"

namespace py = pybind11;
using namespace gplvm_ik;

namespace gplvm_ik::python {

namespace {

// Workspaces up to N = 4096 (256 MB of scratch) stay cached per thread.
constexpr Index kMaxCachedPoints2 = Index{4096} * 4096;

// gplvm_ik::SerialBlas as a context manager: the guard lives from __enter__
// to __exit__ (or until the object is collected).
struct SerialBlasContext {
  std::optional<SerialBlas> guard;
};

// A FitOptions field of an enum kind as a string property: read through
// to_string, set through the kind's parser (which refuses an unknown name
// with the names it allows).
template <class Kind, class Parse>
void def_kind(py::class_<FitOptions>& c, const char* name, Kind FitOptions::*field, Parse parse, const char* doc) {
  c.def_property(
      name, [field](const FitOptions& o) { return std::string(to_string(o.*field)); },
      [field, parse](FitOptions& o, const std::string& value) { o.*field = parse(value); }, doc);
}

py::dict gradient_dict(const SgplvmGradient& g) {
  py::dict d;
  d["X"] = g.X;
  d["alpha"] = g.alpha;
  d["beta"] = g.beta;
  d["gamma"] = g.gamma;
  d["w"] = g.w;
  return d;
}

}  // namespace

void bind_gplvm(py::module_& m) {
  m.def("blas_threads", &blas_threads, "OpenBLAS's thread count (0 with another BLAS).");
  m.def("set_blas_threads", &set_blas_threads, py::arg("n"),
        "Sets OpenBLAS's thread count for the process; False (nothing done) with another BLAS. Inside a "
        "SerialBlas (on any thread) the count stays 1 and n is what the last one out restores.");
  py::class_<SerialBlasContext>(m, "SerialBlas",
                                "One BLAS thread for the process while any SerialBlas is entered, on any thread "
                                "(C++ gplvm_ik::SerialBlas): the first in saves the count and sets 1, the last out "
                                "restores it. One count with the C++ core's own serial sections. Does nothing with "
                                "another BLAS.")
      .def(py::init<>())
      .def(
          "__enter__",
          [](SerialBlasContext& c) -> SerialBlasContext& {
            if (c.guard) throw std::runtime_error("this SerialBlas is already entered");
            c.guard.emplace();
            return c;
          },
          py::return_value_policy::reference_internal)
      .def(
          "__exit__",
          [](SerialBlasContext& c, const py::object&, const py::object&, const py::object&) {
            c.guard.reset();
            return false;
          },
          py::arg("exc_type"), py::arg("exc_value"), py::arg("traceback"));
  m.def(
      "sgplvm_objective",
      [](const MatrixRef& Y, const MatrixRef& X, double alpha, double beta, double gamma, const VectorRef& w) {
        // One workspace per thread, reused while the shapes stay the same:
        // repeated calls (optimisers, benchmarks) allocate nothing.
        thread_local std::unique_ptr<SgplvmObjective> workspace;
        thread_local SgplvmGradient grad;
        double value = 0, jitter = 0;
        {
          py::gil_scoped_release release;
          if (X.cols() < 1)
            throw std::invalid_argument("X must be [N, q] with q >= 1; got [" + std::to_string(X.rows()) + ", 0]");
          const bool cacheable = Y.rows() * Y.rows() <= kMaxCachedPoints2;
          std::unique_ptr<SgplvmObjective> uncached;
          SgplvmObjective* objective = nullptr;
          if (cacheable && workspace && workspace->latent_dim() == X.cols()) {
            workspace->set_data(Y);
            objective = workspace.get();
          } else {
            auto fresh = std::make_unique<SgplvmObjective>(Y, X.cols());
            (cacheable ? workspace : uncached) = std::move(fresh);
            objective = cacheable ? workspace.get() : uncached.get();
          }
          value = objective->value_and_gradient(X, {alpha, beta, gamma}, w, grad);
          jitter = objective->last_jitter();
        }
        return py::make_tuple(value, gradient_dict(grad), jitter);
      },
      py::arg("Y"), py::arg("X"), py::arg("alpha"), py::arg("beta"), py::arg("gamma"), py::arg("w"),
      "L_GP (method.md section 2) and its gradient: (value, {X, alpha, beta, gamma, w}, jitter).");

  // Parameter types first, so the signatures below name them (the stubs use them).
  py::class_<KernelParams>(m, "KernelParams")
      .def(py::init<double, double, double>(), py::arg("alpha") = 1.0, py::arg("beta") = 100.0,
           py::arg("gamma") = 1.0)
      .def_readwrite("alpha", &KernelParams::alpha)
      .def_readwrite("beta", &KernelParams::beta)
      .def_readwrite("gamma", &KernelParams::gamma);

  py::class_<DynamicsKernel>(m, "DynamicsKernel")
      .def(py::init([](double alpha, double gamma, double linear, double beta) {
             return DynamicsKernel{alpha, gamma, linear, beta};
           }),
           py::arg("alpha") = 0.2, py::arg("gamma") = 1.0, py::arg("linear") = 1.0, py::arg("beta") = 1000.0)
      .def_readwrite("alpha", &DynamicsKernel::alpha)
      .def_readwrite("gamma", &DynamicsKernel::gamma)
      .def_readwrite("linear", &DynamicsKernel::linear)
      .def_readwrite("beta", &DynamicsKernel::beta);

  py::class_<Prediction>(m, "Prediction")
      .def_readonly("mean", &Prediction::mean)
      .def_readonly("variance", &Prediction::variance);

  py::class_<ScaledGplvm>(m, "ScaledGplvm")
      .def(py::init<const MatrixRef&, const MatrixRef&, const KernelParams&, const VectorRef&, double>(),
           py::arg("Y"), py::arg("X"), py::arg("kernel"), py::arg("w"), py::arg("jitter") = 0.0,
           py::call_guard<py::gil_scoped_release>())
      .def(py::init([](const MatrixRef& Y, const MatrixRef& X, const KernelParams& kernel, const VectorRef& w,
                       double jitter, const MatrixRef& Z, const std::string& approximation) {
             const Approximation a = sparse_approximation_from_string(approximation);
             py::gil_scoped_release release;
             return ScaledGplvm(Y, X, kernel, w, jitter, Z, a);
           }),
           py::arg("Y"), py::arg("X"), py::arg("kernel"), py::arg("w"), py::arg("jitter"), py::arg("Z"),
           py::arg("approximation"))
      .def_property_readonly("approximation", [](const ScaledGplvm& s) { return std::string(to_string(s.approximation())); })
      .def_property_readonly("is_sparse", &ScaledGplvm::is_sparse)
      .def_property_readonly("inducing", &ScaledGplvm::inducing, py::return_value_policy::copy)
      .def_property_readonly("num_inducing", [](const ScaledGplvm& s) { return s.inducing().rows(); })
      .def_property_readonly("num_points", &ScaledGplvm::num_points)
      .def_property_readonly("output_dim", &ScaledGplvm::output_dim)
      .def_property_readonly("latent_dim", &ScaledGplvm::latent_dim)
      .def_property_readonly("Y", &ScaledGplvm::Y, py::return_value_policy::copy)
      .def_property_readonly("X", &ScaledGplvm::X, py::return_value_policy::copy)
      .def_property_readonly("w", &ScaledGplvm::w, py::return_value_policy::copy)
      .def_property_readonly("mean", &ScaledGplvm::mean, py::return_value_policy::copy)
      .def_property_readonly("alpha", [](const ScaledGplvm& s) { return s.kernel().alpha; })
      .def_property_readonly("beta", [](const ScaledGplvm& s) { return s.kernel().beta; })
      .def_property_readonly("gamma", [](const ScaledGplvm& s) { return s.kernel().gamma; })
      .def_property_readonly("jitter", &ScaledGplvm::jitter)
      .def_property("trial_starts", &ScaledGplvm::trial_starts, &ScaledGplvm::set_trial_starts)
      .def_property("sequences", &ScaledGplvm::sequences, &ScaledGplvm::set_sequences)
      .def_property_readonly("dynamics", [](const ScaledGplvm& s) { return to_string(s.dynamics().kind); })
      .def_property_readonly("dynamics_order", [](const ScaledGplvm& s) { return s.dynamics().order; })
      .def_property_readonly("dynamics_weight", [](const ScaledGplvm& s) { return s.dynamics().weight; })
      .def_property_readonly("dynamics_kernel", [](const ScaledGplvm& s) { return s.dynamics().kernel; })
      .def_property_readonly("has_back_constraints", [](const ScaledGplvm& s) { return s.back_constraints().enabled(); })
      .def_property_readonly("back_constraint_gamma", [](const ScaledGplvm& s) { return s.back_constraints().gamma; })
      .def_property_readonly("back_constraint_weights",
                             [](const ScaledGplvm& s) { return s.back_constraints().weights; })
      .def_property_readonly("back_constraint_A", [](const ScaledGplvm& s) { return s.back_constraints().A; })
      .def("back_project", &ScaledGplvm::back_project, py::arg("Y"), py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("topology", [](const ScaledGplvm& s) { return std::string(to_string(s.topology().kind)); })
      .def_property_readonly("topology_neighbors", [](const ScaledGplvm& s) { return s.topology().neighbors; })
      .def_property_readonly("topology_weight", [](const ScaledGplvm& s) { return s.topology().weight; })
      .def_property_readonly("rig_json", &ScaledGplvm::rig_json)
      .def("set_rig_json", &ScaledGplvm::set_rig_json, py::arg("description"))
      .def_property_readonly("active_columns", &ScaledGplvm::active_columns)
      .def("objective", &ScaledGplvm::objective)
      .def("predict", &ScaledGplvm::predict, py::arg("Xnew"), py::call_guard<py::gil_scoped_release>())
      .def("save", &ScaledGplvm::save, py::arg("path"), py::call_guard<py::gil_scoped_release>())
      .def_static("load", &ScaledGplvm::load, py::arg("path"), py::call_guard<py::gil_scoped_release>())
      // Pickled as the model file's bytes (for multiprocessing and Dask).
      .def(py::pickle([](const ScaledGplvm& model) { return py::bytes(model_to_bytes(model)); },
                      [](const py::bytes& b) { return model_from_bytes(std::string(b)); }));


  m.def(
      "gpdm_objective",
      [](const MatrixRef& X, const std::vector<Sequence>& sequences, const DynamicsKernel& kernel, double weight,
         int order) {
        DynamicsGradient g;
        double value = 0;
        {
          py::gil_scoped_release release;
          GpdmPrior prior(sequences, X.rows(), X.cols(), order);
          value = prior.value_and_gradient(X, kernel, weight, g);
        }
        py::dict d;
        d["X"] = g.X;
        d["alpha"] = g.alpha;
        d["gamma"] = g.gamma;
        d["linear"] = g.linear;
        d["beta"] = g.beta;
        return py::make_tuple(value, d);
      },
      py::arg("X"), py::arg("sequences"), py::arg("kernel"), py::arg("weight") = 1.0, py::arg("order") = 1,
      "The GPDM prior L_dyn and its gradient: (value, {X, alpha, gamma, linear, beta}).");

  m.def(
      "lle_weights",
      [](const MatrixRef& Y, Index k, const VectorRef& scales, double regularization) {
        LleWeights W;
        {
          py::gil_scoped_release release;
          W = lle_weights(Y, k, scales, regularization);
        }
        return py::make_tuple(W.neighbors, W.weights);
      },
      py::arg("Y"), py::arg("k"), py::arg("scales"), py::arg("regularization") = kLleRegularization,
      "LLE weights of each row of Y from its k nearest other rows: (neighbors [N, k], weights [N, k]).");
  m.def(
      "topology_prior_weights",
      [](const MatrixRef& Y, Index k) {
        LleWeights W;
        {
          py::gil_scoped_release release;
          W = topology_prior_weights(Y, k);
        }
        return py::make_tuple(W.neighbors, W.weights);
      },
      py::arg("Y"), py::arg("k"), "The LLE weights a fit with a topology prior uses: (neighbors, weights).");
  m.def(
      "topology_objective",
      [](const MatrixRef& X, const Eigen::Matrix<Index, Eigen::Dynamic, Eigen::Dynamic>& neighbors,
         const MatrixRef& weights, double weight) {
        Matrix g;
        double value = 0;
        {
          py::gil_scoped_release release;
          TopologyPrior prior(LleWeights{neighbors, weights});
          value = prior.value_and_gradient(X, weight, g);
        }
        py::dict d;
        d["X"] = g;
        return py::make_tuple(value, d);
      },
      py::arg("X"), py::arg("neighbors"), py::arg("weights"), py::arg("weight") = 1.0,
      "The topology prior L_topo = weight/2 |(I - W) X|^2 and its gradient: (value, {X}).");
  m.def("default_topology_weight", &default_topology_weight, py::arg("active_dims"), py::arg("latent_dim"));

  m.def("back_constraint_kernel", &back_constraint_kernel, py::arg("Ya"), py::arg("Yb"), py::arg("weights"),
        py::arg("gamma"), py::call_guard<py::gil_scoped_release>());
  m.def("default_back_constraint_gamma", &default_back_constraint_gamma, py::arg("Y"), py::arg("weights"),
        py::call_guard<py::gil_scoped_release>());

  py::class_<IterationInfo>(m, "IterationInfo")
      .def_readonly("iteration", &IterationInfo::iteration)
      .def_readonly("max_iterations", &IterationInfo::max_iterations)
      .def_readonly("objective", &IterationInfo::objective)
      .def_readonly("gradient_norm", &IterationInfo::gradient_norm)
      .def_readonly("evaluations", &IterationInfo::evaluations);

  m.def("pca_latent", &pca_latent, py::arg("Y"), py::arg("latent_dim"), py::arg("seed") = 0,
        py::call_guard<py::gil_scoped_release>());

  py::class_<MinimizeOptions>(m, "MinimizeOptions", "The optimiser's stopping rules (optimizers.hpp).")
      .def(py::init<>())
      .def_readwrite("max_iters", &MinimizeOptions::max_iters, "At most this many iterations (>= 0).")
      .def_readwrite("gtol", &MinimizeOptions::gtol, "Stop when max |g_i| <= gtol (>= 0).")
      .def_readwrite("xtol", &MinimizeOptions::xtol,
                     "Stop when max |step_i| <= xtol and the objective change is within ftol (>= 0).")
      .def_readwrite("ftol", &MinimizeOptions::ftol,
                     "The relative objective change of that rule: |f_new - f_old| <= ftol max(1, |f_old|) (>= 0).");

  // The fit's options, field by field as gplvm_ik::FitOptions (training.hpp).
  // The kinds are strings, checked as they are set; validate() checks the
  // rest, as fit_scaled_gplvm does.
  py::class_<FitOptions> fit_options(m, "FitOptions",
                                     "The options of fit_scaled_gplvm (C++ gplvm_ik::FitOptions): the model's "
                                     "structure and the optimiser's settings.");
  def_kind(fit_options, "optimizer", &FitOptions::optimizer, optimizer_from_string,
           "'scg' (Moller's scaled conjugate gradients) or 'lbfgs'.");
  def_kind(fit_options, "back_constraints", &FitOptions::back_constraints, back_constraint_from_string,
           "'none' or 'rbf' (X = K_bc(Y, Y) A, A learned in place of X).");
  def_kind(fit_options, "dynamics", &FitOptions::dynamics, dynamics_from_string,
           "'none', 'gpdm' (weight 1) or 'balanced' (weight D/q).");
  def_kind(fit_options, "approximation", &FitOptions::approximation, sparse_approximation_from_string,
           "The sparse likelihood: 'vfe', 'dtc' or 'fitc' (read with inducing > 0).");
  def_kind(fit_options, "topology", &FitOptions::topology, topology_from_string,
           "'none' or 'lle' (the topology prior).");
  fit_options.def(py::init<>())
      .def_readwrite("latent_dim", &FitOptions::latent_dim, "q, the latent dimensions (>= 1).")
      .def_readwrite("minimize", &FitOptions::minimize, "The stopping rules (MinimizeOptions).")
      .def_readwrite("initial_kernel", &FitOptions::initial_kernel, "The kernel the fit starts from.")
      .def_readwrite("seed", &FitOptions::seed, "Fills latent dimensions PCA cannot (rank < q).")
      .def_readwrite("sequences", &FitOptions::sequences,
                     "(start, stop) frame ranges of the source trials (empty: one sequence of every frame).")
      .def_readwrite("back_constraint_gamma", &FitOptions::back_constraint_gamma,
                     "The back constraints' RBF width (>= 0; 0: the median heuristic).")
      .def_readwrite("dynamics_order", &FitOptions::dynamics_order, "1 or 2.")
      .def_readwrite("initial_dynamics", &FitOptions::initial_dynamics, "The dynamics kernel the fit starts from.")
      .def_readwrite("inducing", &FitOptions::inducing, "M inducing inputs (0: the exact model).")
      .def_property(
          "inducing_init", [](const FitOptions& o) { return o.inducing_init; },
          [](FitOptions& o, const std::string& name) {
            validate_inducing_init(name);
            o.inducing_init = name;
          },
          "Where the inducing inputs start: 'kmeans' or 'farthest'.")
      .def_readwrite("topology_neighbors", &FitOptions::topology_neighbors, "k of the LLE weights (>= 1).")
      .def_readwrite("topology_weight", &FitOptions::topology_weight,
                     "lambda of the topology prior (>= 0; None: D_a / q).")
      .def("validate", &validate_fit_options,
           "Raises ValueError naming the first option out of its range (fit_scaled_gplvm does the same).");

  m.def(
      "fit_scaled_gplvm",
      [](const MatrixRef& Y, const FitOptions& options, const py::object& callback) {
        const IterationCallback cb = iteration_callback(callback);
        return fit_without_gil([&] { return fit_scaled_gplvm(Y, options, cb); });
      },
      py::arg("Y"), py::arg("options"), py::arg("callback") = py::none(),
      "Fits a scaled GPLVM to Y[N, D] with these options: (model, status, iterations, evaluations, history).");
}

}  // namespace gplvm_ik::python
