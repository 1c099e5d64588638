// Python names for the JETANK arm kinematics (agv._core); names only, no logic.
#include <agv/arm/arm_kinematics.hpp>

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <sstream>
#include <string>

namespace py = pybind11;
using namespace pybind11::literals;
using agv::arm::ArmGeometry;
using agv::arm::ArmKinematics;
using agv::arm::ElbowMode;
using agv::arm::IkResult;
using agv::arm::IkStatus;
using agv::arm::JointAngles;
using agv::arm::JointLimits;

namespace {

// A target as (x, y, z) [mm]: 3 real numbers (int or float; bool, complex, strings, objects and
// other sizes are a TypeError naming the value, where Eigen's caster dropped an imaginary part).
Eigen::Vector3d target_of(const py::object& value) {
  const py::array a = py::array::ensure(value);
  const char kind = a ? a.dtype().kind() : 'O';
  const bool shape_ok = a && a.size() == 3 && a.ndim() >= 1 && a.ndim() <= 2;
  if (!shape_ok || (kind != 'i' && kind != 'u' && kind != 'f'))
    throw py::type_error("target_mm = " + py::repr(value).cast<std::string>() +
                         " must be 3 real numbers (x, y, z) in mm");
  const auto xyz = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
  return {xyz.data()[0], xyz.data()[1], xyz.data()[2]};
}

// Throws ValueError naming the target unless all its coordinates are finite.
Eigen::Vector3d finite_target(const py::object& value) {
  const Eigen::Vector3d t = target_of(value);
  if (!t.allFinite()) {
    std::ostringstream s;
    s << "target_mm = (" << t.x() << ", " << t.y() << ", " << t.z() << ") must be finite";
    throw py::value_error(s.str());
  }
  return t;
}

// Throws ValueError naming the first non-finite joint angle.
const JointAngles& finite_joints(const JointAngles& q) {
  const struct {
    const char* name;
    double value;
  } joints[] = {{"yaw_rad", q.yaw_rad}, {"shoulder_rad", q.shoulder_rad},
                {"elbow_rad", q.elbow_rad}};
  for (const auto& j : joints) {
    if (std::isfinite(j.value)) continue;
    std::ostringstream s;
    s << "JointAngles." << j.name << " = " << j.value << " must be finite";
    throw py::value_error(s.str());
  }
  return q;
}

// Throws ValueError "reach_intervals_x: <name> = <value> must be finite" unless finite.
void require_finite(const char* name, double value) {
  if (std::isfinite(value)) return;
  std::ostringstream s;
  s << "reach_intervals_x: " << name << " = " << value << " must be finite";
  throw py::value_error(s.str());
}

// JointLimits and ArmGeometry (dimensions and limits).
void bind_geometry(py::module_& m) {
  py::class_<JointLimits>(m, "JointLimits")
      .def(py::init<double, double>(), "min_rad"_a, "max_rad"_a)
      .def_readwrite("min_rad", &JointLimits::min_rad)
      .def_readwrite("max_rad", &JointLimits::max_rad);

  py::class_<ArmGeometry>(m, "ArmGeometry", "JETANK arm dimensions [mm] and joint limits [rad]")
      .def(py::init<>())
      .def("validate", &agv::arm::validate, "Raises ValueError naming a bad dimension or limit.")
      .def_readwrite("upper_arm_mm", &ArmGeometry::upper_arm_mm)
      .def_readwrite("forearm_mm", &ArmGeometry::forearm_mm)
      .def_readwrite("gripper_offset_mm", &ArmGeometry::gripper_offset_mm)
      .def_readwrite("gripper_normal_mm", &ArmGeometry::gripper_normal_mm)
      .def_readwrite("base_x_mm", &ArmGeometry::base_x_mm)
      .def_readwrite("base_y_mm", &ArmGeometry::base_y_mm)
      .def_readwrite("shoulder_height_mm", &ArmGeometry::shoulder_height_mm)
      .def_readwrite("shoulder_offset_mm", &ArmGeometry::shoulder_offset_mm)
      .def_readwrite("yaw", &ArmGeometry::yaw)
      .def_readwrite("shoulder", &ArmGeometry::shoulder)
      .def_readwrite("elbow", &ArmGeometry::elbow);
}

// JointAngles (defaults: the C++ struct's), ElbowMode, IkStatus and IkResult.
void bind_ik_types(py::module_& m) {
  const JointAngles d{};
  py::class_<JointAngles>(m, "JointAngles")
      .def(py::init<double, double, double>(), "yaw_rad"_a = d.yaw_rad,
           "shoulder_rad"_a = d.shoulder_rad, "elbow_rad"_a = d.elbow_rad)
      .def_readwrite("yaw_rad", &JointAngles::yaw_rad)
      .def_readwrite("shoulder_rad", &JointAngles::shoulder_rad)
      .def_readwrite("elbow_rad", &JointAngles::elbow_rad);

  py::enum_<ElbowMode>(m, "ElbowMode", "Which of the two planar IK solutions to use.")
      .value("up", ElbowMode::up)
      .value("down", ElbowMode::down)
      .value("any", ElbowMode::any);

  py::enum_<IkStatus>(m, "IkStatus", "Outcome of an IK query.")
      .value("ok", IkStatus::ok)
      .value("out_of_reach", IkStatus::out_of_reach)
      .value("joint_limit", IkStatus::joint_limit)
      .value("invalid_input", IkStatus::invalid_input);

  py::class_<IkResult>(m, "IkResult")
      .def_readonly("status", &IkResult::status)
      .def_readonly("joints", &IkResult::joints)
      .def_readonly("miss_mm", &IkResult::miss_mm)
      .def_readonly("limiting_joint", &IkResult::limiting_joint)
      .def_readonly("limit_excess_rad", &IkResult::limit_excess_rad)
      .def_readonly("elbow", &IkResult::elbow);
}

// The ArmKinematics class; its constructor's std::invalid_argument (a bad geometry value)
// becomes ValueError.
void bind_kinematics(py::module_& m) {
  py::class_<ArmKinematics>(m, "ArmKinematics",
                            "Analytic FK/IK of the JETANK arm (robot frame, mm, rad)")
      .def(py::init<const ArmGeometry&>(), "geometry"_a = ArmGeometry{})
      // A copy: a reference would let kinematics.geometry.<field> = v skip the validation.
      .def_property_readonly(
          "geometry", [](const ArmKinematics& k) { return k.geometry(); },
          "A copy of the geometry in use (changing it changes nothing: build a new ArmKinematics).")
      .def(
          "forward",
          [](const ArmKinematics& k, const JointAngles& q) {
            return k.forward(finite_joints(q));
          },
          "joints"_a, "Gripping point [mm] in the robot frame for the (finite) joint angles.")
      .def(
          "inverse",
          [](const ArmKinematics& k, const py::object& target, ElbowMode mode) {
            IkResult r;
            k.inverse(target_of(target), mode, r);
            return r;
          },
          "target_mm"_a, "elbow"_a = ElbowMode::any,
          "Joint angles putting the gripping point at target_mm, as an IkResult "
          "(status invalid_input for a non-finite target).")
      .def(
          "reachable",
          [](const ArmKinematics& k, const py::object& target, ElbowMode mode) {
            return k.reachable(target_of(target), mode);
          },
          "target_mm"_a, "elbow"_a = ElbowMode::any,
          "True when inverse() succeeds for the target and elbow mode.")
      .def(
          "distance_to_workspace_mm",
          [](const ArmKinematics& k, const py::object& target) {
            return k.distance_to_workspace_mm(finite_target(target));
          },
          "target_mm"_a,
          "Distance [mm] from the (finite) target to the reachable workspace (0 inside).")
      .def("within_limits", &ArmKinematics::within_limits, "joints"_a,
           "True when every joint is inside its limits.")
      .def(
          "reach_intervals_x",
          [](const ArmKinematics& k, double y_mm, double z_mm, ElbowMode mode) {
            require_finite("y_mm", y_mm);
            require_finite("z_mm", z_mm);
            std::vector<std::pair<double, double>> out;
            for (const auto& run : k.reach_intervals_x(y_mm, z_mm, mode))
              out.emplace_back(run.min_mm, run.max_mm);
            return out;
          },
          "y_mm"_a, "z_mm"_a, "elbow"_a = ElbowMode::any,
          "Ascending (min_mm, max_mm) runs of robot-frame x where (x, y_mm, z_mm) is reachable.");
}

}  // namespace

void bind_arm(py::module_& m) {
  bind_geometry(m);
  bind_ik_types(m);
  bind_kinematics(m);
}
