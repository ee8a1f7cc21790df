// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Every parameter of the composed robot, with the defaults of docs/model.md section 8 and the
// controller choices of section 10, and the gains the tuning rules derive from them.

#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <string_view>

#include "mobarm/control/arm_path.hpp"
#include "mobarm/control/base_controller.hpp"
#include "mobarm/control/pi_controller.hpp"
#include "mobarm/control/supervisor.hpp"
#include "mobarm/core/error.hpp"
#include "mobarm/core/fields.hpp"
#include "mobarm/kinematics/arm.hpp"
#include "mobarm/kinematics/gripper.hpp"
#include "mobarm/robot/encoder.hpp"
#include "mobarm/robot/robot_plant.hpp"

namespace mobarm::robot {

/// docs/model.md Q2: (b) the identified plant K/(1 + tau s) under an outer PI (default), or (a) the
/// servo's own closed loop, unit gain, commanded with the reference directly.
enum class ServoReading : std::uint8_t { kOuterLoop, kUnitGain };
/// The ServoReading values' names, in order.
inline constexpr std::array<std::string_view, 2> kServoReadingNames{"outer_loop", "unit_gain"};

/// One member of an optional PI gain pair (`wheel_gains.kc`, ...) as a field.  Setting one member
/// of an unset pair starts from the gains the tuning rule derives, so that the other member keeps
/// its derived value; none sets nothing (the full listing of a preset carries none for both).
template <bool kServo, double control::PiGains::*kMember>
struct GainAccess {
  /// The gain in `r`, none when the pair is unset.
  template <class Robot>
  static FieldValue get(const Robot& r) noexcept {
    const auto& g = kServo ? r.servo_gains : r.wheel_gains;
    FieldValue v;
    v.none = !g.has_value();
    if (g) v.numbers[0] = (*g).*kMember;
    return v;
  }
  /// Sets the gain in `r` (the pair derived first when unset); none sets nothing.
  template <class Robot>
  static void set(Robot& r, const FieldValue& v) noexcept {
    if (v.none) return;
    auto& g = kServo ? r.servo_gains : r.wheel_gains;
    if (!g) {
      auto derived = kServo ? r.servo_pi_gains() : r.wheel_pi_gains();
      g = derived ? derived.value() : control::PiGains{};
    }
    (*g).*kMember = v.numbers[0];
  }
};

/// Every parameter of the robot: plant, controllers, arm, mount, supervisor, sensors (the scenario's `robot`
/// part).
struct RobotParameters {
  RobotPlantParameters plant;  ///< dt, diff drive, wheel plant, servo plant
  /// |u| limit of the wheel voltages [V]; infinity: none (the paper preset).
  double voltage_limit_v = std::numeric_limits<double>::infinity();
  /// Wheel-speed PI; unset: modulus optimum from the wheel plant's two time constants (Q4).
  std::optional<control::PiGains> wheel_gains;
  /// how the servo output is read: through the outer joint loop (b) or at unit gain (a) (docs/model.md)
  ServoReading servo_reading = ServoReading::kOuterLoop;
  /// Joint-position PI; unset: SIMC for FOPDT with tau_c = servo_closed_loop_time_constant_s.
  std::optional<control::PiGains> servo_gains;
  /// SIMC's tau_c [s]; NaN: the servo's dead time (tight tuning, Q2).
  double servo_closed_loop_time_constant_s = std::numeric_limits<double>::quiet_NaN();
  /// Wheel references are scaled (curvature kept) to at most this fraction of K_s u_max (Q1).
  double wheel_reference_margin = 0.9;
  kinematics::ArmParameters arm;                   ///< the arm's lengths, limits and home pose
  std::array<double, 3> mount_m{0.0, 0.0, 0.0};    ///< arm-frame origin in the chassis frame [m] (Q9)
  double gripper_home_rad = std::numbers::pi / 2;  ///< gripper servo setpoint when a target sets none
  kinematics::GripperParameters gripper;           ///< the claw's geometry and its servo's range (Q12)
  control::BaseControllerParameters base;          ///< the base controller
  control::SupervisorParameters supervisor;        ///< the supervisor
  SensorParameters sensors;                        ///< the sensors
  control::PathParameters path;                    ///< the limits arm paths are time-scaled within

