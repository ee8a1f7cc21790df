// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The record of one tick of the closed loop, and its schema: every signal is declared once, here,
// with its name, unit, description and column labels.  The recorder's column store, the CSV writer,
// the Python result columns, the batch stacking and the verification's signal table all iterate
// over `signal_fields<Scalar>()`; adding a signal is a member below plus one line in that list.
//
// Wheel pairs are (right, left); joints are (theta1, theta2, theta3, gripper) servo angles.

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>
#include <tuple>
#include <type_traits>

#include "mobarm/control/supervisor.hpp"
#include "mobarm/robot/robot_plant.hpp"

namespace mobarm::robot {

template <typename Scalar>
/// One tick's record: every signal the closed loop reports (the schema in signal_fields names, units and
/// labels them).
struct Signals {
  double time = 0.0;                             ///< [s]
  std::array<Scalar, 4> pose{};                  ///< x [m], y [m], theta wrapped to (-pi, pi], heading continuous [rad]
  std::array<Scalar, 2> twist{};                 ///< v [m/s], omega [rad/s], mean over the previous step
  std::array<Scalar, 2> wheel_reference{};       ///< [rad/s]
  std::array<Scalar, 2> wheel_speed{};           ///< [rad/s]
  std::array<Scalar, 2> wheel_angle{};           ///< [rad], 0 at reset
  std::array<std::int64_t, 2> encoder_count{};   ///< encoder edges counted since reset (robot/encoder.hpp)
  std::array<Scalar, 2> wheel_speed_estimate{};  ///< [rad/s], the encoder's speed estimate
  std::array<Scalar, 2> wheel_voltage{};         ///< [V]
  std::array<Scalar, kServos> joint_reference{};  ///< [rad]
  std::array<Scalar, kServos> joint_angle{};      ///< [rad]
  std::array<Scalar, kServos> servo_command{};    ///< servo plant input
  std::array<Scalar, 2> elbow{};                  ///< theta3_0 of the setpoint, theta3_0 measured (12F) [rad]
  std::array<Scalar, 3> tool_arm{};               ///< tool point, arm frame [m]
  std::array<Scalar, 3> tool_world{};             ///< tool point, world frame [m]
  control::Mode mode = control::Mode::kDriving;   ///< the supervisor's mode
  std::uint8_t waypoint = 0;                      ///< waypoint being steered to
  std::uint8_t target = 0;                        ///< arm target in progress (== count on the arm path; see the field)
  std::uint32_t faults = kFaultNone;              ///< Fault bits raised so far
};

/// One signal: a member of Signals and how it is named and labelled everywhere else.
template <class Member>
struct SignalField {
  std::string_view name;                   ///< the member's name, the Python column's name
  std::string_view unit;                   ///< per component where they differ
  std::string_view description;            ///< what it means
  std::array<std::string_view, 4> labels;  ///< CSV column of each component (unit suffixed)
  Member member;                           ///< the member of Signals it reads
};

namespace detail {
template <class T>
struct SignalShape {
  using Element = T;
  static constexpr std::size_t kWidth = 1;
};
template <class T, std::size_t N>
struct SignalShape<std::array<T, N>> {
  using Element = T;
  static constexpr std::size_t kWidth = N;
};
template <class M>
struct MemberType;
template <class C, class T>
struct MemberType<T C::*> {
  using type = T;
};
}  // namespace detail

/// The value type of a field's member (Scalar, double, an enum or an integer).
template <class Field>
using signal_member_t = typename detail::MemberType<decltype(Field::member)>::type;
/// The element type stored per component, and the number of components.
template <class Field>
using signal_element_t = typename detail::SignalShape<signal_member_t<Field>>::Element;
/// The number of components of `Field`'s signal.
template <class Field>
inline constexpr std::size_t signal_width_v = detail::SignalShape<signal_member_t<Field>>::kWidth;

/// The component `i` of a field's value in `r`, as stored (enums as their underlying integer).
template <class Field, class Record>
[[nodiscard]] constexpr auto signal_component(const Field& f, const Record& r, std::size_t i) noexcept {
  const auto& value = r.*(f.member);
  using Value = std::remove_cvref_t<decltype(value)>;
  if constexpr (signal_width_v<Field> == 1) {
    (void)i;
    if constexpr (std::is_enum_v<Value>) {
      return static_cast<std::underlying_type_t<Value>>(value);
    } else {
      return value;
    }
  } else {
    return value[i];
  }
}

/// Every signal, declared once: name, unit, description, CSV labels and the Signals member it reads.
template <typename Scalar>
[[nodiscard]] constexpr auto signal_fields() noexcept {
  using R = Signals<Scalar>;
  return std::tuple{
      SignalField{"time", "s", "simulated time", {"time_s"}, &R::time},
      SignalField{"pose",
                  "m, m, rad, rad",
                  "x, y, heading wrapped to (-pi, pi], heading continuous",
                  {"x_m", "y_m", "theta_rad", "heading_rad"},
                  &R::pose},
      SignalField{"twist",
                  "m/s, rad/s",
                  "body twist v, omega, mean over the previous step",
                  {"v_m_s", "omega_rad_s"},
                  &R::twist},
      SignalField{"wheel_reference",
                  "rad/s",
                  "wheel-speed references right, left (after the limiter)",
                  {"wheel_ref_right_rad_s", "wheel_ref_left_rad_s"},
                  &R::wheel_reference},
      SignalField{"wheel_speed",
                  "rad/s",
                  "measured wheel speeds right, left",
                  {"wheel_speed_right_rad_s", "wheel_speed_left_rad_s"},
                  &R::wheel_speed},
      SignalField{"wheel_angle",
                  "rad",
                  "wheel angles right, left since the start (what an encoder counts)",
                  {"wheel_angle_right_rad", "wheel_angle_left_rad"},
                  &R::wheel_angle},
      SignalField{"encoder_count",
                  "1",
                  "encoder edges counted right, left since the start",
                  {"encoder_count_right", "encoder_count_left"},
                  &R::encoder_count},
      SignalField{"wheel_speed_estimate",
                  "rad/s",
                  "the encoders' speed estimates right, left (what encoder feedback reads)",
                  {"wheel_speed_estimate_right_rad_s", "wheel_speed_estimate_left_rad_s"},
                  &R::wheel_speed_estimate},
      SignalField{
          "wheel_voltage", "V", "wheel voltages right, left", {"voltage_right_v", "voltage_left_v"}, &R::wheel_voltage},
      SignalField{"joint_reference",
                  "rad",
                  "joint setpoints theta1, theta2, theta3 (servo), gripper",
                  {"ref_theta1_rad", "ref_theta2_rad", "ref_theta3_rad", "ref_gripper_rad"},
                  &R::joint_reference},
      SignalField{"joint_angle",
                  "rad",
                  "measured servo angles theta1, theta2, theta3, gripper",
                  {"theta1_rad", "theta2_rad", "theta3_rad", "gripper_rad"},
                  &R::joint_angle},
      SignalField{"servo_command",
                  "1",
                  "servo plant inputs theta1, theta2, theta3, gripper",
                  {"cmd_theta1", "cmd_theta2", "cmd_theta3", "cmd_gripper"},
                  &R::servo_command},
      SignalField{"elbow",
                  "rad",
                  "theta3_0 of the setpoint, theta3_0 from the measured servo angles (12F)",
                  {"elbow_ref_rad", "elbow_rad"},
                  &R::elbow},
      SignalField{"tool_arm", "m", "tool point in the arm frame", {"tool_x_m", "tool_y_m", "tool_z_m"}, &R::tool_arm},
      SignalField{"tool_world",
                  "m",
                  "tool point in the world frame",
                  {"tool_world_x_m", "tool_world_y_m", "tool_world_z_m"},
                  &R::tool_world},
      SignalField{
          "mode", "", "supervisor mode (Mode: 0 driving, 1 braking, 2 arm, 3 recovering, 4 done)", {"mode"}, &R::mode},
      SignalField{"waypoint", "", "waypoint being steered to", {"waypoint"}, &R::waypoint},
      SignalField{
          "target",
          "",
          "arm target in progress (== count on the arm path, count + 1 when done with one; == count when done without)",
          {"target"},
          &R::target},
      SignalField{"faults", "", "Fault bits raised so far", {"faults"}, &R::faults},
  };
}

/// Calls `f(field)` for every signal, in record order.
template <typename Scalar, class F>
constexpr void for_each_signal(F&& f) {
  std::apply([&](const auto&... field) { (f(field), ...); }, signal_fields<Scalar>());
}

/// Columns of the flat table (the CSV's): the sum of the widths.
template <typename Scalar>
[[nodiscard]] constexpr std::size_t signal_column_count() noexcept {
  std::size_t n = 0;
  for_each_signal<Scalar>([&](const auto& f) { n += signal_width_v<std::remove_cvref_t<decltype(f)>>; });
  return n;
}

}  // namespace mobarm::robot
