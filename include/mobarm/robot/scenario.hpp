// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// A scenario is data: the robot's parameters, the waypoints (the first is the start), the arm
// targets (arm frame, visited in order after the switch), the arm path that follows them, the pushes and the duration.  The two
// presets of docs/model.md section 13 are `paper` and `battery`.

#include <array>
#include <cmath>
#include <optional>
#include <string_view>

#include "mobarm/control/arm_path.hpp"
#include "mobarm/control/base_controller.hpp"
#include "mobarm/core/counters.hpp"
#include "mobarm/core/error.hpp"
#include "mobarm/core/fields.hpp"
#include "mobarm/core/static_vector.hpp"
#include "mobarm/robot/parameters.hpp"

namespace mobarm::robot {

/// The most arm targets a scenario holds.
inline constexpr std::size_t kMaxArmTargets = 16;
/// "arm_targets[i]", a static string per index (Error::parameter keeps a pointer).
[[nodiscard]] constexpr const char* arm_target_name(std::size_t i) noexcept {
  constexpr std::array<const char*, kMaxArmTargets> kNames{
      "arm_targets[0]",  "arm_targets[1]",  "arm_targets[2]",  "arm_targets[3]", "arm_targets[4]",  "arm_targets[5]",
      "arm_targets[6]",  "arm_targets[7]",  "arm_targets[8]",  "arm_targets[9]", "arm_targets[10]", "arm_targets[11]",
      "arm_targets[12]", "arm_targets[13]", "arm_targets[14]", "arm_targets[15]"};
  return i < kNames.size() ? kNames[i] : "arm_targets";
}
/// The most pushes a scenario holds.
inline constexpr std::size_t kMaxPushes = 16;

/// A point for the tool, in the arm frame, with an optional gripper angle.
struct ArmTarget {
  double x = 0.0;                                                 ///< tool point in the arm frame [m]
  double y = 0.0;                                                 ///< [m]
  double z = 0.0;                                                 ///< [m]
  double gripper_rad = std::numeric_limits<double>::quiet_NaN();  ///< NaN: gripper_home_rad
};

/// A disturbance (docs/model.md Q7): at time_s the base is displaced by (dx, dy) in the world frame.
struct Push {
  double time_s = 0.0;  ///< when [s]
  double dx_m = 0.0;    ///< displacement along X_I [m]
  double dy_m = 0.0;    ///< displacement along Y_I [m]
};

/// A whole scenario: the robot's parameters, the waypoints, the arm targets, the pushes and the duration; a
/// plain value (no heap), as the TOML files and presets give it.
struct Scenario {
  const char* name = "custom";       ///< the name its results are filed under
  RobotParameters robot;             ///< every parameter of the robot
  control::WaypointList waypoints;   ///< the base path, waypoint 0 the start
  double initial_heading_rad = 0.0;  ///< the heading at the start [rad]
  /// tool points to reach in order once the base stands still
  StaticVector<ArmTarget, kMaxArmTargets> arm_targets;
  /// the path the tool follows after the arm targets (control/arm_path.hpp)
  control::PathSegments arm_path;
  StaticVector<Push, kMaxPushes> pushes;  ///< disturbances
  double duration_s = 0.0;                ///< simulated time of a run [s]

  /// Each scalar field's key, unit, range and source (core/fields.hpp); the robot's fields are
  /// flattened into the scenario's.  The lists are robot/scenario_schema.hpp's kScenarioLists.
  template <class Visit>
  static constexpr void fields(Visit visit) noexcept {
    using namespace mobarm::fields;
    visit(positive(
        "duration_s", "s", "simulated time", "scenario", [](auto& s) -> auto& { return s.duration_s; }));
    visit(any(
        "initial_heading_rad", "rad", "heading at the first waypoint", "model s8 (assumed 0)",
        [](auto& s) -> auto& { return s.initial_heading_rad; }));
    visit(nested([](auto& s) -> auto& { return s.robot; }));
  }
  /// Everything but the targets' reachability (MobileManipulator::create checks that with IK).
  [[nodiscard]] std::optional<Error> validate() const noexcept {
    MOBARM_COUNT(scenario_validations);
    return check_declared(*this);
  }
  /// The lists: sizes within capacity, every number finite, paths well formed.
  [[nodiscard]] std::optional<Error> check_relations() const noexcept {
    Checks checks;
    checks.merge(control::validate_waypoints(waypoints));
    if (arm_targets.overflowed())
      checks.fail(
          Error{ErrorCode::kExceedsCapacity, "arm_targets", double(kMaxArmTargets + 1), double(kMaxArmTargets)});
    if (pushes.overflowed())
      checks.fail(Error{ErrorCode::kExceedsCapacity, "pushes", double(kMaxPushes + 1), double(kMaxPushes)});
    for (const auto& t : arm_targets) {
      checks.finite("arm_targets[].x", t.x).finite("arm_targets[].y", t.y).finite("arm_targets[].z", t.z);
      if (!std::isnan(t.gripper_rad)) checks.finite("arm_targets[].gripper_rad", t.gripper_rad);
    }
    checks.merge(control::validate_path(arm_path));
    for (const auto& p : pushes)
      checks.non_negative("pushes[].time_s", p.time_s).finite("pushes[].dx_m", p.dx_m).finite("pushes[].dy_m", p.dy_m);
    return checks.result();
  }
};

/// Table 2 and Table 3 as printed (docs/model.md section 13 `paper`): DEFAULT arm set, servo reading
/// (b), no voltage limit, v_max chosen so that the base comes to rest at 95 s +- 5 s, pushes of
/// +1 m along X_I at 10 s and 100 s.
[[nodiscard]] inline Scenario paper_scenario() noexcept {
  Scenario s;
  s.name = "paper";
  s.robot.base.v_max = 0.4;
  s.waypoints = {{0, 0}, {2, 3}, {10, 3}, {12, 2}, {10, 1}, {2, 1}, {0, 2}};
  s.arm_targets = {{0.100, 0.050, 0.100}, {0.080, 0.070, 0.020}, {0.020, 0.100, 0.050}};
  s.pushes = {{10.0, 1.0, 0.0}, {100.0, 1.0, 0.0}};
  s.duration_s = 120.0;
  return s;
}

/// `battery`: the paper scenario with |u| <= 8.4 V, anti-windup, wheel references scaled to
/// 0.9 K_s u_max, and the Q1 default v_max = 0.2 m/s.  It arrives later than the paper's 95 s.
[[nodiscard]] inline Scenario battery_scenario() noexcept {
  Scenario s = paper_scenario();
  s.name = "battery";
  s.robot.voltage_limit_v = 8.4;
  s.robot.base.v_max = 0.2;
  s.duration_s = 200.0;
  return s;
}

/// The presets' names.
inline constexpr std::array<std::string_view, 2> kScenarioNames{"paper", "battery"};

/// The preset named `name` ("paper", "battery"), or nothing.
[[nodiscard]] inline std::optional<Scenario> scenario_by_name(std::string_view name) noexcept {
  if (name == "paper") return paper_scenario();
  if (name == "battery") return battery_scenario();
  return std::nullopt;
}

}  // namespace mobarm::robot
