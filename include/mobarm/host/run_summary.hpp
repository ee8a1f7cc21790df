// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Folds the per-tick records of a run into the figures the paper reports: when the base stopped
// and the arm started, when each waypoint was reached, how close the tool came to each target and
// when, peak wheel voltages, and where the base ended up after the pushes.  No allocation; feed it
// as the sink of MobileManipulator::run (or from a loop over step()).
//
// Its schema, summary_fields(), declares every figure once (name, unit, description, how many
// entries); the Python dict, the sweep store's columns, the stubs' field list, the text the demo
// and `mobarm run` print (format_summary) and the docs' table are derived from it.  A new figure is
// a member, its fold in operator() and one line in summary_fields().

#include <array>
#include <cinttypes>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <string>
#include <string_view>
#include <tuple>
#include <type_traits>

#include "mobarm/control/base_controller.hpp"
#include "mobarm/core/lanes.hpp"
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

  double duration_s = 0.0;                                       ///< simulated time of the last record [s]
  double braking_time_s = kNever;                                ///< last waypoint first accepted
  double switch_time_s = kNever;                                 ///< base -> arm latch (the base "comes to rest")
  double done_time_s = kNever;                                   ///< every target reached
  std::array<double, control::kMaxWaypoints> waypoint_time_s{};  ///< first time steered past / reached
  std::size_t waypoint_count = 0;  ///< waypoints in the scenario (entries of waypoint_time_s in use)
  std::array<double, kMaxArmTargets> target_error_m{};    ///< closest tool approach while active
  std::array<double, kMaxArmTargets> target_reached_s{};  ///< time of the closest approach
  /// arm targets in the scenario (entries of target_error_m and target_reached_s in use)
  std::size_t target_count = 0;
  std::array<double, 2> peak_voltage_v{};              ///< |u| right, left
  std::array<double, 2> peak_wheel_speed_rad_s{};      ///< |omega| right, left (against the wheel-speed limit)
  std::array<double, 2> final_position_m{};            ///< the base position x, y at the last record [m]
  double final_distance_to_goal_m = 0.0;               ///< distance from the last waypoint at the last record [m]
  control::Mode final_mode = control::Mode::kDriving;  ///< the supervisor's mode at the last record
  std::uint32_t faults = 0;                            ///< the union of every record's fault bits (FAULT_*)
  std::size_t recovering_ticks = 0;                    ///< ticks spent re-engaging the base (robust mode)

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
    for (int side = 0; side < 2; ++side) {
      fold_peak(peak_voltage_v[side], static_cast<double>(r.wheel_voltage[side]));
      fold_peak(peak_wheel_speed_rad_s[side], static_cast<double>(r.wheel_speed[side]));
    }
    fold_discrete(r.time, r.mode, r.waypoint);
    if (r.mode == control::Mode::kRecovering) ++recovering_ticks;
    if (const ArmTarget* t = active_target(r.mode, r.target)) {
      const double d =
          lanes::norm_of(static_cast<double>(r.tool_arm[0]) - t->x, static_cast<double>(r.tool_arm[1]) - t->y,
                         static_cast<double>(r.tool_arm[2]) - t->z);
      fold_closest(target_error_m[r.target], target_reached_s[r.target], d, r.time, true);
    }
    fold_final(r);
  }

  // The fold's laws, at any width: the batched engine folds its robots' records in vector lanes
  // with the same ones (host/batched_run_summary.hpp).

  /// A peak magnitude: |value| where it exceeds `peak` (std::max: a NaN value leaves it).
  template <typename V>
  [[gnu::always_inline]] static void fold_peak(V& peak, const V& value) noexcept {
    peak = lanes::max<V>(peak, lanes::abs(value));
  }
  /// The closest approach to a target: `distance` at `time` where `active` and closer than `best`
  /// (the first of equal approaches kept).
  template <typename V, typename M>
  [[gnu::always_inline]] static void fold_closest(V& best, V& best_time, const V& distance, const V& time,
                                                  const M& active) noexcept {
    const auto closer = lanes::both(active, distance < best);
    best = lanes::select<V>(closer, distance, best);
    best_time = lanes::select<V>(closer, time, best_time);
  }

  /// The arm target whose closest approach a record in `mode` with target index `target` folds,
  /// or none.
  [[nodiscard]] const ArmTarget* active_target(control::Mode mode, std::size_t target) const noexcept {
    return mode == control::Mode::kArm && target < target_count ? &scenario_->arm_targets[target] : nullptr;
  }

  /// The discrete part of the fold, for a record at `time` whose mode or waypoint may differ from
  /// the last record's: the waypoints passed and the modes' first times.  Both change only where
  /// the supervisor runs, so the batched engine calls this only on its robots' updated ticks.
  void fold_discrete(double time, control::Mode mode, std::size_t waypoint) noexcept {
    // The waypoint index only grows: each waypoint is passed once.
    for (; next_waypoint_ < waypoint && next_waypoint_ < waypoint_count; ++next_waypoint_)
      if (std::isnan(waypoint_time_s[next_waypoint_])) waypoint_time_s[next_waypoint_] = time;
    // A mode's first time can only be a record whose mode differs from the one before (the
    // first record's "before" is driving, which has no time of its own): one test on most ticks.
    if (mode != final_mode) [[unlikely]] {
      if (mode == control::Mode::kBraking && std::isnan(braking_time_s)) {
        braking_time_s = time;
        waypoint_time_s[waypoint_count - 1] = time;
      }
      if (mode == control::Mode::kArm && std::isnan(switch_time_s)) switch_time_s = time;
      if (mode == control::Mode::kDone && std::isnan(done_time_s)) done_time_s = time;
    }
    final_mode = mode;
  }

  /// What the last record decides: the time, the base's final position and distance from the
  /// last waypoint, the mode and the faults.
  template <typename Scalar>
  void fold_final(const Signals<Scalar>& r) noexcept {
    duration_s = r.time;
    const double x = static_cast<double>(r.pose[0]), y = static_cast<double>(r.pose[1]);
    final_position_m = {x, y};
    const auto& goal = scenario_->waypoints.back();
    final_distance_to_goal_m = norm_of(x - goal.x, y - goal.y);
    final_mode = r.mode;
    faults = r.faults;
  }

 private:
  const Scenario* scenario_;
  std::size_t next_waypoint_ = 1;  // the first waypoint not yet passed
};

