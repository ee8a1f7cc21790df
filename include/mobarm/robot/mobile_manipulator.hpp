// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The composed closed loop of the paper's Fig. 12, stepped at a fixed dt (docs/model.md, one tick):
// a plant and a RobotController, composed, plus the pushes, the wheel encoders and the tool point.
//
//   pushes due -> measure (wheel speeds, or the encoders' estimates under encoder feedback; servo
//   angles, pose) -> controller (base law, supervisor, setpoints, wheel and joint PI) -> plant
//   inputs -> plant -> encoders (the new wheel angles, the voltages just applied);  measured servo
//   angles -> (12F) + (7)-(9) -> tool point.
//
// step() is noexcept, allocates nothing, and returns the tick's Signals (robot/signals.hpp).
// Everything that can be wrong with a scenario is rejected by create(): bad parameters, every arm
// target checked with IK, push times and durations that do not fit a tick count.
//
// `ServoT` selects the servo realisation at compile time (no virtual call per step):
// ServoPlant<Scalar> (exact delay line, default) or ServoPlantPade<Scalar, N>.  `PlantT` is any
// type that models RobotPlantModel (the verification substitutes a SUNDIALS-integrated plant).

#include <algorithm>
#include <array>
#include <cmath>
#include <concepts>
#include <cstdint>
#include <limits>
#include <optional>
#include <utility>

#include "mobarm/core/error.hpp"
#include "mobarm/core/ticks.hpp"
#include "mobarm/kinematics/arm.hpp"
#include "mobarm/kinematics/diff_drive.hpp"
#include "mobarm/robot/command.hpp"
#include "mobarm/robot/encoder.hpp"
#include "mobarm/robot/parameters.hpp"
#include "mobarm/robot/push_schedule.hpp"
#include "mobarm/robot/robot_controller.hpp"
#include "mobarm/robot/robot_plant.hpp"
#include "mobarm/robot/scenario.hpp"
#include "mobarm/robot/signals.hpp"
#include "mobarm/robot/tool_point.hpp"

namespace mobarm::robot {

/// What the loop needs of a plant: measurements, a noexcept step returning fault bits, a reset to
/// rest, a push, and the steady servo command for an angle.
// clang-format off
template <class P>
concept RobotPlantModel = requires(P plant, const P& cplant, const typename P::Inputs& in,
                                   const kinematics::Pose<typename P::Scalar>& pose,
                                   const std::array<typename P::Scalar, kServos>& angles, typename P::Scalar a) {
  { cplant.outputs() } noexcept -> std::same_as<const PlantOutputs<typename P::Scalar>&>;
  { plant.step(in) } noexcept -> std::same_as<std::uint32_t>;
  { cplant.applied_inputs() } noexcept -> std::same_as<const typename P::Inputs&>;
  { plant.reset(pose, angles) } noexcept;
  { plant.push(a, a) } noexcept;
  { cplant.servo_command_for(0, a) } noexcept -> std::convertible_to<typename P::Scalar>;
  requires std::same_as<typename P::Inputs, PlantInputs<typename P::Scalar>>;
};
// clang-format on

/// The closed loop of the paper's Fig. 12 stepped at a fixed dt (see the file's header): create() from a
/// scenario, then step() per tick or run() for a whole run.
template <typename ScalarT, class ServoT = ServoPlant<ScalarT>, class PlantT = RobotPlant<ScalarT, ServoT>>
requires RobotPlantModel<PlantT> && std::same_as<typename PlantT::Scalar, ScalarT>
class MobileManipulator {
 public:
  /// Arithmetic type (double on a host, float on a Cortex-M4F).
  using Scalar = ScalarT;
  /// The plant type (RobotPlant with the exact or a Padé servo, or any RobotPlantModel).
  using Plant = PlantT;
  /// The controller type.
  using Controller = RobotController<Scalar>;
  /// The base pose.
  using Pose = kinematics::Pose<Scalar>;
  /// The arm's angles.
  using Angles = kinematics::ArmAngles<Scalar>;
  /// The per-tick record step() returns.
  using Record = Signals<Scalar>;

  /// The plant parameters in force: reading (a) runs the servo at unit gain.
  [[nodiscard]] static RobotPlantParameters plant_parameters(const Scenario& s) noexcept {
    RobotPlantParameters p = s.robot.plant;
    if (s.robot.servo_reading == ServoReading::kUnitGain) p.servo.gain = 1.0;
    return p;
  }

