// SPDX-License-Identifier: BSD-3-Clause
// The jerk-limited profile and the arm path of a scenario, as the controller builds them.
#include <cmath>
#include <limits>

#include "common.hpp"
#include "mobarm/control/arm_path.hpp"
#include "mobarm/control/motion_profile.hpp"
#include "mobarm/robot/robot_controller.hpp"

namespace mobarm::bindings {

namespace {

/// A scenario's path with the kinematics it is solved with and the preview lead.
struct ScenarioPath {
  control::ArmPath<double> path;
  kinematics::ArmKinematics<double> arm;
  double lead_s = 0.0;
  kinematics::GripperParameters gripper;
};

/// The times of `values` (a sequence of finite numbers), or a ParameterError naming `times`.
py::array_t<double, py::array::c_style | py::array::forcecast> times_of(const py::handle& values) {
  auto t = array_of(values, "times", 1);
  const double* p = t.data();
  for (py::ssize_t i = 0; i < t.size(); ++i)
    if (!std::isfinite(p[i])) throw ParameterError(Error{ErrorCode::kNonFinite, "times", p[i]});
  return t;
}

}  // namespace

void bind_path(py::module_& m) {
  using Profile = control::JerkLimitedProfile;
  py::class_<Profile>(m, "JerkLimitedProfile",
                      "The time-optimal rest-to-rest profile of one coordinate over `distance` within a\n"
                      "speed, an acceleration and a jerk limit (the seven-phase double S; infinite speed or\n"
                      "acceleration: no such limit).")
      .def(py::init([](const py::object& distance, const py::object& speed, const py::object& acceleration,
                       const py::object& jerk) {
             return unwrap(Profile::create(
                 real_arg("distance", distance),
                 {real_arg("speed", speed), real_arg("acceleration", acceleration), real_arg("jerk", jerk)}));
           }),
           py::arg("distance"), py::arg("speed"), py::arg("acceleration"), py::arg("jerk"))
      .def_property_readonly("duration", &Profile::duration, "The total time [s].")
      .def_property_readonly("distance", &Profile::distance, "The distance covered.")
      .def_property_readonly("peak_speed", &Profile::peak_speed, "The highest speed reached.")
      .def_property_readonly("peak_acceleration", &Profile::peak_acceleration,
                             "The largest magnitude of the acceleration reached.")
      .def_property_readonly("jerk_time", &Profile::jerk_time, "Each jerk phase T_j [s].")
      .def_property_readonly("acceleration_time", &Profile::acceleration_time, "The acceleration phase T_a [s].")
      .def_property_readonly("cruise_time", &Profile::cruise_time, "The cruise T_v [s].")
      .def(
          "sample",
          [](const Profile& p, const py::object& times) {
            const auto t = times_of(times);
            py::array_t<double> out({t.size(), py::ssize_t(4)});
            auto o = out.mutable_unchecked<2>();
            for (py::ssize_t i = 0; i < t.size(); ++i) {
              const auto s = p.sample(t.data()[i]);
              o(i, 0) = s.position, o(i, 1) = s.speed, o(i, 2) = s.acceleration, o(i, 3) = s.jerk;
            }
            return out;
          },
          py::arg("times"), "Rows (position, speed, acceleration, jerk) at each time [s].");

  py::class_<ScenarioPath>(m, "ArmPath",
                           "The arm path of a scenario as its controller builds it: validated (every sample\n"
                           "reachable), time-scaled, and evaluated by closed-form IK.  Times count from the\n"
                           "path's start; the controller takes its setpoints `lead_s` ahead.")
      .def(py::init([](const py::object& scenario) {
             const auto s = scenario_arg(scenario);
             auto controller = unwrap(robot::RobotController<double>::create(s));
             if (!controller.has_path()) throw ParameterError(Error{ErrorCode::kTooFewPoints, "arm_path", 0.0, 1.0});
             return ScenarioPath{controller.path(), controller.arm(), controller.path_lead(), s.robot.gripper};
           }),
           py::arg("scenario"))
      .def_property_readonly(
          "duration", [](const ScenarioPath& p) { return p.path.duration(); }, "The time the whole path takes [s].")
      .def_property_readonly(
          "lead_s", [](const ScenarioPath& p) { return p.lead_s; },
          "How far ahead the controller takes its setpoints [s] (0 without path.preview).")
      .def_property_readonly(
          "motions",
          [](const ScenarioPath& p) {
            py::list out;
            for (std::size_t i = 0; i < p.path.motion_count(); ++i) {
              const auto& profile = p.path.motion_profile(i);
              const double end = i + 1 < p.path.motion_count() ? p.path.motion_start(i + 1) : p.path.duration();
              out.append(
                  py::dict(py::arg("segment") = p.path.motion_segment(i), py::arg("start_s") = p.path.motion_start(i),
                           py::arg("duration_s") = end - p.path.motion_start(i),
                           py::arg("distance") = profile.distance(), py::arg("peak_speed") = profile.peak_speed()));
            }
            return out;
          },
          "Each rest-to-rest motion: its first segment, start and duration [s], distance and peak speed\n"
          "(m and m/s along lines and arcs; rad and rad/s for moves and grips).")
      .def(
          "sample",
          [](const ScenarioPath& p, const py::object& times) {
            const auto t = times_of(times);
            const py::ssize_t n = t.size();
            py::array_t<double> tool({n, py::ssize_t(3)}), joints({n, py::ssize_t(robot::kServos)}), elbow(n), jaw(n);
            py::array_t<bool> reachable(n);
            auto x = tool.mutable_unchecked<2>();
            auto q = joints.mutable_unchecked<2>();
            auto e = elbow.mutable_unchecked<1>();
            auto w = jaw.mutable_unchecked<1>();
            auto ok = reachable.mutable_unchecked<1>();
            for (py::ssize_t i = 0; i < n; ++i) {
              const auto r = p.path.at(t.data()[i], p.arm);
              for (int k = 0; k < 3; ++k) x(i, k) = r.tool(k);
              q(i, 0) = r.angles.theta1, q(i, 1) = r.angles.theta2, q(i, 2) = r.angles.theta3, q(i, 3) = r.gripper;
              e(i) = r.angles.theta3_0;
              w(i) = p.gripper.width(double(r.gripper));
              ok(i) = r.reachable;
            }
            return py::dict(py::arg("tool") = tool, py::arg("joint_reference") = joints, py::arg("elbow") = elbow,
                            py::arg("jaw_width") = jaw, py::arg("reachable") = reachable);
          },
          py::arg("times"),
          "The reference at each time [s]: tool (N, 3) [m] in the arm frame, joint_reference (N, 4)\n"
          "(theta1, theta2, theta3, gripper) [rad], elbow theta3_0 (N,) [rad], jaw_width (N,) [m] of the\n"
          "gripper's setpoint, reachable (N,).");

  m.def(
      "jaw_width",
      [](const py::object& angles, const py::object& scenario) {
        const auto gripper = scenario_arg(scenario).robot.gripper;
        const auto q = array_of(angles, "angles", 1);
        py::array_t<double> out(q.size());
        auto w = out.mutable_unchecked<1>();
        for (py::ssize_t i = 0; i < q.size(); ++i) w(i) = gripper.width(q.data()[i]);
        return out;
      },
      py::arg("angles"), py::arg("scenario") = "paper",
      "The jaw opening [m] at each gripper servo angle [rad] (N,), through the claw's geometry of\n"
      "`scenario` (its gripper table; docs/model.md section 15): 0 where the jaws meet or press.");

  py::tuple kinds(control::kPathSegmentKinds.size());
  for (std::size_t i = 0; i < control::kPathSegmentKinds.size(); ++i) {
    const auto& k = control::kPathSegmentKinds[i];
    kinds[i] = py::make_tuple(std::string(k.name), k.values, std::string(k.meaning));
  }
  m.attr("PATH_SEGMENT_KINDS") = kinds;
}

}  // namespace mobarm::bindings
