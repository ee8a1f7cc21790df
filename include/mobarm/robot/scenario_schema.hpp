// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Every scenario field, declared once: its dotted key, unit, description, source, type, valid range
// and how to read and write it.  The TOML loader (host/scenario_file.hpp), the `params` listings of
// the demo and of Python, and the Python bindings (dicts in both directions) all iterate over
// kScenarioFields and kScenarioLists; nothing else names a field.
//
// Ranges are checked when a value is set from a file, a --set or a dict (the error names the key);
// the structs' own validate() still runs at construction and adds the checks that join several
// fields (a four-bar that can close, ordered servo ranges, reachable targets).
// Firmware-safe: constexpr data and noexcept accessors, no allocation.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string_view>
#include <type_traits>

#include "mobarm/core/error.hpp"
#include "mobarm/robot/scenario.hpp"
#include "mobarm/robot/scenario_field.hpp"

namespace mobarm::robot {

namespace schema_detail {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

// Each factory turns an accessor (a captureless lambda returning a reference into the scenario)
// into the field's typed get/set; the lambda is default-constructed where it is called.
template <class Ref>
constexpr ScenarioField real(std::string_view key, std::string_view unit, std::string_view description,
                             std::string_view source, double min, double max, bool min_exclusive, Ref) {
  ScenarioField f{key, unit, description, source, FieldType::kReal, min, max, min_exclusive};
  f.get = [](const Scenario& s) noexcept {
    FieldValue v;
    v.numbers[0] = Ref{}(s);
    return v;
  };
  f.set = [](Scenario& s, const FieldValue& v) noexcept { Ref{}(s) = v.numbers[0]; };
  return f;
}
template <class Ref>
constexpr ScenarioField positive(std::string_view key, std::string_view unit, std::string_view description,
                                 std::string_view source, Ref ref) {
  return real(key, unit, description, source, 0.0, kInf, true, ref);
}
template <class Ref>
constexpr ScenarioField non_negative(std::string_view key, std::string_view unit, std::string_view description,
                                     std::string_view source, Ref ref) {
  return real(key, unit, description, source, 0.0, kInf, false, ref);
}
template <class Ref>
constexpr ScenarioField any(std::string_view key, std::string_view unit, std::string_view description,
                            std::string_view source, Ref ref) {
  return real(key, unit, description, source, -kInf, kInf, false, ref);
}
/// A count held in an int; [min, max] must fit it.
template <class Ref>
constexpr ScenarioField integer(std::string_view key, std::string_view unit, std::string_view description,
                                std::string_view source, double min, double max, Ref) {
  ScenarioField f{key, unit, description, source, FieldType::kInteger, min, max};
  f.get = [](const Scenario& s) noexcept {
    FieldValue v;
    v.numbers[0] = static_cast<double>(Ref{}(s));
    return v;
  };
  f.set = [](Scenario& s, const FieldValue& v) noexcept {
    Ref{}(s) = static_cast<std::remove_cvref_t<decltype(Ref{}(s))>>(v.numbers[0]);
  };
  return f;
}
/// NaN in the struct means "derived"; the field shows it as none.
template <class Ref>
constexpr ScenarioField optional_real(std::string_view key, std::string_view unit, std::string_view description,
                                      std::string_view source, double min, bool min_exclusive, Ref) {
  ScenarioField f{key, unit, description, source, FieldType::kOptionalReal, min, kInf, min_exclusive};
  f.get = [](const Scenario& s) noexcept {
    FieldValue v;
    v.numbers[0] = Ref{}(s);
    v.none = std::isnan(v.numbers[0]);
    return v;
  };
  f.set = [](Scenario& s, const FieldValue& v) noexcept {
    Ref{}(s) = v.none ? std::numeric_limits<double>::quiet_NaN() : v.numbers[0];
  };
  return f;
}
template <class Ref>
constexpr ScenarioField flag(std::string_view key, std::string_view description, std::string_view source, Ref) {
  ScenarioField f{key, "", description, source, FieldType::kBool};
  f.get = [](const Scenario& s) noexcept {
    FieldValue v;
    v.flag = Ref{}(s);
    return v;
  };
  f.set = [](Scenario& s, const FieldValue& v) noexcept { Ref{}(s) = v.flag; };
  return f;
}
template <class Ref>
constexpr ScenarioField choice(std::string_view key, std::string_view description, std::string_view source,
                               std::span<const std::string_view> choices, Ref) {
  ScenarioField f{key, "", description, source, FieldType::kChoice};
  f.choices = choices;
  f.get = [](const Scenario& s) noexcept {
    FieldValue v;
    v.choice = static_cast<std::size_t>(Ref{}(s));
    return v;
  };
  f.set = [](Scenario& s, const FieldValue& v) noexcept {
    using Enum = std::remove_cvref_t<decltype(Ref{}(s))>;
    Ref{}(s) = static_cast<Enum>(v.choice);
  };
  return f;
}
template <class Ref>
constexpr ScenarioField triple(std::string_view key, std::string_view unit, std::string_view description,
                               std::string_view source, Ref) {
  ScenarioField f{key, unit, description, source, FieldType::kTriple};
  f.get = [](const Scenario& s) noexcept {
    FieldValue v;
    v.numbers = Ref{}(s);
    return v;
  };
  f.set = [](Scenario& s, const FieldValue& v) noexcept { Ref{}(s) = v.numbers; };
  return f;
}
/// One member of an optional PI gain pair.  Setting one member of an unset pair starts from the
/// gains the tuning rule derives, so that the other member keeps its derived value; none sets
/// nothing (the full listing of a preset carries none for both).
template <bool kServo, double control::PiGains::*kMember>
constexpr ScenarioField gain(std::string_view key, std::string_view unit, std::string_view description,
                             std::string_view source) {
  ScenarioField f{key, unit, description, source, FieldType::kGain, 0.0, kInf, true};
  f.get = [](const Scenario& s) noexcept {
    const auto& g = kServo ? s.robot.servo_gains : s.robot.wheel_gains;
    FieldValue v;
    v.none = !g.has_value();
    if (g) v.numbers[0] = (*g).*kMember;
    return v;
  };
  f.set = [](Scenario& s, const FieldValue& v) noexcept {
    if (v.none) return;
    auto& g = kServo ? s.robot.servo_gains : s.robot.wheel_gains;
    if (!g) {
      auto derived = kServo ? s.robot.servo_pi_gains() : s.robot.wheel_pi_gains();
      g = derived ? derived.value() : control::PiGains{};
    }
    (*g).*kMember = v.numbers[0];
  };
  return f;
}

inline constexpr std::string_view kDiscretizations[] = {"zoh", "tustin"};
inline constexpr std::string_view kServoReadings[] = {"outer_loop", "unit_gain"};
inline constexpr std::string_view kBaseLaws[] = {"move_to_point", "polar_pose"};
inline constexpr std::string_view kAdvanceRules[] = {"settled", "fixed_dwell"};
inline constexpr std::string_view kWheelFeedbacks[] = {"exact", "encoder"};
inline constexpr std::string_view kEncoderChannels[] = {"single", "quadrature"};
inline constexpr std::string_view kSpeedEstimators[] = {"counts_per_sample", "edge_timing"};
inline constexpr std::string_view kPathFrames[] = {"arm", "world"};

}  // namespace schema_detail

/// Every scalar scenario field, declared once: what the TOML loader, the CLI, Python and the FMU read and
/// write.
inline constexpr auto kScenarioFields = [] {
  using namespace schema_detail;
  // clang-format off
  return std::array{
    positive("duration_s", "s", "simulated time", "scenario", [](auto& s) -> auto& { return s.duration_s; }),
    any("initial_heading_rad", "rad", "heading at the first waypoint", "model s8 (assumed 0)",
        [](auto& s) -> auto& { return s.initial_heading_rad; }),
    positive("dt", "s", "fixed step", "Table 1", [](auto& s) -> auto& { return s.robot.plant.dt; }),
    choice("discretization", "plants discretized by zoh (exact) or tustin", "model s4",
           kDiscretizations, [](auto& s) -> auto& { return s.robot.plant.discretization; }),
    [] {
      auto f = positive("voltage_limit_v", "V", "|u| limit of the wheel voltages; inf: none", "model Q3",
                        [](auto& s) -> auto& { return s.robot.voltage_limit_v; });
      f.infinity_allowed = true;
      return f;
    }(),
    real("wheel_reference_margin", "1", "wheel references <= margin K_s u_max", "model Q1", 1e-3, 1.0, false,
         [](auto& s) -> auto& { return s.robot.wheel_reference_margin; }),
    choice("servo_reading", "outer_loop (b): identified plant under an outer PI; unit_gain (a)", "model Q2",
           kServoReadings, [](auto& s) -> auto& { return s.robot.servo_reading; }),
    optional_real("servo_closed_loop_time_constant_s", "s", "SIMC tau_c; none: the servo dead time", "model Q2",
                  0.0, true, [](auto& s) -> auto& { return s.robot.servo_closed_loop_time_constant_s; }),
    gain<false, &control::PiGains::kc>("wheel_gains.kc", "V/(rad/s)", "wheel PI gain; none: modulus optimum", "model Q4"),
    gain<false, &control::PiGains::ti_s>("wheel_gains.ti_s", "s", "wheel PI integral time; none: modulus optimum", "model Q4"),
    gain<true, &control::PiGains::kc>("servo_gains.kc", "1/rad", "joint PI gain; none: SIMC", "model Q2"),
    gain<true, &control::PiGains::ti_s>("servo_gains.ti_s", "s", "joint PI integral time; none: SIMC", "model Q2"),
    any("gripper_home_rad", "rad", "gripper setpoint where a target sets none", "model Q6",
        [](auto& s) -> auto& { return s.robot.gripper_home_rad; }),
    triple("mount_m", "m", "arm-frame origin in the chassis frame", "model Q9", [](auto& s) -> auto& { return s.robot.mount_m; }),
    positive("drive.half_track_m", "m", "L, half the track", "Table 2 '2b = 0.48 m', model T3",
             [](auto& s) -> auto& { return s.robot.plant.drive.half_track_m; }),
    positive("drive.wheel_radius_right_m", "m", "R_R", "Table 2", [](auto& s) -> auto& { return s.robot.plant.drive.wheel_radius_right_m; }),
    positive("drive.wheel_radius_left_m", "m", "R_L", "Table 2", [](auto& s) -> auto& { return s.robot.plant.drive.wheel_radius_left_m; }),
    positive("wheel.b0", "rad/(V s^3)", "wheel plant numerator", "eq. 6", [](auto& s) -> auto& { return s.robot.plant.wheel.b0; }),
    positive("wheel.a1", "1/s", "wheel plant s^1 coefficient", "eq. 6", [](auto& s) -> auto& { return s.robot.plant.wheel.a1; }),
    positive("wheel.a0", "1/s^2", "wheel plant s^0 coefficient", "eq. 6", [](auto& s) -> auto& { return s.robot.plant.wheel.a0; }),
    non_negative("wheel.delay_s", "s", "wheel input dead time (whole ticks; an identified motor's)", "model s14 (paper: 0)",
                 [](auto& s) -> auto& { return s.robot.plant.wheel.delay_s; }),
    any("servo.gain", "rad/unit", "servo K (nonzero)", "eq. 16", [](auto& s) -> auto& { return s.robot.plant.servo.gain; }),
    positive("servo.time_constant_s", "s", "servo tau", "eq. 16", [](auto& s) -> auto& { return s.robot.plant.servo.time_constant_s; }),
    non_negative("servo.delay_s", "s", "servo dead time lambda (an integer number of steps)", "eq. 16, sign corrected (model T15)",
                 [](auto& s) -> auto& { return s.robot.plant.servo.delay_s; }),
    non_negative("arm.l0", "m", "arm origin to joint-1 axis", "Table 2", [](auto& s) -> auto& { return s.robot.arm.l0; }),
    positive("arm.l1", "m", "joint-1 axis to shoulder", "Table 2", [](auto& s) -> auto& { return s.robot.arm.l1; }),
    positive("arm.l2", "m", "link 2", "Table 2", [](auto& s) -> auto& { return s.robot.arm.l2; }),
    positive("arm.l3", "m", "link 3", "Table 2", [](auto& s) -> auto& { return s.robot.arm.l3; }),
    positive("arm.l3_inner", "m", "crank l3I", "Table 2", [](auto& s) -> auto& { return s.robot.arm.l3_inner; }),
    positive("arm.l3_outer", "m", "rear lever l3O", "Table 2", [](auto& s) -> auto& { return s.robot.arm.l3_outer; }),
    positive("arm.l4", "m", "rod l4", "Table 2", [](auto& s) -> auto& { return s.robot.arm.l4; }),
    non_negative("arm.d5", "m", "lateral tool offset", "Table 2", [](auto& s) -> auto& { return s.robot.arm.d5; }),
    any("arm.h1", "m", "shoulder height", "model s8 default 0, T11", [](auto& s) -> auto& { return s.robot.arm.h1; }),
    non_negative("arm.l5", "m", "wrist to tool", "model s8 default 0, T11", [](auto& s) -> auto& { return s.robot.arm.l5; }),
    triple("arm.servo_min", "rad", "servo lower limits theta1..3", "assumed 0", [](auto& s) -> auto& { return s.robot.arm.servo_min; }),
    triple("arm.servo_max", "rad", "servo upper limits theta1..3", "assumed pi", [](auto& s) -> auto& { return s.robot.arm.servo_max; }),
    triple("arm.home", "rad", "home (theta1, theta2, theta3_0)", "model Q6: 90 deg each", [](auto& s) -> auto& { return s.robot.arm.home; }),
    choice("base.law", "move_to_point (Corke) or polar_pose (Astolfi)", "model Q1", kBaseLaws,
           [](auto& s) -> auto& { return s.robot.base.law; }),
    positive("base.k_rho", "1/s", "move-to-point distance gain", "model Q1", [](auto& s) -> auto& { return s.robot.base.k_rho; }),
    positive("base.k_alpha", "1/s", "move-to-point heading gain", "model Q1", [](auto& s) -> auto& { return s.robot.base.k_alpha; }),
    positive("base.polar_k_rho", "1/s", "polar law k_rho", "model Q1", [](auto& s) -> auto& { return s.robot.base.polar_k_rho; }),
    any("base.polar_k_alpha", "1/s", "polar law k_alpha (> k_rho)", "model Q1", [](auto& s) -> auto& { return s.robot.base.polar_k_alpha; }),
    any("base.polar_k_beta", "1/s", "polar law k_beta (< 0)", "model Q1", [](auto& s) -> auto& { return s.robot.base.polar_k_beta; }),
    optional_real("base.final_heading_rad", "rad", "polar law goal heading; none: the last segment's", "model Q1",
                  -schema_detail::kInf, false, [](auto& s) -> auto& { return s.robot.base.final_heading_rad; }),
    positive("base.v_max", "m/s", "speed limit", "model Q1 (0.2); paper preset 0.4 for 95 s (s13)",
             [](auto& s) -> auto& { return s.robot.base.v_max; }),
    positive("base.omega_max", "rad/s", "yaw-rate limit", "model Q1", [](auto& s) -> auto& { return s.robot.base.omega_max; }),
    positive("base.accept_radius_m", "m", "intermediate waypoint accept radius", "model Q1",
             [](auto& s) -> auto& { return s.robot.base.accept_radius_m; }),
    positive("base.final_accept_radius_m", "m", "final waypoint accept radius", "model Q1",
             [](auto& s) -> auto& { return s.robot.base.final_accept_radius_m; }),
    positive("supervisor.wheel_still_rad_s", "rad/s", "epsilon_w of the switch", "model s7",
             [](auto& s) -> auto& { return s.robot.supervisor.wheel_still_rad_s; }),
    positive("supervisor.joint_tolerance_rad", "rad", "target reached within", "model Q6: 0.5 deg",
             [](auto& s) -> auto& { return s.robot.supervisor.joint_tolerance_rad; }),
    non_negative("supervisor.settle_time_s", "s", "held for", "model Q6: 0.1 s",
                 [](auto& s) -> auto& { return s.robot.supervisor.settle_time_s; }),
    choice("supervisor.advance", "settled or fixed_dwell", "model Q6", kAdvanceRules,
           [](auto& s) -> auto& { return s.robot.supervisor.advance; }),
    positive("supervisor.dwell_s", "s", "fixed-dwell time", "model Q6 alternative: 1 s",
             [](auto& s) -> auto& { return s.robot.supervisor.dwell_s; }),
    flag("supervisor.robust", "re-engage the base after a push at rest", "model s13",
         [](auto& s) -> auto& { return s.robot.supervisor.robust; }),
    positive("path.speed_m_s", "m/s", "tool speed limit along lines and arcs", "assumed (MeArm drawing speed)",
             [](auto& s) -> auto& { return s.robot.path.speed_m_s; }),
    positive("path.acceleration_m_s2", "m/s^2", "tool acceleration limit, along the path and centripetal on arcs",
             "assumed", [](auto& s) -> auto& { return s.robot.path.acceleration_m_s2; }),
    positive("path.jerk_m_s3", "m/s^3", "tool jerk limit along the path", "assumed",
             [](auto& s) -> auto& { return s.robot.path.jerk_m_s3; }),
    positive("path.joint_speed_rad_s", "rad/s", "every servo's speed limit along paths and moves",
             "SG90 datasheet: 0.1 s/60 deg at 4.8 V", [](auto& s) -> auto& { return s.robot.path.joint_speed_rad_s; }),
    positive("path.joint_acceleration_rad_s2", "rad/s^2", "servo acceleration limit of moves and grips", "assumed",
             [](auto& s) -> auto& { return s.robot.path.joint_acceleration_rad_s2; }),
    positive("path.joint_jerk_rad_s3", "rad/s^3", "servo jerk limit of moves and grips", "assumed",
             [](auto& s) -> auto& { return s.robot.path.joint_jerk_rad_s3; }),
    positive("path.gripper_speed_rad_s", "rad/s", "the gripper servo's speed limit",
             "SG90 datasheet: 0.1 s/60 deg at 4.8 V", [](auto& s) -> auto& { return s.robot.path.gripper_speed_rad_s; }),
    flag("path.preview", "lead the joint setpoints by the servo loop's dead time and velocity lag", "model s15",
         [](auto& s) -> auto& { return s.robot.path.preview; }),
    choice("path.frame", "the frame of arm_path's points: arm, or world (moved into the arm frame of the stand pose)",
           "model s15", kPathFrames, [](auto& s) -> auto& { return s.robot.path.frame; }),
    positive("gripper.finger_length_m", "m", "finger pivot to jaw face", "model Q12 (assumed)",
             [](auto& s) -> auto& { return s.robot.gripper.finger_length_m; }),
    non_negative("gripper.jaw_offset_m", "m", "a jaw face's distance from the claw's centre line, fingers straight",
                 "model Q12 (assumed)", [](auto& s) -> auto& { return s.robot.gripper.jaw_offset_m; }),
    any("gripper.parallel_angle_rad", "rad", "gripper servo angle with the fingers straight ahead", "model Q12 (assumed)",
        [](auto& s) -> auto& { return s.robot.gripper.parallel_angle_rad; }),
    any("gripper.servo_min_rad", "rad", "the gripper servo's range, low end", "SG90 datasheet: 180 deg",
        [](auto& s) -> auto& { return s.robot.gripper.servo_min_rad; }),
    any("gripper.servo_max_rad", "rad", "the gripper servo's range, high end", "SG90 datasheet: 180 deg",
        [](auto& s) -> auto& { return s.robot.gripper.servo_max_rad; }),
    choice("sensors.wheel_feedback", "what the wheel PI and the supervisor read: exact speed or the encoder estimate",
           "model s14", kWheelFeedbacks, [](auto& s) -> auto& { return s.robot.sensors.wheel_feedback; }),
    integer("sensors.encoder.slots", "1", "slots per revolution of the encoder disk", "paper s3: 20", 1,
            EncoderParameters::kMaxSlots, [](auto& s) -> auto& { return s.robot.sensors.encoder.slots; }),
    choice("sensors.encoder.channels", "single (direction from the voltage sign) or quadrature", "model s14",
           kEncoderChannels, [](auto& s) -> auto& { return s.robot.sensors.encoder.channels; }),
    integer("sensors.encoder.edges_per_slot", "1", "edges counted per slot (single: 1, 2; quadrature: 1, 2, 4)",
            "model s14", 1, 4, [](auto& s) -> auto& { return s.robot.sensors.encoder.edges_per_slot; }),
    choice("sensors.encoder.estimator", "speed from counts_per_sample or edge_timing", "model s14",
           kSpeedEstimators, [](auto& s) -> auto& { return s.robot.sensors.encoder.estimator; }),
    positive("sensors.encoder.sample_period_s", "s", "speed estimate period (whole ticks)", "model s14",
             [](auto& s) -> auto& { return s.robot.sensors.encoder.sample_period_s; }),
    positive("sensors.encoder.timer_resolution_s", "s", "edge-timing clock resolution", "model s14 (Uno micros(): 4 us)",
             [](auto& s) -> auto& { return s.robot.sensors.encoder.timer_resolution_s; }),
    positive("sensors.encoder.timeout_s", "s", "edge timing: no edge this long reads as zero speed", "model s14",
             [](auto& s) -> auto& { return s.robot.sensors.encoder.timeout_s; }),
  };
  // clang-format on
}();

/// The list fields: waypoints, arm targets, the arm path, pushes.
inline constexpr std::array<ScenarioList, 4> kScenarioLists{{
    {"waypoints", "m", "rows (x, y) in the world; the first is the start", "Table 3", 2, false, control::kMaxWaypoints,
     [](const Scenario& s) noexcept { return s.waypoints.size(); },
     [](const Scenario& s, std::size_t i, double* out) noexcept {
       out[0] = s.waypoints[i].x;
       out[1] = s.waypoints[i].y;
     },
     [](Scenario& s) noexcept { s.waypoints.clear(); },
     [](Scenario& s, const double* r) noexcept {
       s.waypoints.push_back({r[0], r[1]});
     }},
    {"arm_targets", "m, rad", "rows (x, y, z[, gripper]) in the arm frame; visited in order after the switch",
     "Table 3", 4, true, kMaxArmTargets, [](const Scenario& s) noexcept { return s.arm_targets.size(); },
     [](const Scenario& s, std::size_t i, double* out) noexcept {
       const auto& t = s.arm_targets[i];
       out[0] = t.x, out[1] = t.y, out[2] = t.z, out[3] = t.gripper_rad;
     },
     [](Scenario& s) noexcept { s.arm_targets.clear(); },
     [](Scenario& s, const double* r) noexcept {
       s.arm_targets.push_back({r[0], r[1], r[2], r[3]});
     }},
    {"arm_path", "m, s, rad",
     "rows (kind, numbers...) in path.frame: move, line, arc, arc_centre, via, dwell, grip, grip_width; after the "
     "targets",
     "model s15", kMaxListWidth, false, control::kMaxPathSegments,
     [](const Scenario& s) noexcept { return s.arm_path.size(); },
     [](const Scenario& s, std::size_t i, double* out) noexcept {
       const auto& seg = s.arm_path[i];
       const std::size_t n = control::kPathSegmentKinds[static_cast<std::size_t>(seg.kind)].values;
       out[0] = double(static_cast<std::size_t>(seg.kind));
       for (std::size_t j = 0; j < seg.values.size(); ++j)
         out[1 + j] = j < n ? seg.values[j] : std::numeric_limits<double>::quiet_NaN();
     },
     [](Scenario& s) noexcept { s.arm_path.clear(); },
     [](Scenario& s, const double* r) noexcept {
       control::PathSegment seg;
       seg.kind = static_cast<control::PathSegmentKind>(static_cast<std::uint8_t>(r[0]));
       const std::size_t n = control::kPathSegmentKinds[static_cast<std::size_t>(seg.kind)].values;
       for (std::size_t j = 0; j < n; ++j) seg.values[j] = r[1 + j];
       s.arm_path.push_back(seg);
     },
     control::kPathSegmentKinds},
    {"pushes", "s, m, m", "rows (time, dx, dy): the base displaced in the world frame", "model Q7", 3, false,
     kMaxPushes, [](const Scenario& s) noexcept { return s.pushes.size(); },
     [](const Scenario& s, std::size_t i, double* out) noexcept {
       out[0] = s.pushes[i].time_s, out[1] = s.pushes[i].dx_m, out[2] = s.pushes[i].dy_m;
     },
     [](Scenario& s) noexcept { s.pushes.clear(); },
     [](Scenario& s, const double* r) noexcept {
       s.pushes.push_back({r[0], r[1], r[2]});
     }},
}};

/// The field named `key`, or nullptr.
[[nodiscard]] constexpr const ScenarioField* find_field(std::string_view key) noexcept {
  for (const auto& f : kScenarioFields)
    if (f.key == key) return &f;
  return nullptr;
}
/// The list field `key` ("waypoints", "arm_targets", "arm_path", "pushes"), or nullptr.
[[nodiscard]] constexpr const ScenarioList* find_list(std::string_view key) noexcept {
  for (const auto& l : kScenarioLists)
    if (l.key == key) return &l;
  return nullptr;
}

/// Every field's range check (the first failure, naming the key).
[[nodiscard]] inline std::optional<Error> check_fields(const Scenario& s) noexcept {
  for (const auto& f : kScenarioFields)
    if (auto e = f.check(f.get(s))) return e;
  return std::nullopt;
}

}  // namespace mobarm::robot