  /// The ticks of a run of `s` (its duration_s at its dt), at least one.
  [[nodiscard]] static Expected<std::int64_t> run_ticks(const Scenario& s) noexcept {
    auto ticks = ticks_for("duration_s", s.duration_s, s.robot.plant.dt);
    if (!ticks) return ticks.error();
    // A duration that rounds to no tick would give an empty run that looks like a finished one.
    if (ticks.value() == 0)
      return Error{ErrorCode::kOutOfRange, "duration_s", s.duration_s, 0.5 * s.robot.plant.dt,
                   std::numeric_limits<double>::infinity()};
    return ticks.value();
  }

  /// Validates the whole scenario (every parameter, every arm target by IK, the pushes, the tick counts) and
  /// builds the loop at rest in its initial pose; the first error otherwise.
  [[nodiscard]] static Expected<MobileManipulator> create(const Scenario& s) noexcept requires
      requires(const RobotPlantParameters& p) {
    { Plant::parts(p) }
    noexcept;
  }
  {
    auto valid = ValidScenario::check(s);
    if (!valid) return valid.error();
    return create(valid.value());
  }
  /// As create(), of a scenario already validated (the rest of the checks, IK included, still run).
  [[nodiscard]] static Expected<MobileManipulator> create(const ValidScenario& s) noexcept requires
      requires(const RobotPlantParameters& p) {
    { Plant::parts(p) }
    noexcept;
  }
  {
    std::optional<MobileManipulator> built;
    if (auto e = create_in(built, s)) return *e;
    return std::move(*built);
  }

  /// As create(), built in `slot` (the caller's storage: static on a board) with no copy of the
  /// robot, its plant, its controller or its path on the stack, so that start-up needs a few KB of
  /// stack, not several times the robot's size; the first error otherwise, with `slot` empty.
  [[nodiscard]] static std::optional<Error> create_in(std::optional<MobileManipulator>& slot,
                                                      const Scenario& s) noexcept requires
      requires(const RobotPlantParameters& p) {
    { Plant::parts(p) }
    noexcept;
  }
  {
    slot.reset();
    auto valid = ValidScenario::check(s);
    if (!valid) return valid.error();
    return create_in(slot, valid.value());
  }
  /// As create_in(), of a scenario already validated.
  [[nodiscard]] static std::optional<Error> create_in(std::optional<MobileManipulator>& slot,
                                                      const ValidScenario& valid) noexcept requires
      requires(const RobotPlantParameters& p) {
    { Plant::parts(p) }
    noexcept;
  }
  {
    slot.reset();
    const Scenario& s = valid.get();
    auto plant = Plant::parts(plant_parameters(s));
    if (!plant) return plant.error();
    return build_in(slot, valid, plant.value());
  }

  /// With a plant built by the caller (from plant_parameters(s)).
  [[nodiscard]] static Expected<MobileManipulator> create(const Scenario& s, Plant plant) noexcept {
    auto valid = ValidScenario::check(s);
    if (!valid) return valid.error();
    std::optional<MobileManipulator> built;
    if (auto e = build_in(built, valid.value(), std::move(plant))) return *e;
    return std::move(*built);
  }
#if MOBARM_HAS_EXCEPTIONS
  /// Host builds: as create(), throwing ParameterError (UnreachableError for an arm target) instead of
  /// returning the error.
  explicit MobileManipulator(const Scenario& s) : MobileManipulator(value_or_throw(create(s))) {}
#endif

  /// Back to t = 0: base at the first waypoint with the initial heading, wheels at rest, arm at home.
  void reset() noexcept {
    tick_ = 0;
    pushes_.reset();
    pending_push_ = {};
    const auto home = controller_.home_joints();
    plant_.reset(Pose::at(start_x_, start_y_, initial_heading_), home);
    std::array<Scalar, kServos> hold{};
    for (int j = 0; j < kServos; ++j) hold[j] = plant_.servo_command_for(j, home[j]);
    controller_.reset(hold);
    for (auto& e : encoders_) e.reset();
    faults_ = kFaultNone;
    tool_.reset(controller_.arm(), controller_.home());
    record_ = Record{};
  }

