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
#include "mobarm/kinematics/arm.hpp"
#include "mobarm/kinematics/gripper.hpp"
#include "mobarm/robot/encoder.hpp"
#include "mobarm/robot/robot_plant.hpp"

namespace mobarm::robot {

/// docs/model.md Q2: (b) the identified plant K/(1 + tau s) under an outer PI (default), or (a) the
/// servo's own closed loop, unit gain, commanded with the reference directly.
enum class ServoReading : std::uint8_t { kOuterLoop, kUnitGain };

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

  /// The first invalid field, named as its scenario key, or nothing.
  [[nodiscard]] std::optional<Error> validate() const noexcept {
    Checks checks;
    checks.merge(plant.validate()).merge(arm.validate()).merge(base.validate()).merge(supervisor.validate());
    checks.merge(sensors.validate()).merge(path.validate()).merge(gripper.validate());
    if (!std::isinf(voltage_limit_v) || voltage_limit_v < 0) checks.positive("voltage_limit_v", voltage_limit_v);
    if (wheel_gains) checks.positive("wheel_gains.kc", wheel_gains->kc).positive("wheel_gains.ti_s", wheel_gains->ti_s);
    if (servo_gains) checks.positive("servo_gains.kc", servo_gains->kc).positive("servo_gains.ti_s", servo_gains->ti_s);
    if (!std::isnan(servo_closed_loop_time_constant_s))
      checks.positive("servo_closed_loop_time_constant_s", servo_closed_loop_time_constant_s);
    checks.in_range("wheel_reference_margin", wheel_reference_margin, 1e-3, 1.0);
    checks.finite("mount_m", mount_m[0]).finite("mount_m", mount_m[1]).finite("mount_m", mount_m[2]);
    checks.finite("gripper_home_rad", gripper_home_rad);
    if (!checks.failed() && servo_reading == ServoReading::kOuterLoop && plant.servo.gain < 0)
      checks.fail(Error{ErrorCode::kNotPositive, "servo.gain", plant.servo.gain});
    return checks.result();
  }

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
