// Bindings of the skeleton: feature layout, forward kinematics, Jacobians.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include "bindings.hpp"
#include "gplvm_ik/skeleton.hpp"

namespace py = pybind11;
using namespace gplvm_ik;

namespace gplvm_ik::python {

void bind_skeleton(py::module_& m) {
  py::class_<Skeleton> skeleton(m, "Skeleton");
  // Per-thread scratch for the allocation-free calls (Pinocchio's "data").
  py::class_<SkeletonWorkspace>(m, "SkeletonWorkspace")
      .def(py::init<const Skeleton&>(), py::arg("skeleton"), py::keep_alive<1, 2>());
  skeleton
      .def(py::init([](std::vector<std::string> names, std::vector<Index> parents, const MatrixRef& offsets,
                       const MatrixRef& fixed_rotations, std::vector<Index> translated, std::vector<Index> rotated,
                       const std::vector<std::tuple<std::string, Index, Eigen::Vector3d>>& effectors,
                       double velocity_fps) {
             std::vector<Effector> eff;
             for (const auto& [name, joint, offset] : effectors) eff.push_back({name, joint, offset});
             return Skeleton(std::move(names), std::move(parents), offsets, fixed_rotations, std::move(translated),
                             std::move(rotated), std::move(eff), velocity_fps);
           }),
           py::arg("names"), py::arg("parents"), py::arg("offsets"), py::arg("fixed_rotations"),
           py::arg("translated_joints"), py::arg("rotated_joints"), py::arg("effectors"),
           py::arg("velocity_fps") = 0.0)
      .def_property_readonly("names", &Skeleton::names)
      .def_property_readonly("parents", &Skeleton::parents)
      .def_property_readonly("offsets", &Skeleton::offsets, py::return_value_policy::copy)
      .def_property_readonly("fixed_rotations", &Skeleton::fixed_rotations, py::return_value_policy::copy)
      .def_property_readonly("translated_joints", &Skeleton::translated_joints)
      .def_property_readonly("rotated_joints", &Skeleton::rotated_joints)
      .def_property_readonly("num_joints", &Skeleton::num_joints)
      .def_property_readonly("feature_dim", &Skeleton::feature_dim)
      .def_property_readonly("pose_dim", &Skeleton::pose_dim)
      .def_property_readonly("velocity_fps", &Skeleton::velocity_fps)
      .def_property_readonly("effectors",
                             [](const Skeleton& s) {
                               std::vector<std::tuple<std::string, Index, Eigen::Vector3d>> out;
                               for (const Effector& e : s.effectors()) out.emplace_back(e.name, e.joint, e.offset);
                               return out;
                             })
      .def("joint_index", &Skeleton::joint_index, py::arg("name"))
      .def("effector_index", &Skeleton::effector_index, py::arg("name"))
      .def("translation_slot", &Skeleton::translation_slot, py::arg("joint"))
      .def("rotation_slot", &Skeleton::rotation_slot, py::arg("joint"))
      .def("joint_positions_batch", &Skeleton::joint_positions_batch, py::arg("Y"),
           py::call_guard<py::gil_scoped_release>())
      .def("effector_positions", &Skeleton::effector_positions, py::arg("Y"), py::arg("effector"),
           py::call_guard<py::gil_scoped_release>())
      .def("effector_orientations", &Skeleton::effector_orientations, py::arg("Y"), py::arg("effector"),
           py::call_guard<py::gil_scoped_release>())
      .def("effector_jacobian", py::overload_cast<const VectorRef&, Index>(&Skeleton::effector_jacobian, py::const_),
           py::arg("y"), py::arg("effector"))
      .def(
          "effector_jacobian_into",
          [](const Skeleton& s, const VectorRef& y, Index e, SkeletonWorkspace& ws, Eigen::Ref<Matrix> J,
             Eigen::Ref<Eigen::Vector3d> position) {
            if (static_cast<Index>(ws.position.size()) != s.num_joints())
              throw std::invalid_argument("the workspace belongs to a skeleton with another number of joints");
            position = s.effector_jacobian(y, e, ws, J);
          },
          py::arg("y"), py::arg("effector"), py::arg("workspace"), py::arg("J").noconvert(),
          py::arg("position").noconvert(),
          "Writes the effector position into `position` [3] and d position / dy into the Fortran-ordered "
          "float64 array `J` [3, D]; allocates nothing.")
      .def("save", &Skeleton::save, py::arg("path"), py::call_guard<py::gil_scoped_release>())
      .def_static("load", &Skeleton::load, py::arg("path"), py::call_guard<py::gil_scoped_release>())
      .def(py::pickle([](const Skeleton& s) { return py::bytes(s.to_bytes()); },
                      [](const py::bytes& b) { return Skeleton::from_bytes(std::string(b)); }));
}

}  // namespace gplvm_ik::python
