// SPDX-License-Identifier: BSD-3-Clause
// N robots' inner loops and plants stepped together: the wheel-speed and joint-position PI laws of
// RobotController, one lane per robot, in front of a BatchedRobotPlant.  What a batch needs at the
// setpoints command level (wheel-speed and joint references in, plant inputs out) and at the
// plant-inputs level (passed through), with each scenario's pushes applied on their ticks as
// MobileManipulator applies them at every level.  The supervisor, the base law and the task
// level's IK stay per robot (MobileManipulator): they branch per robot and are not what costs
// time.  Each robot's wheel encoders (robot::Encoder, per robot: they count edges and branch)
// are updated after each step as MobileManipulator updates its own, for the robots whose wheel
// laws read their estimate (sensors.wheel_feedback = "encoder") or for every robot when the
// caller records them (configure()'s `every_encoder`).
//
// The PI law is control::pi_step, the one RobotController runs (clamp to the output limits,
// conditional integration, the subnormal flush), on vectors of robots, so the batch agrees with N
// MobileManipulators driven at the setpoints level (tests/robot/test_batched_loops.cpp).
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <limits>
#include <optional>
#include <span>

#include "mobarm/core/error.hpp"
#include "mobarm/core/lanes.hpp"
#include "mobarm/core/numeric.hpp"
#include "mobarm/robot/batched_plant.hpp"
#include "mobarm/robot/encoder.hpp"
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
    alignas(Plant::kLaneBytes) Lane wheel_reference_right = Lane::Zero();  ///< [rad/s]
    alignas(Plant::kLaneBytes) Lane wheel_reference_left = Lane::Zero();   ///< [rad/s]
    /// Servo angle references [rad].
    alignas(Plant::kLaneBytes) std::array<Lane, kServos> joint_reference{Lane::Zero(), Lane::Zero(), Lane::Zero(), Lane::Zero()};
  };

  /// Takes each robot's scenario (validated whole, as MobileManipulator::create does); the first
  /// error, with the robot in failed_robot().  `every_encoder`: every robot's encoders are
  /// updated each step (a caller that records them), not only those whose wheel laws read them.
  [[nodiscard]] std::optional<Error> configure(std::span<const Scenario, N> scenarios,
                                               bool every_encoder = false) noexcept {
    std::array<RobotPlantParameters, N> plants;
    for (int i = 0; i < N; ++i) {
      failed_robot_ = i;
      const Scenario& s = scenarios[i];
      if (auto e = s.validate()) return *e;
      auto encoder = Encoder<Scalar>::create(s.robot.sensors.encoder, s.robot.plant.dt);
      if (!encoder) return encoder.error();
      encoders_[i] = {encoder.value(), encoder.value()};
      const bool feedback = s.robot.sensors.wheel_feedback == WheelFeedback::kEncoder;
      encoder_feedback_[i] = feedback ? Scalar(1) : Scalar(0);
      encoded_[i] = feedback || every_encoder;
      auto pushes = PushSchedule<Scalar>::create(s.pushes, s.robot.plant.dt);
      if (!pushes) return pushes.error();
      pushes_[i] = pushes.value();
      // The laws RobotController runs, from the controller itself (one place that tunes them).
      auto controller = RobotController<Scalar>::create(s);
      if (!controller) return controller.error();
      wheel_law_.set(i, controller->wheel_controller(0).law());
      servo_law_.set(i, controller->joint_controller(0).law());
      outer_loop_[i] = s.robot.servo_reading == ServoReading::kOuterLoop ? Scalar(1) : Scalar(0);
      plants[i] = MobileManipulator<Scalar>::plant_parameters(s);
    }
    if (auto e = plant_.configure(plants)) {
      failed_robot_ = plant_.failed_robot();
      return e;
    }
    failed_robot_ = -1;
    any_encoded_ = std::any_of(encoded_.begin(), encoded_.end(), [](bool e) { return e; });
    for (int i = 0; i < N; ++i) reset(i, kinematics::Pose<Scalar>{}, {});
    return std::nullopt;
  }

  /// The robot whose scenario the last configure() refused (-1: none).
  [[nodiscard]] int failed_robot() const noexcept { return failed_robot_; }

  /// Robot `i` at rest at `pose` with its servos holding `joint_angles`, the joint integrators
  /// holding the steady commands (a bumpless start, as RobotController::reset), the wheel
  /// integrators at 0.
  /// Its pushes start over: robot i's tick `tick` is the next step (0: a fresh start; 1: as a
  /// MobileManipulator after reset() and one tick at rest, its pushes due at tick 0 applied now).
  /// Precondition: tick >= 0.
  void reset(int i, const kinematics::Pose<Scalar>& pose, const std::array<Scalar, kServos>& joint_angles,
             std::int64_t tick = 0) noexcept {
    plant_.reset(i, pose, joint_angles);
    for (auto& e : encoders_[i]) {
      e->reset();
      // The ticks taken as done were at rest: the encoders saw them (their edge timers ran).
      if (encoded_[i])
        for (std::int64_t t = 0; t < tick; ++t) e->update(Scalar(0), Scalar(0));
    }
    wheel_speed_estimate_[0][i] = encoders_[i][0]->speed();
    wheel_speed_estimate_[1][i] = encoders_[i][1]->speed();
    pushes_[i].reset();
    start_[i] = steps_ - tick;
    if (tick > 0) pushes_[i].apply_due(tick - 1, [this, i](Scalar dx, Scalar dy) { plant_.push(i, dx, dy); });
    schedule(i);
    wheel_integral_[0][i] = wheel_integral_[1][i] = 0;
    for (int j = 0; j < kServos; ++j) servo_integral_[j][i] = plant_.servo_command_for(i, joint_angles[j]);
    // Until a finite setpoint arrives: at rest, holding the servos where they are.
    accepted_.wheel_reference_right[i] = accepted_.wheel_reference_left[i] = 0;
    for (int j = 0; j < kServos; ++j) accepted_.joint_reference[j][i] = joint_angles[j];
  }

  /// One tick at the setpoints level: the PI laws on the references against the current
  /// measurements, then the plants.  Returns true when any robot raised a fault.
  /// A robot's wheel or joint references that are not all finite are not taken: its last finite
  /// ones hold and kFaultNonFiniteCommand is raised for it, as RobotController::step(m, c) does.
  bool step(const Setpoints& r) noexcept {
    apply_due_pushes();
    const Setpoints& taken = accept(r);
    lanes::dispatch(plant_.instruction_level(), [&]<int kBytes>() MOBARM_INLINE_LAMBDA {
      laws_from<lanes::batch_width<Scalar>(kBytes, N), 0>(taken);
    });
    return advance();
  }

  /// The references the last setpoints step used (after the non-finite hold).
  [[nodiscard]] const Setpoints& accepted_setpoints() const noexcept { return accepted_; }

  /// One tick at the plant-inputs level.
  bool step(const typename Plant::Inputs& in) noexcept {
    apply_due_pushes();
    inputs_ = in;
    return advance();
  }

  /// Applies the pushes due at the coming tick; step() calls it first, so a caller calls it only
  /// to read the pushed poses before the step (a scenario-level loop measures after the pushes, as
  /// MobileManipulator does).  Calling it again before the step applies nothing twice.
  void apply_due_pushes() noexcept {
    if (steps_ < next_due_) return;
    for (int i = 0; i < N; ++i) {
      if (due_[i] > steps_) continue;
      pushes_[i].apply_due(steps_ - start_[i], [this, i](Scalar dx, Scalar dy) { plant_.push(i, dx, dy); });
      schedule(i);
    }
  }

  /// The plants (outputs, faults, pushes, the instruction level).
  [[nodiscard]] Plant& plant() noexcept { return plant_; }
  /// The plants, read-only.
  [[nodiscard]] const Plant& plant() const noexcept { return plant_; }
  /// The plant inputs of the last step, as the plants applied them (a non-finite one held).
  [[nodiscard]] const typename Plant::Inputs& inputs() const noexcept { return plant_.applied_inputs(); }
  /// Robot `i`'s wheel encoder of `side` (0 right, 1 left): updated each step where it is
  /// encoded(i).
  [[nodiscard]] const Encoder<Scalar>& encoder(int i, int side) const noexcept { return *encoders_[i][side]; }
  /// Whether robot `i`'s encoders are updated each step.
  [[nodiscard]] bool encoded(int i) const noexcept { return encoded_[i]; }
  /// Whether robot `i`'s wheel laws read its encoders' estimates (sensors.wheel_feedback = "encoder").
  [[nodiscard]] bool encoder_feedback(int i) const noexcept { return encoder_feedback_[i] != Scalar(0); }

 private:
  /// Robots kFirst .. N - 1, W at a time, the remainder with narrower vectors.
  template <int W, int kFirst>
  [[gnu::always_inline]] void laws_from(const Setpoints& r) noexcept {
    constexpr int kCount = (N - kFirst) / W, kNext = kFirst + kCount * W;
    for (int i = kFirst; i < kNext; i += W) laws_chunk<W>(i, r);
    if constexpr (kNext < N) laws_from<W / 2, kNext>(r);
  }

  /// The six laws of robots i .. i + W - 1: control::pi_step, as RobotController runs it (the
  /// joints' bypassed where the servos are read at unit gain).
  template <int W>
  [[gnu::always_inline]] void laws_chunk(int i, const Setpoints& r) noexcept {
    using L = lanes::Lanes<Scalar, W>;
    using V = typename L::Vector;
    const auto& m = plant_.outputs();
    const auto wheel = wheel_law_.template load<V>(i);
    const auto pi = [&](const control::PiLaw<V>& law, Scalar* integral, const V& e) MOBARM_INLINE_LAMBDA {
      V state = L::load(integral);
      const V u = control::pi_step(law, state, e);
      L::store(integral, state);
      return u;
    };
    // The wheel speed a robot's laws read: its encoders' estimate under encoder feedback, else the plant's.
    const auto encoded = L::load(encoder_feedback_.data() + i) != Scalar(0);
    const V speed_right = L::select(encoded, L::load(wheel_speed_estimate_[0].data() + i), L::load(m.wheel_speed_right.data() + i));
    const V speed_left = L::select(encoded, L::load(wheel_speed_estimate_[1].data() + i), L::load(m.wheel_speed_left.data() + i));
    L::store(inputs_.voltage_right.data() + i,
             pi(wheel, wheel_integral_[0].data() + i, L::load(r.wheel_reference_right.data() + i) - speed_right));
    L::store(inputs_.voltage_left.data() + i,
             pi(wheel, wheel_integral_[1].data() + i, L::load(r.wheel_reference_left.data() + i) - speed_left));
    const auto servo = servo_law_.template load<V>(i);
    const auto outer = L::load(outer_loop_.data() + i) != Scalar(0);
    for (int j = 0; j < kServos; ++j) {
      const V reference = L::load(r.joint_reference[j].data() + i);
      const V law = pi(servo, servo_integral_[j].data() + i, reference - L::load(m.joint_angle[j].data() + i));
      L::store(inputs_.servo_command[j].data() + i, L::select(outer, law, reference));
    }
  }

  /// r's fields that are finite for a robot, the last accepted ones elsewhere (see step()).
  const Setpoints& accept(const Setpoints& r) noexcept {
    // The common case is one pass of (x - x) == 0 over each field: finite x only.
    using Mask = Eigen::Array<bool, N, 1>;
    const Mask wheels_finite = ((r.wheel_reference_right - r.wheel_reference_right) == Scalar(0)) &&
                               ((r.wheel_reference_left - r.wheel_reference_left) == Scalar(0));
    Mask joints_finite = (r.joint_reference[0] - r.joint_reference[0]) == Scalar(0);
    for (int j = 1; j < kServos; ++j)
      joints_finite = joints_finite && ((r.joint_reference[j] - r.joint_reference[j]) == Scalar(0));
    if (wheels_finite.all() && joints_finite.all()) {
      accepted_ = r;
      return accepted_;
    }
    for (int i = 0; i < N; ++i) {
      if (wheels_finite[i]) {
        accepted_.wheel_reference_right[i] = r.wheel_reference_right[i];
        accepted_.wheel_reference_left[i] = r.wheel_reference_left[i];
      }
      if (joints_finite[i])
        for (int j = 0; j < kServos; ++j) accepted_.joint_reference[j][i] = r.joint_reference[j][i];
      if (!wheels_finite[i] || !joints_finite[i]) plant_.raise(i, kFaultNonFiniteCommand);
    }
    return accepted_;
  }

  /// The plants' step, then the encoders from the new wheel angles and the voltages just applied
  /// (as MobileManipulator::step).
  bool advance() noexcept {
    ++steps_;
    const bool any = plant_.step(inputs_);
    if (any_encoded_) {
      const auto& after = plant_.outputs();
      const auto& applied = plant_.applied_inputs();
      for (int i = 0; i < N; ++i) {
        if (!encoded_[i]) continue;
        encoders_[i][0]->update(after.wheel_angle[0][i], applied.voltage_right[i]);
        encoders_[i][1]->update(after.wheel_angle[1][i], applied.voltage_left[i]);
        wheel_speed_estimate_[0][i] = encoders_[i][0]->speed();
        wheel_speed_estimate_[1][i] = encoders_[i][1]->speed();
      }
    }
    return any;
  }

  /// Robot i's next push as a step count of the batch (pushes are rare: one compare per step
  /// decides that none is due).
  void schedule(int i) noexcept {
    const std::int64_t next = pushes_[i].next_tick();
    due_[i] = next == std::numeric_limits<std::int64_t>::max() ? next : start_[i] + next;
    next_due_ = *std::min_element(due_.begin(), due_.end());
  }

  Plant plant_;
  std::array<PushSchedule<Scalar>, N> pushes_{};
  std::int64_t steps_ = 0;  // steps of the batch since configure()
  std::array<std::int64_t, N> start_{};  // steps_ at each robot's reset: its tick 0
  std::array<std::int64_t, N> due_{};
  std::int64_t next_due_ = std::numeric_limits<std::int64_t>::max();
  int failed_robot_ = -1;
  lanes::Columns<control::PiLaw, Scalar, N> wheel_law_, servo_law_;
  alignas(Plant::kLaneBytes) Lane outer_loop_ = Lane::Zero();
  alignas(Plant::kLaneBytes) Lane encoder_feedback_ = Lane::Zero();  // 1 where the wheel laws read the encoders
  alignas(Plant::kLaneBytes) std::array<Lane, 2> wheel_speed_estimate_{Lane::Zero(), Lane::Zero()};
  std::array<std::array<std::optional<Encoder<Scalar>>, 2>, N> encoders_{};
  std::array<bool, N> encoded_{};
  bool any_encoded_ = false;
  alignas(Plant::kLaneBytes) std::array<Lane, 2> wheel_integral_{Lane::Zero(), Lane::Zero()};
  alignas(Plant::kLaneBytes) std::array<Lane, kServos> servo_integral_{Lane::Zero(), Lane::Zero(), Lane::Zero(), Lane::Zero()};
  alignas(Plant::kLaneBytes) typename Plant::Inputs inputs_{};
  alignas(Plant::kLaneBytes) Setpoints accepted_{};
};

}  // namespace mobarm::robot