  /// One tick.  Returns the record of this tick (valid until the next call).
  const Record& step() noexcept {
    pushes_.apply_due(tick_, [this](Scalar dx, Scalar dy) { plant_.push(dx, dy); });
    if (pending_push_[0] != Scalar(0) || pending_push_[1] != Scalar(0)) {
      plant_.push(pending_push_[0], pending_push_[1]);
      pending_push_ = {};
    }
    const auto& meas = plant_.outputs();
    const auto& in = controller_.step(encoder_feedback_ ? sensed(meas) : meas, command_);

    if (!tool_.update(controller_.arm(), {meas.joint_angle[0], meas.joint_angle[1], meas.joint_angle[2]}))
      faults_ |= kFaultToolPointUnavailable;
    const Eigen::Matrix<Scalar, 3, 1> world = tool_.world(meas.pose, mount_);

    Record& r = record_;
    r.time = static_cast<double>(tick_) * dt_;
    r.pose = {meas.pose.x, meas.pose.y, meas.pose.theta, meas.pose.heading};
    r.twist = {meas.twist.v, meas.twist.omega};
    r.wheel_reference = {controller_.last_wheel_reference().right, controller_.last_wheel_reference().left};
    r.wheel_speed = {meas.wheel_speed_right, meas.wheel_speed_left};
    r.wheel_angle = meas.wheel_angle;
    r.encoder_count = {encoders_[0].count(), encoders_[1].count()};
    r.wheel_speed_estimate = {encoders_[0].speed(), encoders_[1].speed()};
    r.joint_reference = controller_.joint_reference();
    r.joint_angle = meas.joint_angle;
    r.elbow = {controller_.elbow_reference(command_.level), tool_.elbow()};
    r.tool_arm = {tool_.tool().x(), tool_.tool().y(), tool_.tool().z()};
    r.tool_world = {world.x(), world.y(), world.z()};
    r.mode = controller_.mode();
    r.waypoint = static_cast<std::uint8_t>(controller_.base().waypoint_index());
    r.target = static_cast<std::uint8_t>(controller_.supervisor().target_index());

    faults_ |= plant_.step(in) | controller_.faults();
    // What the plant received (a non-finite input is held there), not what the laws asked for.
    const auto& applied = plant_.applied_inputs();
    r.wheel_voltage = {applied.voltage_right, applied.voltage_left};
    r.servo_command = applied.servo_command;
    const auto& after = plant_.outputs();
    encoders_[0].update(after.wheel_angle[0], applied.voltage_right);
    encoders_[1].update(after.wheel_angle[1], applied.voltage_left);
    r.faults = faults_;
    ++tick_;
    return r;
  }

  /// Steps round(duration_s / dt) ticks, handing each tick's record to `sink` (a Recorder, or any
  /// callable taking `const Record&`).  A sink returning bool stops the run when it returns false.
  /// Returns the ticks stepped; a duration that is not a valid tick count steps none.
  template <class Sink>
  std::int64_t run(double duration_s, Sink&& sink) noexcept {
    const auto ticks = ticks_for("duration_s", duration_s, dt_);
    if (!ticks) return 0;
    for (std::int64_t k = 0; k < ticks.value(); ++k) {
      if constexpr (std::is_same_v<decltype(sink(step())), bool>) {
        if (!sink(step())) return k + 1;
      } else {
        sink(step());
      }
    }
    return ticks.value();
  }

  /// A push of the base by (dx, dy) [m] in the world frame, beside the scenario's own: applied at the
  /// start of the next tick (what a co-simulation master's disturbance input does).  Pushes given
  /// before that tick add up; a non-finite push is refused (returns false) and nothing is applied.
  bool push(Scalar dx, Scalar dy) noexcept {
    const Scalar x = pending_push_[0] + dx, y = pending_push_[1] + dy;
    if (!std::isfinite(x) || !std::isfinite(y)) return false;
    pending_push_ = {x, y};
    return true;
  }

  /// What drives the robot (command.hpp): set its level and the values of that level, then step.
  /// Kept by reset().
  [[nodiscard]] Command<Scalar>& command() noexcept { return command_; }
  /// The command, read-only.
  [[nodiscard]] const Command<Scalar>& command() const noexcept { return command_; }
  /// The command holding the robot at rest in its home pose at every level (RobotController::
  /// rest_command); command() starts as this with the scenario level in force.
  [[nodiscard]] Command<Scalar> rest_command() const noexcept {
    std::array<Scalar, kServos> hold{};
    const auto home = controller_.home_joints();
    for (int j = 0; j < kServos; ++j) hold[j] = plant_.servo_command_for(j, home[j]);
    return controller_.rest_command(hold);
  }

  /// `n` ticks; the record of the last one.
  const Record& step(std::int64_t n) noexcept {
    for (std::int64_t k = 0; k < n; ++k) step();
    return record_;
  }

