// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Folds the per-tick records of a run into the figures the paper reports: when the base stopped
// and the arm started, when each waypoint was reached, how close the tool came to each target and
// when, peak wheel voltages, and where the base ended up after the pushes.  No allocation; feed it
// as the sink of MobileManipulator::run (or from a loop over step()).

#include <array>
#include <cmath>
#include <cstddef>
#include <limits>

#include "mobarm/control/base_controller.hpp"
#include "mobarm/core/numeric.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/scenario.hpp"

namespace mobarm::host {

using robot::ArmTarget;
using robot::kMaxArmTargets;
using robot::Scenario;
using robot::Signals;


/// The figures the paper reports, folded from a run's records (see the file's header); use it as the sink of
/// MobileManipulator::run.
struct RunSummary {
  /// the value of a time that never happened (NaN)
  static constexpr double kNever = std::numeric_limits<double>::quiet_NaN();

  double duration_s = 0.0;  ///< simulated time of the last record [s]
  double braking_time_s = kNever;  ///< last waypoint first accepted
  double switch_time_s = kNever;   ///< base -> arm latch (the base "comes to rest")
  double done_time_s = kNever;     ///< every target reached
  std::array<double, control::kMaxWaypoints> waypoint_time_s{};  ///< first time steered past / reached
  std::size_t waypoint_count = 0;  ///< waypoints in the scenario (entries of waypoint_time_s in use)
  std::array<double, kMaxArmTargets> target_error_m{};     ///< closest tool approach while active
  std::array<double, kMaxArmTargets> target_reached_s{};   ///< time of the closest approach
  /// arm targets in the scenario (entries of target_error_m and target_reached_s in use)
  std::size_t target_count = 0;
  std::array<double, 2> peak_voltage_v{};   ///< |u| right, left
  /// The base position at the last record [m].
  double final_x = 0.0, final_y = 0.0;      ///< [m]
  double final_distance_to_goal_m = 0.0;  ///< distance from the last waypoint at the last record [m]
  control::Mode final_mode = control::Mode::kDriving;  ///< the supervisor's mode at the last record
  std::uint32_t faults = 0;  ///< the union of every record's fault bits (FAULT_*)
  std::size_t recovering_ticks = 0;         ///< ticks spent re-engaging the base (robust mode)

  /// Prepares the summary of a run of `s`, which must outlive it.
  explicit RunSummary(const Scenario& s) noexcept
      : waypoint_count(s.waypoints.size()), target_count(s.arm_targets.size()), scenario_(&s) {
    waypoint_time_s.fill(kNever);
    target_error_m.fill(std::numeric_limits<double>::infinity());
    target_reached_s.fill(kNever);
    if (waypoint_count > 0) waypoint_time_s[0] = 0.0;
  }

  template <typename Scalar>
  /// Folds one record in.
  void operator()(const Signals<Scalar>& r) noexcept {
    duration_s = r.time;
    const double x = static_cast<double>(r.pose[0]), y = static_cast<double>(r.pose[1]);
    for (int side = 0; side < 2; ++side)
      peak_voltage_v[side] = std::max(peak_voltage_v[side], std::abs(static_cast<double>(r.wheel_voltage[side])));
    for (std::size_t i = 1; i < r.waypoint && i < waypoint_count; ++i)
      if (std::isnan(waypoint_time_s[i])) waypoint_time_s[i] = r.time;
    if (r.mode == control::Mode::kBraking && std::isnan(braking_time_s)) {
      braking_time_s = r.time;
      waypoint_time_s[waypoint_count - 1] = r.time;
    }
    if (r.mode == control::Mode::kArm && std::isnan(switch_time_s)) switch_time_s = r.time;
    if (r.mode == control::Mode::kDone && std::isnan(done_time_s)) done_time_s = r.time;
    if (r.mode == control::Mode::kRecovering) ++recovering_ticks;
    if (r.mode == control::Mode::kArm && r.target < target_count) {
      const ArmTarget& t = scenario_->arm_targets[r.target];
      const double d = norm_of(static_cast<double>(r.tool_arm[0]) - t.x, static_cast<double>(r.tool_arm[1]) - t.y,
                                  static_cast<double>(r.tool_arm[2]) - t.z);
      if (d < target_error_m[r.target]) {
        target_error_m[r.target] = d;
        target_reached_s[r.target] = r.time;
      }
    }
    final_x = x;
    final_y = y;
    const auto& goal = scenario_->waypoints.back();
    final_distance_to_goal_m = norm_of(x - goal.x, y - goal.y);
    final_mode = r.mode;
    faults = r.faults;
  }

 private:
  const Scenario* scenario_;
};

}  // namespace mobarm::host
