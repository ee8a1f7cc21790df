// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// What drives the robot, chosen per run: the scenario's own loop, or a user's controller at one of
// three levels (the rest of the loop stays the core's):
//
//   scenario      waypoint base controller, supervisor and arm targets of the scenario (the paper)
//   plant_inputs  wheel voltages [V] and servo commands: no controller of the core runs
//   setpoints     wheel-speed references [rad/s] and joint (servo) angle references [rad]: the
//                 core's wheel and joint PI loops track them
//   task          base twist (v [m/s], omega [rad/s]) through eq. 5 and the curvature-keeping
//                 limiter, and a tool point in the arm frame [m] through the IK (plus the gripper
//                 angle [rad]); an unreachable point holds the last reachable one and raises
//                 kFaultCommandUnreachable
//
// The fields are declared once here (command_fields): the Python views and the Gymnasium action
// scaling are derived from this list.
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>

#include "mobarm/kinematics/arm.hpp"
#include "mobarm/robot/robot_plant.hpp"

namespace mobarm::robot {

/// Which values of a Command drive the robot (see the file's header): the scenario's own controllers, plant
/// inputs, setpoints, or task-space commands.
enum class CommandLevel : std::uint8_t { kScenario, kPlantInputs, kSetpoints, kTask };

/// The levels' names, in CommandLevel's order.
inline constexpr std::array<std::string_view, 4> kCommandLevelNames{"scenario", "plant_inputs", "setpoints", "task"};

/// The level's name ("scenario", "plant_inputs", "setpoints", "task").
[[nodiscard]] constexpr std::string_view command_level_name(CommandLevel level) noexcept {
  return kCommandLevelNames[static_cast<std::size_t>(level)];
}
/// The level named `name`, or nothing.
[[nodiscard]] constexpr std::optional<CommandLevel> command_level_by_name(std::string_view name) noexcept {
  for (std::size_t i = 0; i < kCommandLevelNames.size(); ++i)
    if (kCommandLevelNames[i] == name) return static_cast<CommandLevel>(i);
  return std::nullopt;
}

/// The values of every level; only those of `level` are read.
template <typename Scalar>
struct Command {
  /// the level whose values are read (kScenario: the scenario's own controllers drive)
  CommandLevel level = CommandLevel::kScenario;
  std::array<Scalar, 2> wheel_voltage{};          ///< plant_inputs: right, left [V]
  std::array<Scalar, kServos> servo_command{};    ///< plant_inputs: theta1, theta2, theta3, gripper
  std::array<Scalar, 2> wheel_reference{};        ///< setpoints: right, left [rad/s]
  std::array<Scalar, kServos> joint_reference{};  ///< setpoints: servo angles [rad]
  std::array<Scalar, 2> twist{};                  ///< task: v [m/s], omega [rad/s]
  std::array<Scalar, 3> tool_point{};             ///< task: x, y, z in the arm frame [m]
  std::array<Scalar, 1> gripper{};                ///< task: gripper angle [rad]
};

template <typename Scalar, std::size_t N>
/// One command field: a member of Command with its name, unit and level, declared once for the bindings, the
/// FMU and the tasks.
struct CommandField {
  std::string_view name;  ///< the member's name (as in Python and the FMU's `command.<label>` inputs)
  std::string_view unit;  ///< its unit
  CommandLevel level;     ///< the level at which it is read
  /// A pointer to a member of Command holding N values.
  using Member = std::array<Scalar, N> Command<Scalar>::*;
  Member member;                           ///< the member of Command it names
  std::array<std::string_view, N> labels;  ///< each component's name with its unit (as the signals' CSV labels)
  static constexpr std::size_t width = N;  ///< components
};

/// Calls f(field) for each command field, in declaration order.
template <typename Scalar, class F>
constexpr void for_each_command_field(F&& f) {
  using C = Command<Scalar>;
  f(CommandField<Scalar, 2>{
      "wheel_voltage", "V", CommandLevel::kPlantInputs, &C::wheel_voltage, {"voltage_right_v", "voltage_left_v"}});
  f(CommandField<Scalar, kServos>{"servo_command",
                                  "servo input",
                                  CommandLevel::kPlantInputs,
                                  &C::servo_command,
                                  {"cmd_theta1", "cmd_theta2", "cmd_theta3", "cmd_gripper"}});
  f(CommandField<Scalar, 2>{"wheel_reference",
                            "rad/s",
                            CommandLevel::kSetpoints,
                            &C::wheel_reference,
                            {"wheel_ref_right_rad_s", "wheel_ref_left_rad_s"}});
  f(CommandField<Scalar, kServos>{"joint_reference",
                                  "rad",
                                  CommandLevel::kSetpoints,
                                  &C::joint_reference,
                                  {"ref_theta1_rad", "ref_theta2_rad", "ref_theta3_rad", "ref_gripper_rad"}});
  f(CommandField<Scalar, 2>{"twist", "m/s, rad/s", CommandLevel::kTask, &C::twist, {"v_m_s", "omega_rad_s"}});
  f(CommandField<Scalar, 3>{
      "tool_point", "m", CommandLevel::kTask, &C::tool_point, {"tool_point_x_m", "tool_point_y_m", "tool_point_z_m"}});
  f(CommandField<Scalar, 1>{"gripper", "rad", CommandLevel::kTask, &C::gripper, {"gripper_rad"}});
}

/// What a command level keeps between ticks: the last finite value of each command field, the
/// task level's IK latch (the point it last solved and its angles), and the faults commands
/// raised.  One per robot: a batch of robots driven at a command level keeps one per lane.
template <typename Scalar>
struct CommandState {
  Command<Scalar> accepted{};          ///< the last finite value of each field (the rest command after a reset)
  std::array<Scalar, 3> task_point{};  ///< the tool point the task level's IK last solved [m]
  kinematics::ArmAngles<Scalar> task_angles{};  ///< its angles (the home pose until one is solved)
  bool task_reachable = true;                   ///< whether task_point was reachable
  std::uint32_t faults = 0;                     ///< kFaultNonFiniteCommand, kFaultCommandUnreachable since the reset
};

/// Takes each field of `c`'s level that is finite throughout into state.accepted; a field that is
/// not raises kFaultNonFiniteCommand in state.faults and its last finite value holds.
template <typename Scalar>
void accept_command(const Command<Scalar>& c, CommandState<Scalar>& state) noexcept {
  state.accepted.level = c.level;
  for_each_command_field<Scalar>([&](const auto& f) {
    if (f.level != c.level) return;
    const auto& values = c.*(f.member);
    bool finite = true;
    for (Scalar v : values) finite = finite && std::isfinite(v);
    if (finite) {
      state.accepted.*(f.member) = values;
    } else {
      state.faults |= kFaultNonFiniteCommand;
    }
  });
}

/// Command `command` at its level (not kScenario) as a robot's controller takes it, `state` its
/// command state: a field not finite in every component is not taken (accept_command()); the
/// setpoints into `wheel` and `joint`, the plant inputs into `inputs`, the task level's twist
/// through eq. 5 (`drive`) and the limiter (`wheel_speed_limit`) and its tool point through the IK
/// (`arm`) when it moves (kFaultCommandUnreachable while it cannot be reached, the last reachable
/// angles held).  Returns the level applied.
template <typename Scalar>
CommandLevel apply_command(const Command<Scalar>& command, CommandState<Scalar>& state,
                           const kinematics::DiffDrive<Scalar>& drive, Scalar wheel_speed_limit,
                           const kinematics::ArmKinematics<Scalar>& arm, kinematics::WheelSpeeds<Scalar>& wheel,
                           std::array<Scalar, kServos>& joint, PlantInputs<Scalar>& inputs) noexcept {
  accept_command(command, state);
  const Command<Scalar>& c = state.accepted;
  switch (c.level) {
    case CommandLevel::kScenario: break;
    case CommandLevel::kPlantInputs:
      inputs.voltage_right = c.wheel_voltage[0];
      inputs.voltage_left = c.wheel_voltage[1];
      inputs.servo_command = c.servo_command;
      break;
    case CommandLevel::kSetpoints:
      wheel = {c.wheel_reference[0], c.wheel_reference[1]};
      joint = c.joint_reference;
      break;
    case CommandLevel::kTask:
      wheel = kinematics::limit_wheel_speeds(drive.wheel_speeds(kinematics::BodyTwist<Scalar>{c.twist[0], c.twist[1]}),
                                             wheel_speed_limit)
                  .speeds;
      // IK only when the point moves (half a dozen transcendental calls).
      if (c.tool_point != state.task_point) {
        state.task_point = c.tool_point;
        auto q = arm.inverse(Eigen::Matrix<Scalar, 3, 1>(c.tool_point[0], c.tool_point[1], c.tool_point[2]));
        if (q) {
          state.task_angles = q.value();
          state.task_reachable = true;
        } else {
          state.task_reachable = false;
        }
      }
      if (!state.task_reachable) state.faults |= kFaultCommandUnreachable;
      joint = {state.task_angles.theta1, state.task_angles.theta2, state.task_angles.theta3, c.gripper[0]};
      break;
  }
  return c.level;
}

}  // namespace mobarm::robot