  /// The record of the last tick.
  [[nodiscard]] const Record& last() const noexcept { return record_; }
  /// Ticks taken since reset.
  [[nodiscard]] std::int64_t tick() const noexcept { return tick_; }
  /// Simulated time [s] (tick x dt).
  [[nodiscard]] double time_s() const noexcept { return static_cast<double>(tick_) * dt_; }
  /// The tick [s].
  [[nodiscard]] double dt() const noexcept { return dt_; }
  /// The plant.
  [[nodiscard]] const Plant& plant() const noexcept { return plant_; }
  /// The controller.
  [[nodiscard]] const Controller& controller() const noexcept { return controller_; }
  /// The fault bits raised since reset (FAULT_*).
  [[nodiscard]] std::uint32_t faults() const noexcept { return faults_; }
  /// The wheel encoder of `side` (0 right, 1 left).
  [[nodiscard]] const Encoder<Scalar>& encoder(int side) const noexcept { return encoders_[side]; }

 private:
  /// Only build_in() makes one: the constructor below leaves the object to be discarded on an error.
  struct Key {
    explicit Key() = default;
  };

 public:
  /// build_in()'s: every member in place, the plant from `plant` (its parts, or a plant).
  template <class PlantSource>
  MobileManipulator(Key, const Scenario& s, PlantSource&& plant, const typename Controller::Parts& controller,
                    const PushSchedule<Scalar>& pushes, const Encoder<Scalar>& encoder,
                    std::optional<Error>& error) noexcept
      : dt_(s.robot.plant.dt),
        plant_(std::forward<PlantSource>(plant)),
        controller_(controller, s, error),
        pushes_(pushes),
        encoders_{encoder, encoder},
        encoder_feedback_(s.robot.sensors.wheel_feedback == WheelFeedback::kEncoder),
        mount_(Scalar(s.robot.mount_m[0]), Scalar(s.robot.mount_m[1]), Scalar(s.robot.mount_m[2])),
        start_x_(Scalar(s.waypoints[0].x)),
        start_y_(Scalar(s.waypoints[0].y)),
        initial_heading_(Scalar(s.initial_heading_rad)) {}

 private:
  /// The loop of `s` (validated) into `slot`, its plant from `plant`; the first error, `slot` empty.
  template <class PlantSource>
  [[nodiscard]] static std::optional<Error> build_in(std::optional<MobileManipulator>& slot, const ValidScenario& valid,
                                                     PlantSource&& plant) noexcept {
    slot.reset();
    const Scenario& s = valid.get();
    auto controller = Controller::parts(s);
    if (!controller) return controller.error();
    auto pushes = PushSchedule<Scalar>::create(s.pushes, s.robot.plant.dt);
    if (!pushes) return pushes.error();
    auto encoder = Encoder<Scalar>::create(s.robot.sensors, s.robot.plant.dt);
    if (!encoder) return encoder.error();
    auto ticks = run_ticks(s);
    if (!ticks) return ticks.error();
    std::optional<Error> error;
    slot.emplace(Key{}, s, std::forward<PlantSource>(plant), controller.value(), pushes.value(), encoder.value(),
                 error);
    if (error) {
      slot.reset();
      return error;
    }
    slot->reset();
    slot->command_ = slot->rest_command();
    return std::nullopt;
  }

  /// The measurements with the encoders' estimates in place of the exact wheel speeds.
  const PlantOutputs<Scalar>& sensed(const PlantOutputs<Scalar>& exact) noexcept {
    sensed_ = exact;
    sensed_.wheel_speed_right = encoders_[0].speed();
    sensed_.wheel_speed_left = encoders_[1].speed();
    return sensed_;
  }

  double dt_;
  Plant plant_;
  Controller controller_;
  PushSchedule<Scalar> pushes_;
  std::array<Encoder<Scalar>, 2> encoders_;
  bool encoder_feedback_;
  PlantOutputs<Scalar> sensed_{};
  Eigen::Matrix<Scalar, 3, 1> mount_;
  Scalar start_x_, start_y_;
  Scalar initial_heading_;
  std::array<Scalar, 2> pending_push_{};
  std::int64_t tick_ = 0;
  std::uint32_t faults_ = kFaultNone;
  MeasuredToolPoint<Scalar> tool_{};
  Record record_{};
  Command<Scalar> command_{};
};

}  // namespace mobarm::robot
