// Bindings of inverse kinematics: L_IK, the SLSQP solver, the DLS baseline.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <optional>

#include "bindings.hpp"
#include "gplvm_ik/hierarchical.hpp"
#include "gplvm_ik/ik.hpp"

namespace py = pybind11;
using namespace gplvm_ik;

namespace gplvm_ik::python {

namespace {

// A frame's goals from targets[E, 3] and orientations[E, 4] (or empty; a
// row of NaN: no goal of that kind for that effector): frame_goals on them
// as a path's one frame, [1, 3E] and [1, 4E].
std::vector<IkGoal> goals_from(const MatrixRef& targets, const VectorRef& weights, const MatrixRef& orientations,
                               const VectorRef& orientation_weights) {
  if (targets.cols() != 3) throw std::invalid_argument("targets must be [E, 3]");
  if (weights.size() != targets.rows()) throw std::invalid_argument("weights must have one entry per target");
  const bool oriented = orientations.size() > 0;
  if (oriented && (orientations.rows() != targets.rows() || orientations.cols() != 4))
    throw std::invalid_argument("orientations must be [E, 4] quaternions (w, x, y, z)");
  if (oriented && orientation_weights.size() != targets.rows())
    throw std::invalid_argument("orientation_weights must have one entry per target");
  const Index E = targets.rows();
  Matrix frame(1, 3 * E), frame_orientations(oriented ? 1 : 0, oriented ? 4 * E : 0);
  for (Index e = 0; e < E; ++e) {
    frame.block<1, 3>(0, 3 * e) = targets.row(e);
    if (oriented) frame_orientations.block<1, 4>(0, 4 * e) = orientations.row(e);
  }
  std::vector<IkGoal> goals;
  frame_goals(frame, 0, weights, frame_orientations, orientation_weights, goals);
  return goals;
}

IkStream& avatar(IkStreams& s, Index k) {
  if (k < 0 || k >= s.size())
    throw py::index_error("avatar " + std::to_string(k) + " is out of range: the streams have " +
                          std::to_string(s.size()));
  return s[k];
}

std::vector<std::string> status_names(const std::vector<IkStatus>& s) {
  std::vector<std::string> out;
  for (IkStatus v : s) out.emplace_back(to_string(v));
  return out;
}

}  // namespace

void bind_ik(py::module_& m) {
  m.def(
      "pose_objective",
      [](const ScaledGplvm& model, const VectorRef& x, const VectorRef& y) {
        if (y.size() != model.output_dim())
          throw std::invalid_argument("y must have D = " + std::to_string(model.output_dim()) + " entries");
        const PoseLikelihood like(model);
        PoseLikelihood::Workspace ws(like);
        Vector ya(like.active_dim()), gx(like.latent_dim()), gya(like.active_dim());
        for (Index k = 0; k < like.active_dim(); ++k) ya[k] = y[like.active()[static_cast<size_t>(k)]];
        const double v = like.value_and_gradient(x, ya, ws, gx, gya);
        Vector gy = Vector::Zero(y.size());
        for (Index k = 0; k < like.active_dim(); ++k) gy[like.active()[static_cast<size_t>(k)]] = gya[k];
        return py::make_tuple(v, gx, gy);
      },
      py::arg("model"), py::arg("x"), py::arg("y"),
      "L_IK(x, y) (method.md section 3) and its gradients (dL/dx [q], dL/dy [D]; 0 for constant columns).");

  py::class_<IkOptions>(m, "IkOptions")
      .def(py::init<>())
      .def_readwrite("max_evaluations", &IkOptions::max_evaluations)
      .def_readwrite("ftol_rel", &IkOptions::ftol_rel)
      .def_readwrite("xtol_rel", &IkOptions::xtol_rel)
      .def_readwrite("constraint_tol", &IkOptions::constraint_tol)
      .def_readwrite("feasible_tol", &IkOptions::feasible_tol)
      .def_readwrite("max_seconds", &IkOptions::max_seconds)
      .def_readwrite("restarts", &IkOptions::restarts)
      .def_readwrite("restart_evaluations", &IkOptions::restart_evaluations)
      .def_readwrite("shared_restart_budget", &IkOptions::shared_restart_budget)
      .def_readwrite("screen_evaluations", &IkOptions::screen_evaluations)
      .def_property(
          "root", [](const IkOptions& o) { return std::string(to_string(o.root)); },
          [](IkOptions& o, const std::string& name) { o.root = root_mode_from_string(name); })
      .def_readwrite("root_margin", &IkOptions::root_margin)
      .def_readwrite("root_pad", &IkOptions::root_pad)
      .def_readwrite("joint_limits", &IkOptions::joint_limits)
      .def_readwrite("limit_margin", &IkOptions::limit_margin)
      .def_readwrite("dynamics_weight", &IkOptions::dynamics_weight)
      .def_readwrite("velocity_from_previous", &IkOptions::velocity_from_previous)
      .def_readwrite("reach_margin", &IkOptions::reach_margin)
      .def_property(
          "formulation", [](const IkOptions& o) { return o.formulation == IkFormulation::Reduced ? "reduced" : "joint"; },
          [](IkOptions& o, const std::string& f) {
            if (f == "reduced") o.formulation = IkFormulation::Reduced;
            else if (f == "joint") o.formulation = IkFormulation::Joint;
            else throw std::invalid_argument("formulation must be 'reduced' or 'joint'; got '" + f + "'");
          });

  py::class_<IkResult>(m, "IkResult")
      // x and y as copies (arrays the caller owns), the rest by name.
      .def_property_readonly("x", [](const IkResult& r) { return Vector(r.x); })
      .def_property_readonly("y", [](const IkResult& r) { return Vector(r.y); })
      .def_readonly("error", &IkResult::error)
      .def_readonly("orientation_error", &IkResult::orientation_error)
      .def_readonly("objective", &IkResult::objective)
      .def_property_readonly("status", [](const IkResult& r) { return std::string(to_string(r.status)); })
      .def_readonly("iterations", &IkResult::iterations)
      .def_readonly("seconds", &IkResult::seconds)
      .def_readonly("model_seconds", &IkResult::model_seconds)
      .def_readonly("kinematics_seconds", &IkResult::kinematics_seconds)
      .def_readonly("projection_iterations", &IkResult::projection_iterations);

  py::class_<TrajectoryResult>(m, "TrajectoryResult")
      .def_readonly("X", &TrajectoryResult::X)
      .def_readonly("Y", &TrajectoryResult::Y)
      .def_readonly("errors", &TrajectoryResult::errors)
      .def_readonly("orientation_errors", &TrajectoryResult::orientation_errors)
      .def_readonly("objectives", &TrajectoryResult::objectives)
      .def_property_readonly("statuses", [](const TrajectoryResult& r) { return status_names(r.statuses); })
      .def_readonly("iterations", &TrajectoryResult::iterations)
      .def_readonly("seconds", &TrajectoryResult::seconds)
      .def_readonly("model_seconds", &TrajectoryResult::model_seconds)
      .def_readonly("kinematics_seconds", &TrajectoryResult::kinematics_seconds)
      .def_readonly("projection_iterations", &TrajectoryResult::projection_iterations);

  // Pose priors (pose_prior.hpp), held by shared pointer: a solver and a
  // blend share them.
  py::class_<PosePrior, std::shared_ptr<PosePrior>>(m, "PosePrior")
      .def_property_readonly("latent_dim", &PosePrior::latent_dim)
      .def_property_readonly("output_dim", &PosePrior::output_dim)
      .def_property_readonly("active", &PosePrior::active)
      .def_property_readonly("home", [](const PosePrior& p) { return Vector(p.home()); })
      .def(
          "objective",
          [](const PosePrior& p, const VectorRef& z, const VectorRef& y) {
            if (y.size() != p.output_dim())
              throw std::invalid_argument("y must have D = " + std::to_string(p.output_dim()) + " entries");
            const auto ws = p.workspace();
            Vector ya(p.active_dim()), gz(p.latent_dim()), gya(p.active_dim());
            for (Index k = 0; k < p.active_dim(); ++k) ya[k] = y[p.active()[static_cast<size_t>(k)]];
            const double v = p.value_and_gradient(z, ya, *ws, gz, gya);
            Vector gy = Vector::Zero(y.size());
            for (Index k = 0; k < p.active_dim(); ++k) gy[p.active()[static_cast<size_t>(k)]] = gya[k];
            return py::make_tuple(v, gz, gy);
          },
          py::arg("z"), py::arg("y"), "L(z, y) and its gradients (dL/dz [Q], dL/dy [D]; 0 for constant columns).")
      .def(
          "centre",
          [](const PosePrior& p, const VectorRef& z) {
            if (z.size() != p.latent_dim())
              throw std::invalid_argument("z must have Q = " + std::to_string(p.latent_dim()) + " entries");
            const auto ws = p.workspace();
            p.predict(z, *ws);
            return py::make_tuple(Vector(ws->f), Vector(ws->prec));
          },
          py::arg("z"), "(m(z), c(z)) over the varying entries: the centre and precision of L in y.");
  py::class_<FlatPrior, PosePrior, std::shared_ptr<FlatPrior>>(m, "FlatPrior")
      .def(py::init<const ScaledGplvm&>(), py::arg("model"), py::keep_alive<1, 2>());
  py::class_<HierarchicalPrior, PosePrior, std::shared_ptr<HierarchicalPrior>>(m, "HierarchicalPrior")
      .def(py::init<const HierarchicalGplvm&>(), py::arg("model"), py::keep_alive<1, 2>());
  py::class_<BlendPrior, PosePrior, std::shared_ptr<BlendPrior>>(m, "BlendPrior")
      .def(py::init([](const std::vector<std::shared_ptr<PosePrior>>& priors, std::vector<double> weights) {
             return std::make_shared<BlendPrior>(
                 std::vector<std::shared_ptr<const PosePrior>>(priors.begin(), priors.end()), std::move(weights));
           }),
           py::arg("priors"), py::arg("weights"))
      .def_property_readonly("weights", &BlendPrior::weights)
      .def_property_readonly("offsets", &BlendPrior::offsets)
      .def_property_readonly("kept", &BlendPrior::kept);

  py::class_<IkSolver>(m, "IkSolver")
      .def(py::init<const ScaledGplvm&, const Skeleton&, std::vector<std::string>, IkOptions>(), py::arg("model"),
           py::arg("skeleton"), py::arg("effectors"), py::arg("options"), py::keep_alive<1, 2>(),
           py::keep_alive<1, 3>())
      .def(py::init([](const std::shared_ptr<PosePrior>& prior, const Skeleton& skeleton,
                       std::vector<std::string> effectors, const IkOptions& options) {
             return std::make_unique<IkSolver>(std::shared_ptr<const PosePrior>(prior), skeleton,
                                               std::move(effectors), options);
           }),
           py::arg("prior"), py::arg("skeleton"), py::arg("effectors"), py::arg("options"), py::keep_alive<1, 3>())
      .def_property_readonly("latent_dim", [](const IkSolver& s) { return s.prior().latent_dim(); })
      .def("home_latent", &IkSolver::home_latent)
      .def("predicted_pose", &IkSolver::predicted_pose, py::arg("x"))
      .def_property_readonly("scale", &IkSolver::scale)
      // A copy: the solver's options are fixed at its construction.
      .def_property_readonly("options", [](const IkSolver& s) { return s.options(); })
      .def(
          "solve",
          [](const IkSolver& s, const MatrixRef& targets, const VectorRef& weights, const VectorRef& x0,
             const VectorRef& y0, const MatrixRef& orientations, const VectorRef& orientation_weights,
             std::optional<Vector> previous) {
            IkResult r;
            {
              py::gil_scoped_release release;
              const std::vector<IkGoal> goals = goals_from(targets, weights, orientations, orientation_weights);
              IkWorkspace ws(s);
              r = s.solve(goals, x0, y0, ws, LatentPrior(), previous ? &*previous : nullptr);
            }
            return r;
          },
          py::arg("targets"), py::arg("weights"), py::arg("x0"), py::arg("y0"), py::arg("orientations"),
          py::arg("orientation_weights"), py::arg("previous") = py::none())
      .def("with_velocities", &IkSolver::with_velocities, py::arg("y"), py::arg("previous"))
      .def(
          "project",
          [](const IkSolver& s, const MatrixRef& targets, const VectorRef& weights, const MatrixRef& X,
             const MatrixRef& orientations, const VectorRef& orientation_weights) {
            // One projection per row of X[T, q] onto that frame's targets[T, 3E]
            // (and orientations[T, 4E], rows of NaN: none; empty: no orientation goals),
            // a path's result frame by frame.
            const Index E = static_cast<Index>(s.effectors().size());
            check_path_goals(targets, weights, orientations, orientation_weights, E);
            if (X.rows() != targets.rows())
              throw std::invalid_argument("project needs targets [T, 3E] and X [T, q] with the same T");
            const Index T = X.rows();
            TrajectoryResult out(T, X.cols(), s.skeleton().feature_dim());
            {
              py::gil_scoped_release release;
              IkWorkspace ws(s);
              std::vector<IkGoal> goals;
              for (Index t = 0; t < T; ++t) {
                frame_goals(targets, t, weights, orientations, orientation_weights, goals);
                out.set(t, s.project(goals, X.row(t).transpose(), ws));
              }
            }
            return out;
          },
          py::arg("targets"), py::arg("weights"), py::arg("X"), py::arg("orientations") = Matrix(),
          py::arg("orientation_weights") = Vector())
      .def_property_readonly("dynamics_order", &IkSolver::dynamics_order)
      .def(
          "solve_trajectory",
          [](const IkSolver& s, const MatrixRef& targets, const VectorRef& weights, const VectorRef& x0,
             const VectorRef& y0, const MatrixRef& orientations, const VectorRef& orientation_weights) {
            py::gil_scoped_release release;
            IkWorkspace ws(s);
            return s.solve_trajectory(targets, weights, x0, y0, ws, orientations, orientation_weights);
          },
          py::arg("targets"), py::arg("weights"), py::arg("x0"), py::arg("y0"), py::arg("orientations"),
          py::arg("orientation_weights"))
      .def("solve_trajectories", &IkSolver::solve_trajectories, py::arg("targets"), py::arg("weights"),
           py::arg("x0"), py::arg("y0"), py::arg("threads") = 0, py::arg("orientations") = std::vector<Matrix>(),
           py::arg("orientation_weights") = Vector(), py::call_guard<py::gil_scoped_release>());

  py::class_<IkStream>(m, "IkStream")
      .def(py::init<const IkSolver&, const VectorRef&, const VectorRef&>(), py::arg("solver"), py::arg("x0"),
           py::arg("y0"), py::keep_alive<1, 2>())
      .def(
          "step",
          [](IkStream& s, const MatrixRef& targets, const VectorRef& weights, const MatrixRef& orientations,
             const VectorRef& orientation_weights) {
            IkResult r;
            {
              py::gil_scoped_release release;
              r = s.step(goals_from(targets, weights, orientations, orientation_weights));
            }
            return r;
          },
          py::arg("targets"), py::arg("weights"), py::arg("orientations"), py::arg("orientation_weights"))
      .def("steps", &IkStream::steps, py::arg("targets"), py::arg("weights"), py::arg("orientations"),
           py::arg("orientation_weights"), py::call_guard<py::gil_scoped_release>())
      .def("reset", py::overload_cast<>(&IkStream::reset))
      .def("reset", py::overload_cast<const VectorRef&, const VectorRef&>(&IkStream::reset), py::arg("x0"),
           py::arg("y0"))
      .def_property_readonly("frames", &IkStream::frames)
      .def_property_readonly("x", &IkStream::x)
      .def_property_readonly("y", &IkStream::y);

  py::class_<IkStreams>(m, "IkStreams")
      .def(py::init<const IkSolver&, Index, const VectorRef&, const VectorRef&, unsigned>(), py::arg("solver"),
           py::arg("K"), py::arg("x0"), py::arg("y0"), py::arg("threads") = 0, py::keep_alive<1, 2>())
      .def(
          "step",
          [](IkStreams& s, const MatrixRef& targets, const VectorRef& weights, const MatrixRef& orientations,
             const VectorRef& orientation_weights) {
            std::vector<IkResult> results;
            {
              py::gil_scoped_release release;  // every avatar's solve, on the streams' threads
              s.step(targets, weights, orientations, orientation_weights, results);
            }
            return results;
          },
          py::arg("targets"), py::arg("weights"), py::arg("orientations"), py::arg("orientation_weights"))
      .def("reset", &IkStreams::reset)
      .def_property("threads", &IkStreams::threads, &IkStreams::set_threads)
      .def("__len__", &IkStreams::size)
      .def(
          "frames", [](IkStreams& s, Index k) { return avatar(s, k).frames(); }, py::arg("k"))
      .def(
          "x", [](IkStreams& s, Index k) { return Vector(avatar(s, k).x()); }, py::arg("k"))
      .def(
          "y", [](IkStreams& s, Index k) { return Vector(avatar(s, k).y()); }, py::arg("k"));

  py::class_<DlsSolver>(m, "DlsSolver")
      .def(py::init([](const Skeleton& skel, const VectorRef& home, std::vector<std::string> effectors, double damping,
                       int max_iterations, const VectorRef& lower, const VectorRef& upper) {
             DlsSolver::Options o;
             o.lower = lower;
             o.upper = upper;
             o.damping = damping;
             o.max_iterations = max_iterations;
             return DlsSolver(skel, home, std::move(effectors), o);
           }),
           py::arg("skeleton"), py::arg("home_pose"), py::arg("effectors"), py::arg("damping") = 1e-3,
           py::arg("max_iterations") = 200, py::arg("lower") = Vector(), py::arg("upper") = Vector(),
           py::keep_alive<1, 2>())
      .def("solve_trajectory", py::overload_cast<const MatrixRef&>(&DlsSolver::solve_trajectory, py::const_),
           py::arg("targets"), py::call_guard<py::gil_scoped_release>())
      .def("solve_trajectory",
           py::overload_cast<const MatrixRef&, const MatrixRef&, const MatrixRef&>(&DlsSolver::solve_trajectory,
                                                                                  py::const_),
           py::arg("targets"), py::arg("homes"), py::arg("orientations") = Matrix(),
           py::call_guard<py::gil_scoped_release>());
}

}  // namespace gplvm_ik::python