  /// Each field's key, unit, range and source (core/fields.hpp); the plant's fields are flattened
  /// into the robot's, the other structs keep their tables' names.
  template <class Visit>
  static constexpr void fields(Visit visit) noexcept {
    using namespace mobarm::fields;
    using control::PiGains;
    constexpr double kInf = std::numeric_limits<double>::infinity();
    visit(nested([](auto& r) -> auto& { return r.plant; }));
    visit(positive_or_inf(
        "voltage_limit_v", "V", "|u| limit of the wheel voltages; inf: none", "model Q3",
        [](auto& r) -> auto& { return r.voltage_limit_v; }));
    visit(real(
        "wheel_reference_margin", "1", "wheel references <= margin K_s u_max", "model Q1", 1e-3, 1.0, false,
        [](auto& r) -> auto& { return r.wheel_reference_margin; }));
    visit(choice(
        "servo_reading", "outer_loop (b): identified plant under an outer PI; unit_gain (a)", "model Q2",
        kServoReadingNames, [](auto& r) -> auto& { return r.servo_reading; }));
    visit(optional_real(
        "servo_closed_loop_time_constant_s", "s", "SIMC tau_c; none: the servo dead time", "model Q2", 0.0, true,
        [](auto& r) -> auto& { return r.servo_closed_loop_time_constant_s; }));
    using WheelKc = GainAccess<false, &PiGains::kc>;
    using WheelTi = GainAccess<false, &PiGains::ti_s>;
    using ServoKc = GainAccess<true, &PiGains::kc>;
    using ServoTi = GainAccess<true, &PiGains::ti_s>;
    visit(custom<WheelKc>({"wheel_gains.kc", "V/(rad/s)", "wheel PI gain; none: modulus optimum", "model Q4",
                           FieldType::kGain, 0.0, kInf, true}));
    visit(custom<WheelTi>({"wheel_gains.ti_s", "s", "wheel PI integral time; none: modulus optimum", "model Q4",
                           FieldType::kGain, 0.0, kInf, true}));
    visit(custom<ServoKc>(
        {"servo_gains.kc", "1/rad", "joint PI gain; none: SIMC", "model Q2", FieldType::kGain, 0.0, kInf, true}));
    visit(custom<ServoTi>({"servo_gains.ti_s", "s", "joint PI integral time; none: SIMC", "model Q2", FieldType::kGain,
                           0.0, kInf, true}));
    visit(any(
        "gripper_home_rad", "rad", "gripper setpoint where a target sets none", "model Q6",
        [](auto& r) -> auto& { return r.gripper_home_rad; }));
    visit(triple(
        "mount_m", "m", "arm-frame origin in the chassis frame", "model Q9",
        [](auto& r) -> auto& { return r.mount_m; }));
    visit(nested([](auto& r) -> auto& { return r.arm; }));
    visit(nested([](auto& r) -> auto& { return r.base; }));
    visit(nested([](auto& r) -> auto& { return r.supervisor; }));
    visit(nested([](auto& r) -> auto& { return r.path; }));
    visit(nested([](auto& r) -> auto& { return r.gripper; }));
    visit(nested([](auto& r) -> auto& { return r.sensors; }));
  }
  /// What ranges cannot say: under an outer loop the servo's gain must be positive.
  [[nodiscard]] std::optional<Error> check_relations() const noexcept {
    if (servo_reading == ServoReading::kOuterLoop && plant.servo.gain < 0)
      return Error{ErrorCode::kNotPositive, "servo.gain", plant.servo.gain};
    return std::nullopt;
  }
  /// The first invalid field, named by its scenario key, or nothing.
  [[nodiscard]] std::optional<Error> validate() const noexcept { return check_declared(*this); }

