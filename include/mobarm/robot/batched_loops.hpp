// SPDX-License-Identifier: BSD-3-Clause
// N robots' inner loops and plants stepped together: the wheel-speed and joint-position PI laws of
// RobotController, one lane per robot, in front of a BatchedRobotPlant.  What a batch needs at the
// setpoints command level (wheel-speed and joint references in, plant inputs out) and at the
// plant-inputs level (passed through), with each scenario's pushes applied on their ticks as
// MobileManipulator applies them at every level.  The supervisor, the base law and the task
// level's IK stay per robot (MobileManipulator): they branch per robot and are not what costs
// time.  A scenario whose wheel laws read the encoder estimate is refused (kNotBatched): the
// batch has no encoder model.
//
// The PI arithmetic is control::PiController's (clamp to the output limits, conditional
// integration, the subnormal flush), so the batch agrees with N MobileManipulators driven at the
// setpoints level (tests/robot/test_batched_loops.cpp).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <span>

#include "mobarm/core/error.hpp"
#include "mobarm/core/numeric.hpp"
#include "mobarm/robot/batched_plant.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/push_schedule.hpp"

namespace mobarm::robot {

/// N robots' inner PI loops and plants (see the file's header).
template <typename ScalarT, int N>
class BatchedRobot {
 public:
  /// Arithmetic type.
  using Scalar = ScalarT;
  /// The plants.
  using Plant = BatchedRobotPlant<Scalar, N>;
  /// One value per robot.
  using Lane = typename Plant::Lane;

  /// The setpoints level's references, one lane per robot.
  struct Setpoints {
    Lane wheel_reference_right = Lane::Zero();  ///< [rad/s]
    Lane wheel_reference_left = Lane::Zero();   ///< [rad/s]
    /// Servo angle references [rad].
    std::array<Lane, kServos> joint_reference{Lane::Zero(), Lane::Zero(), Lane::Zero(), Lane::Zero()};
  };

  /// Takes each robot's scenario (validated whole, as MobileManipulator::create does); the first
  /// error, with the robot in failed_robot().
  [[nodiscard]] std::optional<Error> configure(std::span<const Scenario, N> scenarios) noexcept {
    std::array<RobotPlantParameters, N> plants;
    for (int i = 0; i < N; ++i) {
      failed_robot_ = i;
      const Scenario& s = scenarios[i];
      if (auto e = s.validate()) return *e;
      if (s.robot.sensors.wheel_feedback != WheelFeedback::kExact)
        return Error{ErrorCode::kNotBatched, "sensors.wheel_feedback",
                     double(static_cast<int>(s.robot.sensors.wheel_feedback))};
      auto pushes = PushSchedule<Scalar>::create(s.pushes, s.robot.plant.dt);
      if (!pushes) return pushes.error();
      pushes_[i] = pushes.value();
      auto wheel = s.robot.wheel_pi_gains();
      if (!wheel) return wheel.error();
      auto servo = s.robot.servo_pi_gains();
      if (!servo) return servo.error();
      const double dt = s.robot.plant.dt;
      wheel_kc_[i] = Scalar(wheel.value().kc);
      wheel_gain_[i] = Scalar(wheel.value().kc * dt / wheel.value().ti_s);
      wheel_max_[i] = Scalar(s.robot.voltage_limit_v);
      servo_kc_[i] = Scalar(servo.value().kc);
      servo_gain_[i] = Scalar(servo.value().kc * dt / servo.value().ti_s);
      outer_loop_[i] = s.robot.servo_reading == ServoReading::kOuterLoop ? Scalar(1) : Scalar(0);
      plants[i] = MobileManipulator<Scalar>::plant_parameters(s);
    }
    if (auto e = plant_.configure(plants)) {
      failed_robot_ = plant_.failed_robot();
      return e;
    }
    failed_robot_ = -1;
    for (int i = 0; i < N; ++i) reset(i, kinematics::Pose<Scalar>{}, {});
    return std::nullopt;
  }

  /// The robot whose scenario the last configure() refused (-1: none).
  [[nodiscard]] int failed_robot() const noexcept { return failed_robot_; }

  /// Robot `i` at rest at `pose` with its servos holding `joint_angles`, the joint integrators
  /// holding the steady commands (a bumpless start, as RobotController::reset), the wheel
  /// integrators at 0.
  /// Its pushes start over: robot i's tick 0 is the next step.
  void reset(int i, const kinematics::Pose<Scalar>& pose, const std::array<Scalar, kServos>& joint_angles) noexcept {
    plant_.reset(i, pose, joint_angles);
    pushes_[i].reset();
    start_[i] = steps_;
    schedule(i);
    wheel_integral_[0][i] = wheel_integral_[1][i] = 0;
    for (int j = 0; j < kServos; ++j) servo_integral_[j][i] = plant_.servo_command_for(i, joint_angles[j]);
  }

