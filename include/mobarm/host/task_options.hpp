// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// What a learning task is asked (host/task_episode.hpp describes the tasks): the task, its
// options, what one step returns and what a task reads of the robot at a tick.

#include <array>
#include <cstdint>
#include <numbers>
#include <optional>
#include <string_view>
#include <tuple>

#include "mobarm/core/error.hpp"
#include "mobarm/robot/command.hpp"
#include "mobarm/robot/robot_plant.hpp"
#include "mobarm/robot/scenario.hpp"

namespace mobarm::host {

/// The learning tasks (see the file's header).
enum class Task : std::uint8_t { kReach, kGoTo, kPaper, kPath };
/// The tasks' names, in Task's order.
inline constexpr std::array<std::string_view, 4> kTaskNames{"reach", "goto", "paper", "path"};

/// The task named `name` ("reach", "goto", "paper", "path"), or nothing.
[[nodiscard]] constexpr std::optional<Task> task_by_name(std::string_view name) noexcept {
  for (std::size_t i = 0; i < kTaskNames.size(); ++i)
    if (kTaskNames[i] == name) return static_cast<Task>(i);
  return std::nullopt;
}

/// What a learning task asks and how an action is read (see the file's header).
struct TaskOptions {
  Task task = Task::kReach;  ///< the task: reach, goto, paper or path
  /// the command level actions are read at (not kScenario)
  robot::CommandLevel level = robot::CommandLevel::kSetpoints;
  std::int64_t control_ticks = 200;               ///< ticks per action (20 ms at 0.1 ms)
  std::int64_t max_steps = 0;                     ///< actions per episode; 0: the task's default
  double max_voltage_v = 12.0;                    ///< plant_inputs: |wheel voltage| at action 1
  double max_wheel_speed_rad_s = 30.0;            ///< setpoints: |wheel-speed reference| at action 1
  double max_speed_m_s = 0.4;                     ///< task: |v| at action 1
  double max_turn_rad_s = 1.5;                    ///< task: |omega| at action 1
  double gripper_max_rad = std::numbers::pi / 2;  ///< the gripper's range is [0, gripper_max_rad]
  double goal_radius_m = 2.0;                     ///< goto: goals within this distance of the start
  double tool_range_m = 0.1;                      ///< task: |tool point - home point| per axis at action 1
  /// The scenario's pushes (pushes[]) during episodes.  Off by default for every task: a push is
  /// a disturbance a study asks for, not something a task inherits from the scenario it runs on
  /// (the paper preset's 1 m push at 10 s would otherwise end every 10 s goto episode teleported).
  bool pushes = false;

  /// `s` as the task runs it: without its pushes unless `pushes` asks for them.
  [[nodiscard]] robot::Scenario scenario(const robot::Scenario& s) const {
    robot::Scenario out = s;
    if (!pushes) out.pushes.clear();
    return out;
  }

  /// The first invalid field, named, or nothing.
  [[nodiscard]] std::optional<Error> validate() const noexcept {
    Checks checks;
    checks.positive("max_voltage_v", max_voltage_v)
        .positive("max_wheel_speed_rad_s", max_wheel_speed_rad_s)
        .positive("max_speed_m_s", max_speed_m_s)
        .positive("max_turn_rad_s", max_turn_rad_s)
        .positive("gripper_max_rad", gripper_max_rad)
        .positive("goal_radius_m", goal_radius_m)
        .positive("tool_range_m", tool_range_m);
    if (level == robot::CommandLevel::kScenario)
      checks.fail(Error{ErrorCode::kOutOfRange,
                        "level (scenario drives itself; choose plant_inputs, setpoints or task)", 0.0, 1.0, 3.0});
    if (control_ticks < 1 || control_ticks > (std::int64_t{1} << 40))
      checks.fail(Error{ErrorCode::kOutOfRange, "control_ticks", double(control_ticks), 1.0, 1099511627776.0});
    if (max_steps < 0 || max_steps > (std::int64_t{1} << 40))
      checks.fail(Error{ErrorCode::kOutOfRange, "max_steps", double(max_steps), 0.0, 1099511627776.0});
    return checks.result();
  }
};

/// What one step() of an environment returns.
struct TaskOutcome {
  double reward = 0.0;      ///< the step's reward (a time integral over the control period)
  bool terminated = false;  ///< the episode ended by the task (arrived, every target reached)
  bool truncated = false;   ///< the episode hit max_steps
};

/// What a task reads of the robot at a tick: the fields of MobileManipulator's record (Signals)
/// that goals, rewards and observations use, with the record's names.  The record itself is one;
/// the batched engine fills this from its lanes (task_measurement_fields).
struct TaskMeasurement {
  std::array<double, 4> pose{};                      ///< x, y [m], theta, heading [rad]
  std::array<double, 2> twist{};                     ///< v [m/s], omega [rad/s]
  std::array<double, 2> wheel_speed{};               ///< right, left [rad/s]
  std::array<double, robot::kServos> joint_angle{};  ///< measured servo angles [rad]
  std::array<double, 3> tool_arm{};                  ///< the tool point in the arm frame [m]
};

/// One field of TaskMeasurement: its name (the Signals member it mirrors, whose unit, description
/// and labels it shares), the member, and how it is read from a robot's plant outputs and tool
/// point where no Signals record is at hand (the batched engine).
template <class Member, class Read>
struct TaskMeasurementField {
  std::string_view name;  ///< the Signals member of the same name and type
  Member member;          ///< the TaskMeasurement member
  Read read;              ///< (PlantOutputs<double>, tool point) -> the value
};

/// TaskMeasurement's schema, in member order.
[[nodiscard]] constexpr auto task_measurement_fields() noexcept {
  using M = TaskMeasurement;
  using O = robot::PlantOutputs<double>;
  using Tool = std::array<double, 3>;
  return std::tuple{
      TaskMeasurementField{"pose", &M::pose,
                           [](const O& o, const Tool&) {
                             return std::array<double, 4>{o.pose.x, o.pose.y, o.pose.theta, o.pose.heading};
                           }},
      TaskMeasurementField{"twist", &M::twist,
                           [](const O& o, const Tool&) {
                             return std::array<double, 2>{o.twist.v, o.twist.omega};
                           }},
      TaskMeasurementField{"wheel_speed", &M::wheel_speed,
                           [](const O& o, const Tool&) {
                             return std::array<double, 2>{o.wheel_speed_right, o.wheel_speed_left};
                           }},
      TaskMeasurementField{"joint_angle", &M::joint_angle, [](const O& o, const Tool&) { return o.joint_angle; }},
      TaskMeasurementField{"tool_arm", &M::tool_arm, [](const O&, const Tool& tool) { return tool; }},
  };
}

/// `m` read from plant outputs `o` and tool point `tool`, field by field of the schema.
inline void read_task_measurement(const robot::PlantOutputs<double>& o, const std::array<double, 3>& tool,
                                  TaskMeasurement& m) noexcept {
  std::apply([&](const auto&... f) { ((m.*f.member = f.read(o, tool)), ...); }, task_measurement_fields());
}

}  // namespace mobarm::host