  /// The wheel-speed PI gains in force (Q4: Kc = T1 / (2 K_s Tsigma), Ti = T1).
  [[nodiscard]] Expected<control::PiGains> wheel_pi_gains() const noexcept {
    if (wheel_gains) return *wheel_gains;
    if (auto e = plant.wheel.validate()) return *e;
    if (!(plant.wheel.damping_ratio() >= 1.0))
      return Error{ErrorCode::kOutOfRange, "wheel (damping ratio, modulus optimum needs real poles)",
                   plant.wheel.damping_ratio(), 1.0, std::numeric_limits<double>::infinity()};
    auto gains = control::modulus_optimum(plant.wheel.static_gain(), plant.wheel.slow_time_constant(),
                                          plant.wheel.fast_time_constant());
    if (gains) return gains;
    // Every input of the rule is derived from the wheel's coefficients: name the one whose
    // magnitude is furthest from 1 (what drove the gain out of range).
    const auto& w = plant.wheel;
    const double b0 = std::abs(std::log(std::abs(w.b0))), a1 = std::abs(std::log(std::abs(w.a1))),
                 a0 = std::abs(std::log(std::abs(w.a0)));
    if (b0 >= a1 && b0 >= a0) return blamed_on(gains.error(), "wheel.b0", w.b0);
    return a1 >= a0 ? blamed_on(gains.error(), "wheel.a1", w.a1) : blamed_on(gains.error(), "wheel.a0", w.a0);
  }
  /// The time by which the joint loop's output trails a ramp in its reference, with the joint PI
  /// gains `g`: 1/K_v of the PI loop around K/(1 + tau s) e^{-theta s} (T_i / (K_c K)), or
  /// tau + theta for a servo commanded directly.  What an arm path's preview leads the setpoints by.
  [[nodiscard]] double servo_velocity_lag(const control::PiGains& g) const noexcept {
    if (servo_reading != ServoReading::kOuterLoop) return plant.servo.time_constant_s + plant.servo.delay_s;
    return g.ti_s / (g.kc * plant.servo.gain);
  }
  /// The joint PI gains in force (Q2: SIMC, tau_c = lambda: Kc = tau / (K 2 lambda), Ti = tau).
  [[nodiscard]] Expected<control::PiGains> servo_pi_gains() const noexcept {
    if (servo_gains) return *servo_gains;
    const bool derived = std::isnan(servo_closed_loop_time_constant_s);
    // tau_c = lambda by default: a delay-free servo then needs its closed-loop time constant given.
    if (derived && !(plant.servo.delay_s > 0.0))
      return Error{ErrorCode::kNotPositive,
                   "servo.delay_s (servo_closed_loop_time_constant_s follows it; set that "
                   "for a servo without delay)",
                   plant.servo.delay_s};
    const double tau_c = derived ? plant.servo.delay_s : servo_closed_loop_time_constant_s;
    auto gains =
        control::simc_first_order_dead_time(plant.servo.gain, plant.servo.time_constant_s, plant.servo.delay_s, tau_c);
    if (gains) return gains;
    // The rule's inputs by their scenario keys; an overflow of Kc = tau / (K (tau_c + lambda)) is
    // named by the input furthest from 1 in magnitude.
    Error e = gains.error();
    const std::string_view name = e.parameter;
    const char* tau_c_key = derived ? "servo.delay_s" : "servo_closed_loop_time_constant_s";
    if (name == "gain")
      e.parameter = "servo.gain";
    else if (name == "time_constant_s")
      e.parameter = "servo.time_constant_s";
    else if (name == "dead_time_s")
      e.parameter = "servo.delay_s";
    else if (name == "closed_loop_time_constant_s")
      e.parameter = tau_c_key;
    if (e.code != ErrorCode::kOverflow) return e;
    const double k = std::abs(std::log(std::abs(plant.servo.gain))),
                 tau = std::abs(std::log(plant.servo.time_constant_s)),
                 horizon = std::abs(std::log(tau_c + plant.servo.delay_s));
    if (k >= tau && k >= horizon) return blamed_on(e, "servo.gain", plant.servo.gain);
    if (tau >= horizon) return blamed_on(e, "servo.time_constant_s", plant.servo.time_constant_s);
    return blamed_on(e, tau_c_key, tau_c);
  }
  /// Largest wheel-speed reference [rad/s]: margin K_s u_max, or infinity without a voltage limit.
  [[nodiscard]] double wheel_speed_limit() const noexcept {
    return std::isinf(voltage_limit_v) ? std::numeric_limits<double>::infinity()
                                       : wheel_reference_margin * plant.wheel.static_gain() * voltage_limit_v;
  }
};

}  // namespace mobarm::robot