/// How many entries a figure of the summary has: its array's size, or one per element of a
/// scenario list (the entries in use).
enum class SummaryLength : std::uint8_t {
  kFixed,      ///< a number, or every entry of its array
  kWaypoints,  ///< one per waypoint (waypoint_count)
  kTargets,    ///< one per arm target (target_count)
};

/// The scenario list a SummaryLength counts ("" for kFixed), in the order of SummaryLength.
inline constexpr std::array<std::string_view, 3> kSummaryLengthLists{"", "waypoints", "arm_targets"};

/// One figure of the summary: a member of RunSummary and how it is named and described everywhere else.
template <class Member>
struct SummaryField {
  std::string_view name;         ///< the member's name, the Python key, the sweep store's column
  std::string_view unit;         ///< "" for a mode, fault bits or a count
  std::string_view description;  ///< what it means, as the summary text prints it
  SummaryLength length;          ///< how many entries
  Member member;                 ///< the member of RunSummary it reads
};

/// Every figure, declared once, in the order they are printed and stored.
[[nodiscard]] constexpr auto summary_fields() noexcept {
  using R = RunSummary;
  using L = SummaryLength;
  return std::tuple{
      SummaryField{"duration_s", "s", "simulated time of the last record", L::kFixed, &R::duration_s},
      SummaryField{"braking_time_s", "s", "last waypoint accepted (braking)", L::kFixed, &R::braking_time_s},
      SummaryField{"switch_time_s", "s", "base at rest, arm switched on", L::kFixed, &R::switch_time_s},
      SummaryField{"done_time_s", "s", "every arm target reached", L::kFixed, &R::done_time_s},
      SummaryField{"waypoint_time_s", "s", "each waypoint first steered past or reached", L::kWaypoints,
                   &R::waypoint_time_s},
      SummaryField{"target_error_m", "m", "closest approach of the tool to each arm target", L::kTargets,
                   &R::target_error_m},
      SummaryField{"target_reached_s", "s", "time of each closest approach", L::kTargets, &R::target_reached_s},
      SummaryField{"peak_voltage_v", "V", "peak wheel voltage right, left", L::kFixed, &R::peak_voltage_v},
      SummaryField{"peak_wheel_speed_rad_s", "rad/s", "peak wheel speed right, left", L::kFixed,
                   &R::peak_wheel_speed_rad_s},
      SummaryField{"final_position_m", "m", "final base position x, y", L::kFixed, &R::final_position_m},
      SummaryField{"final_distance_to_goal_m", "m", "final distance from the last waypoint", L::kFixed,
                   &R::final_distance_to_goal_m},
      SummaryField{"final_mode", "", "final supervisor mode", L::kFixed, &R::final_mode},
      SummaryField{"faults", "", "fault bits raised (FAULT_*)", L::kFixed, &R::faults},
      SummaryField{"recovering_ticks", "", "ticks spent re-engaging the base (robust supervisor)", L::kFixed,
                   &R::recovering_ticks},
  };
}