  /// One tick at the setpoints level: the PI laws on the references against the current
  /// measurements, then the plants.  Returns true when any robot raised a fault.
  bool step(const Setpoints& r) noexcept {
    apply_due_pushes();
    const auto& m = plant_.outputs();
    constexpr Scalar kNone = std::numeric_limits<Scalar>::infinity();
    for (int i = 0; i < N; ++i) {
      inputs_.voltage_right[i] = pi(wheel_kc_[i], wheel_gain_[i], -wheel_max_[i], wheel_max_[i], wheel_integral_[0][i],
                                    r.wheel_reference_right[i] - m.wheel_speed_right[i]);
      inputs_.voltage_left[i] = pi(wheel_kc_[i], wheel_gain_[i], -wheel_max_[i], wheel_max_[i], wheel_integral_[1][i],
                                   r.wheel_reference_left[i] - m.wheel_speed_left[i]);
      for (int j = 0; j < kServos; ++j) {
        const Scalar law = pi(servo_kc_[i], servo_gain_[i], -kNone, kNone, servo_integral_[j][i],
                              r.joint_reference[j][i] - m.joint_angle[j][i]);
        inputs_.servo_command[j][i] = outer_loop_[i] != 0 ? law : r.joint_reference[j][i];
      }
    }
    return advance();
  }

  /// One tick at the plant-inputs level.
  bool step(const typename Plant::Inputs& in) noexcept {
    apply_due_pushes();
    inputs_ = in;
    return advance();
  }

  /// The plants (outputs, faults, pushes, the instruction level).
  [[nodiscard]] Plant& plant() noexcept { return plant_; }
  /// The plants, read-only.
  [[nodiscard]] const Plant& plant() const noexcept { return plant_; }
  /// The plant inputs of the last step.
  [[nodiscard]] const typename Plant::Inputs& inputs() const noexcept { return inputs_; }

 private:
  /// control::PiController::step on one lane.
  static Scalar pi(Scalar kc, Scalar gain, Scalar lo, Scalar hi, Scalar& integral, Scalar e) noexcept {
    const Scalar raw = kc * e + integral;
    const Scalar u = std::clamp(raw, lo, hi);
    if (!((raw > hi && e > 0) || (raw < lo && e < 0))) integral = flush_tiny(integral + gain * e);
    return u;
  }

  bool advance() noexcept {
    ++steps_;
    return plant_.step(inputs_);
  }

  /// Robot i's next push as a step count of the batch (pushes are rare: one compare per step
  /// decides that none is due).
  void schedule(int i) noexcept {
    const std::int64_t next = pushes_[i].next_tick();
    due_[i] = next == std::numeric_limits<std::int64_t>::max() ? next : start_[i] + next;
    next_due_ = *std::min_element(due_.begin(), due_.end());
  }

  void apply_due_pushes() noexcept {
    if (steps_ < next_due_) return;
    for (int i = 0; i < N; ++i) {
      if (due_[i] > steps_) continue;
      pushes_[i].apply_due(steps_ - start_[i], [this, i](Scalar dx, Scalar dy) { plant_.push(i, dx, dy); });
      schedule(i);
    }
  }

  Plant plant_;
  std::array<PushSchedule<Scalar>, N> pushes_{};
  std::int64_t steps_ = 0;  // steps of the batch since configure()
  std::array<std::int64_t, N> start_{};  // steps_ at each robot's reset: its tick 0
  std::array<std::int64_t, N> due_{};
  std::int64_t next_due_ = std::numeric_limits<std::int64_t>::max();
  int failed_robot_ = -1;
  Lane wheel_kc_ = Lane::Zero(), wheel_gain_ = Lane::Zero(), wheel_max_ = Lane::Zero();
  Lane servo_kc_ = Lane::Zero(), servo_gain_ = Lane::Zero(), outer_loop_ = Lane::Zero();
  std::array<Lane, 2> wheel_integral_{Lane::Zero(), Lane::Zero()};
  std::array<Lane, kServos> servo_integral_{Lane::Zero(), Lane::Zero(), Lane::Zero(), Lane::Zero()};
  typename Plant::Inputs inputs_{};
};

}  // namespace mobarm::robot
