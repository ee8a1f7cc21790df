// SPDX-License-Identifier: BSD-3-Clause
// Differential-drive and arm kinematics, vectorised over rows of numpy arrays.
#include <cmath>
#include <string>

#include "common.hpp"
#include "mobarm/kinematics/arm.hpp"
#include "mobarm/kinematics/arm_parameter_sets.hpp"
#include "mobarm/kinematics/diff_drive.hpp"

namespace mobarm::bindings {
namespace {

using kinematics::ArmKinematics;
using kinematics::ArmParameters;
using Rows = py::array_t<double, py::array::c_style | py::array::forcecast>;

kinematics::ArmParameters arm_set(const std::string& name) {
  const auto set = kinematics::arm_parameter_set(name);
  if (!set) {
    std::string names;
    for (auto n : kinematics::kArmParameterSetNames) names.append(names.empty() ? "" : ", ").append(n);
    throw BadArgument("parameter_set = '" + name + "': expected one of " + names);
  }
  return kinematics::arm_parameters(*set);
}

/// Applies f(row_in, row_out) to each row; returns (N, k_out), or (k_out,) for a single row.
template <class F>
py::array_t<double> map_rows(const py::handle& values, const char* name, py::ssize_t k_in, py::ssize_t k_out, F&& f) {
  const bool single = py::array_t<double>::ensure(values) && py::array_t<double>::ensure(values).ndim() == 1;
  const Rows in = rows_of(values, name, k_in);
  const py::ssize_t n = in.shape(0);
  py::array_t<double> out({n, k_out});
  const double* src = in.data();
  double* dst = out.mutable_data();
  {
    py::gil_scoped_release release;
    for (py::ssize_t i = 0; i < n; ++i) f(src + i * k_in, dst + i * k_out);
  }
  if (single) return out.reshape({k_out});
  return out;
}

}  // namespace

void bind_kinematics(py::module_& m) {
  using Drive = kinematics::DiffDrive<double>;
  py::class_<Drive>(m, "DiffDrive",
                    "Differential-drive kinematics (eq. 4, 5): half_track_m is L, half the wheel track [m];\n"
                    "wheel radii in [m].")
      .def(py::init([](const py::object& half_track_m, const py::object& wheel_radius_right_m,
                       const py::object& wheel_radius_left_m) {
             return unwrap(Drive::create({real_arg("half_track_m", half_track_m),
                                          real_arg("wheel_radius_right_m", wheel_radius_right_m),
                                          real_arg("wheel_radius_left_m", wheel_radius_left_m)}));
           }),
           py::arg("half_track_m") = 0.24, py::arg("wheel_radius_right_m") = 0.0095,
           py::arg("wheel_radius_left_m") = 0.0095)
      .def(
          "twist",
          [](const Drive& d, const py::object& wheel_speeds) {
            return map_rows(wheel_speeds, "wheel_speeds (phi_R, phi_L)", 2, 2, [&d](const double* w, double* out) {
              const auto t = d.twist({w[0], w[1]});
              out[0] = t.v;
              out[1] = t.omega;
            });
          },
          py::arg("wheel_speeds"), "Eq. 4: rows (phi_R, phi_L) [rad/s] -> rows (v [m/s], omega [rad/s]).")
      .def(
          "wheel_speeds",
          [](const Drive& d, const py::object& twist) {
            return map_rows(twist, "twist (v, omega)", 2, 2, [&d](const double* t, double* out) {
              const auto w = d.wheel_speeds({t[0], t[1]});
              out[0] = w.right;
              out[1] = w.left;
            });
          },
          py::arg("twist"), "Eq. 5: rows (v [m/s], omega [rad/s]) -> rows (phi_R, phi_L) [rad/s].")
      .def_property_readonly("half_track_m", &Drive::half_track, "L, half the distance between the wheels [m].");

  m.def(
      "propagate",
      [](const py::object& pose, const py::object& v_arg, const py::object& omega_arg, const py::object& h_arg) {
        const double v = real_arg("v", v_arg), omega = real_arg("omega", omega_arg), h = real_arg("h", h_arg);
        const Rows p = rows_of(pose, "pose (x, y, heading)", 3);
        const auto q = kinematics::propagate(kinematics::Pose<double>::at(p.at(0, 0), p.at(0, 1), p.at(0, 2)),
                                             kinematics::BodyTwist<double>{v, omega}, h);
        return py::make_tuple(q.x, q.y, q.theta, q.heading);
      },
      py::arg("pose"), py::arg("v"), py::arg("omega"), py::arg("h"),
      "Exact arc for (v [m/s], omega [rad/s]) held over h [s] from pose (x, y, heading):\n"
      "returns (x, y, theta wrapped to (-pi, pi], heading continuous).");

  py::class_<ArmKinematics<double>>(m, "ArmKinematics",
                                    "Closed-form MeArm kinematics (eq. 7-12 with the four-bar 12F), lengths in [m],\n"
                                    "angles in [rad]. parameter_set: default, h60, fig30, arme, mearm_lib; keyword\n"
                                    "overrides (l0, l1, l2, l3, l3_inner, l3_outer, l4, d5, h1, l5) follow it.")
      .def(py::init([](const std::string& parameter_set, const py::kwargs& overrides) {
             ArmParameters p = arm_set(parameter_set);
             for (const auto& [key, value] : overrides) {
               const auto k = key.cast<std::string>();
               double* field = k == "l0"         ? &p.l0
                               : k == "l1"       ? &p.l1
                               : k == "l2"       ? &p.l2
                               : k == "l3"       ? &p.l3
                               : k == "l3_inner" ? &p.l3_inner
                               : k == "l3_outer" ? &p.l3_outer
                               : k == "l4"       ? &p.l4
                               : k == "d5"       ? &p.d5
                               : k == "h1"       ? &p.h1
                               : k == "l5"       ? &p.l5
                                                 : nullptr;
               if (!field)
                 throw BadArgument("arm parameter '" + k +
                                   "': expected one of l0, l1, l2, l3, l3_inner, l3_outer, l4, d5, h1, l5");
               *field = real_arg(k.c_str(), value);
             }
             return unwrap(ArmKinematics<double>::create(p));
           }),
           py::arg("parameter_set") = "default")
      .def(
          "inverse",
          [](const ArmKinematics<double>& arm, const py::object& tool) {
            const Rows p = rows_of(tool, "tool", 3);
            if (p.shape(0) != 1)
              throw ParameterError(Error{ErrorCode::kWrongSize,
                                         "tool rows (inverse takes one point; inverse_batch takes (N, 3))",
                                         double(p.shape(0)), 1.0});
            const auto q = unwrap(arm.inverse({p.at(0, 0), p.at(0, 1), p.at(0, 2)}));
            return py::make_tuple(q.theta1, q.theta2, q.theta3, q.theta3_0);
          },
          py::arg("tool"),
          "IK (10)-(12): tool point (x, y, z) [m] in the arm frame -> (theta1, theta2, theta3, theta3_0)\n"
          "[rad]. Raises UnreachableError naming the limit, the quantity and its bound.")
      .def(
          "inverse_batch",
          [](const ArmKinematics<double>& arm, const py::object& tools) {
            const Rows p = rows_of(tools, "tools", 3);
            const py::ssize_t n = p.shape(0);
            py::array_t<double> angles({n, py::ssize_t(4)});
            py::array_t<int> codes(n);
            auto a = angles.mutable_unchecked<2>();
            auto c = codes.mutable_unchecked<1>();
            for (py::ssize_t i = 0; i < n; ++i) {
              const auto q = arm.inverse({p.at(i, 0), p.at(i, 1), p.at(i, 2)});
              c(i) = q ? -1 : static_cast<int>(q.error().code);
              const double nan = std::numeric_limits<double>::quiet_NaN();
              a(i, 0) = q ? q->theta1 : nan;
              a(i, 1) = q ? q->theta2 : nan;
              a(i, 2) = q ? q->theta3 : nan;
              a(i, 3) = q ? q->theta3_0 : nan;
            }
            return py::make_tuple(angles, codes);
          },
          py::arg("tools"),
          "IK over rows (N, 3) [m]: (angles (N, 4) [rad], codes (N,)). code -1 means reachable; otherwise\n"
          "it is the ErrorCode of the failed limit and that row's angles are NaN (marked, not computed).")
      .def(
          "forward",
          [](const ArmKinematics<double>& arm, const py::object& servo_angles) {
            return map_rows(servo_angles, "servo_angles (theta1, theta2, theta3)", 3, 3,
                            [&arm](const double* q, double* out) {
                              const auto p = arm.forward(q[0], q[1], q[2]);
                              const double nan = std::numeric_limits<double>::quiet_NaN();
                              for (int i = 0; i < 3; ++i) out[i] = p ? p.value()(i) : nan;
                            });
          },
          py::arg("servo_angles"),
          "FK through (12F) and (7)-(9): rows (theta1, theta2, theta3) [rad] -> tool rows (x, y, z) [m];\n"
          "rows where the four-bar cannot be assembled are NaN.")
      .def(
          "forward_joint",
          [](const ArmKinematics<double>& arm, const py::object& joint_angles) {
            return map_rows(joint_angles, "joint_angles (theta1, theta2, theta3_0)", 3, 3,
                            [&arm](const double* q, double* out) {
                              const auto p = arm.forward_joint(q[0], q[1], q[2]);
                              for (int i = 0; i < 3; ++i) out[i] = p(i);
                            });
          },
          py::arg("joint_angles"), "FK (7)-(9): rows (theta1, theta2, theta3_0) [rad] -> tool rows (x, y, z) [m].")
      .def(
          "elbow_from_servo",
          [](const ArmKinematics<double>& arm, const py::object& theta2, const py::object& theta3) {
            return unwrap(arm.elbow_from_servo(real_arg("theta2", theta2), real_arg("theta3", theta3)));
          },
          py::arg("theta2"), py::arg("theta3"), "(12F): elbow joint theta3_0 [rad] from the servo angles.")
      .def(
          "servo_from_elbow",
          [](const ArmKinematics<double>& arm, const py::object& theta2, const py::object& theta3_0) {
            return unwrap(arm.servo_from_elbow(real_arg("theta2", theta2), real_arg("theta3_0", theta3_0)));
          },
          py::arg("theta2"), py::arg("theta3_0"), "(12): elbow servo theta3 [rad] from (theta2, theta3_0).")
      .def_property_readonly(
          "four_bar_s_range",
          [](const ArmKinematics<double>& arm) { return py::make_tuple(arm.four_bar_s_min(), arm.four_bar_s_max()); },
          "Range of the shoulder-to-wrist distance s over which the four-bar closes [m].");

  m.attr("ARM_PARAMETER_SETS") = names_tuple(kinematics::kArmParameterSetNames);
}

}  // namespace mobarm::bindings