/// Calls `f(field)` for every figure, in schema order.
template <class F>
constexpr void for_each_summary_field(F&& f) {
  std::apply([&](const auto&... field) { (f(field), ...); }, summary_fields());
}

/// The entries of `field` in use in `r`: 1 for a number, the array's size or the list's count.
template <class Field>
[[nodiscard]] std::size_t summary_entries(const Field& field, const RunSummary& r) noexcept {
  using Value = std::remove_cvref_t<decltype(r.*(field.member))>;
  if constexpr (std::is_arithmetic_v<Value> || std::is_enum_v<Value>) {
    return 1;
  } else {
    switch (field.length) {
      case SummaryLength::kWaypoints: return r.waypoint_count;
      case SummaryLength::kTargets: return r.target_count;
      case SummaryLength::kFixed: break;
    }
    return std::tuple_size_v<Value>;
  }
}

/// The run's summary as text, one line per figure of summary_fields() after a line naming the
/// scenario: what `mobarm run` and the C++ demo print.
[[nodiscard]] inline std::string format_summary(const Scenario& s, const RunSummary& r) {
  char limit[64] = "none";
  if (!std::isinf(s.robot.voltage_limit_v)) std::snprintf(limit, sizeof limit, "%g V", s.robot.voltage_limit_v);
  char line[512];
  std::snprintf(
      line, sizeof line, "scenario '%s': %.1f s at dt = %g s, voltage limit %s, v_max %g m/s, supervisor %s\n", s.name,
      s.duration_s, s.robot.plant.dt, limit, s.robot.base.v_max, s.robot.supervisor.robust ? "robust" : "paper");
  std::string out = line;
  for_each_summary_field([&](const auto& field) {
    const auto& value = r.*(field.member);
    using Value = std::remove_cvref_t<decltype(value)>;
    std::string values;
    const auto number = [&](auto v) {
      char text[64];
      using T = std::remove_cvref_t<decltype(v)>;
      if constexpr (std::is_enum_v<T>) {
        std::snprintf(text, sizeof text, "%s", control::mode_name(v));
      } else if constexpr (std::is_same_v<T, std::uint32_t>) {
        std::snprintf(text, sizeof text, "0x%" PRIx32, v);
      } else if constexpr (std::is_integral_v<T>) {
        std::snprintf(text, sizeof text, "%llu", static_cast<unsigned long long>(v));
      } else {
        std::snprintf(text, sizeof text, "%.6g", v);
      }
      if (!values.empty()) values += ", ";
      values += text;
    };
    if constexpr (std::is_arithmetic_v<Value> || std::is_enum_v<Value>) {
      number(value);
    } else {
      for (std::size_t i = 0; i < summary_entries(field, r); ++i) number(value[i]);
      if (values.empty()) values = "none";
    }
    out.append("  ").append(field.description).append(": ").append(values);
    if (!field.unit.empty()) out.append(" ").append(field.unit);
    out += '\n';
  });
  return out;
}

}  // namespace mobarm::host
