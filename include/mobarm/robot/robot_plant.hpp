// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The robot without its controllers: two wheel plants, four servo plants (base, shoulder, elbow,
// gripper) and the base pose.  Inputs are actuator commands, outputs are what sensors read, so a
// user can close the loop with a controller of their own (C++ or Python).
//
//   inputs   wheel voltages u_R, u_L [V]; servo commands (the servo plant's input unit)
//   outputs  wheel speeds phi_R, phi_L [rad/s]; servo angles [rad]; pose (x, y, theta, heading);
//            body twist (v, w) averaged over the last step
//
// Per step: each wheel advances by ZOH and yields its exact angle increment; eq. 4 turns the mean
// wheel speeds into (v, w); the exact arc advances the pose, accumulated in compensated sums
// (kinematics::PoseIntegrator) so that a float build keeps millimetres over tens of metres.  The heading is therefore exact for the
// held voltages, and the position is second-order accurate in dt.
// A non-finite input is not applied: the plant holds its last valid inputs, sets
// kFaultNonFiniteInput in the returned flags and in faults(), and never propagates the NaN.

#include <array>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <string_view>
#include <tuple>
#include <utility>

#include "mobarm/core/error.hpp"
#include "mobarm/core/lanes.hpp"
#include "mobarm/kinematics/diff_drive.hpp"
#include "mobarm/robot/servo_plant.hpp"
#include "mobarm/robot/wheel_plant.hpp"

namespace mobarm::robot {

inline constexpr int kServos = 4;  ///< base (theta1), shoulder (theta2), elbow (theta3), gripper

/// Fault flags (bit mask), shared by RobotPlant and MobileManipulator.
enum Fault : std::uint32_t {
  kFaultNone = 0,
  kFaultNonFiniteInput = 1u << 0,        ///< a step input was NaN or inf; the last valid one was held
  kFaultToolPointUnavailable = 1u << 1,  ///< the four-bar could not be assembled at the measured angles
  kFaultNonFiniteState = 1u << 2,        ///< a state left the finite range (or was reset to one); outputs are frozen
  kFaultIntegratorFailed = 1u << 3,      ///< the reference integrator failed (verification plants); outputs are frozen
  kFaultCommandUnreachable =
      1u << 4,  ///< a task-level tool point was outside the workspace; the last reachable one is held
  kFaultNonFiniteCommand = 1u << 5,  ///< a command of the level in force was NaN or inf; its last finite value was held
  kFaultControllerSilent =
      1u << 6,  ///< a controller over the link fell silent; the safe state holds (host/hil_simulator.hpp)
};

/// What a servo realisation offers the plant: a noexcept step of the command, the measured angle,
/// a rest state holding an angle, and the steady command for an angle.
// clang-format off
template <class S>
concept ServoPlantModel = requires(S servo, const S& cservo, typename S::Scalar u) {
  { servo.step(u) } noexcept;
  { cservo.angle() } noexcept -> std::convertible_to<typename S::Scalar>;
  { servo.hold(u) } noexcept;
  { cservo.command_for(u) } noexcept -> std::convertible_to<typename S::Scalar>;
};
// clang-format on

template <typename Scalar>
/// What the plant is driven with: the wheel voltages and the servo commands.
struct PlantInputs {
  Scalar voltage_right = 0;                     ///< [V]
  Scalar voltage_left = 0;                      ///< [V]
  std::array<Scalar, kServos> servo_command{};  ///< servo plant input
};

template <typename Scalar>
/// What the plant's sensors read.
struct PlantOutputs {
  Scalar wheel_speed_right = 0;               ///< [rad/s]
  Scalar wheel_speed_left = 0;                ///< [rad/s]
  std::array<Scalar, 2> wheel_angle{};        ///< right, left, from the exact per-step increments [rad]
  std::array<Scalar, kServos> joint_angle{};  ///< servo angles [rad]
  kinematics::Pose<Scalar> pose;              ///< the base pose
  kinematics::BodyTwist<Scalar> twist;        ///< mean over the last step
};

/// One signal of the plant's inputs or outputs, declared once (as Signals declares a record's):
/// its name (the key of RobotPlant.simulate's and the batched classes' results), the Signals field
/// the closed loop records it as, its unit and meaning, its components' labels, and how it is read
/// from the record (`get(record)`: a std::array of its components, in the record's memory order).
template <class Get>
struct PlantField {
  std::string_view name;                   ///< plural, as a response's outputs are named
  std::string_view signal;                 ///< the Signals field that records it
  std::string_view unit;                   ///< per component where they differ
  std::string_view description;            ///< what it means
  std::array<std::string_view, 4> labels;  ///< each component
  Get get;                                 ///< record -> std::array of the components
};

/// The number of components of a plant field of `Record`.
template <class Field, class Record>
inline constexpr std::size_t plant_width_v =
    std::tuple_size_v<decltype(std::declval<Field>().get(std::declval<Record>()))>;

/// The plant's inputs, field by field, in PlantInputs' order.
template <typename Scalar>
[[nodiscard]] constexpr auto plant_input_fields() noexcept {
  using In = PlantInputs<Scalar>;
  return std::tuple{
      PlantField{"voltages",
                 "wheel_voltage",
                 "V",
                 "wheel voltages right, left",
                 {"right", "left"},
                 [](const In& u) {
                   return std::array{u.voltage_right, u.voltage_left};
                 }},
      PlantField{"servo_commands",
                 "servo_command",
                 "1",
                 "servo plant inputs theta1, theta2, theta3, gripper",
                 {"theta1", "theta2", "theta3", "gripper"},
                 [](const In& u) { return u.servo_command; }},
  };
}

/// The plant's outputs, field by field, in PlantOutputs' order.
template <typename Scalar>
[[nodiscard]] constexpr auto plant_output_fields() noexcept {
  using Out = PlantOutputs<Scalar>;
  return std::tuple{
      PlantField{"wheel_speeds",
                 "wheel_speed",
                 "rad/s",
                 "wheel speeds right, left",
                 {"right", "left"},
                 [](const Out& o) {
                   return std::array{o.wheel_speed_right, o.wheel_speed_left};
                 }},
      PlantField{"wheel_angles",
                 "wheel_angle",
                 "rad",
                 "wheel angles right, left since the reset",
                 {"right", "left"},
                 [](const Out& o) { return o.wheel_angle; }},
      PlantField{"joint_angles",
                 "joint_angle",
                 "rad",
                 "servo angles theta1, theta2, theta3, gripper",
                 {"theta1", "theta2", "theta3", "gripper"},
                 [](const Out& o) { return o.joint_angle; }},
      PlantField{"pose",
                 "pose",
                 "m, m, rad, rad",
                 "x, y, heading wrapped to (-pi, pi], heading continuous",
                 {"x", "y", "theta", "heading"},
                 [](const Out& o) {
                   return std::array{o.pose.x, o.pose.y, o.pose.theta, o.pose.heading};
                 }},
      PlantField{"twist",
                 "twist",
                 "m/s, rad/s",
                 "body twist v, omega, mean over the last step",
                 {"v", "omega"},
                 [](const Out& o) {
                   return std::array{o.twist.v, o.twist.omega};
                 }},
  };
}

/// Calls `f(field)` for every field of `fields` (plant_input_fields() or plant_output_fields()).
template <class Fields, class F>
constexpr void for_each_plant_field(const Fields& fields, F&& f) {
  std::apply([&](const auto&... field) { (f(field), ...); }, fields);
}

/// The plant's sample time, discretisation, drive geometry, wheel and servo models (the scenario's `dt`,
/// `drive`, `wheel` and `servo` tables).
struct RobotPlantParameters {
  double dt = 1e-4;  ///< [s]
  /// ZOH is exact for held inputs (default); Tustin is offered for comparison with other tools.
  lti::Discretization discretization = lti::Discretization::kZeroOrderHold;
  kinematics::DiffDriveParameters drive;  ///< the drive's geometry
  WheelPlantParameters wheel;             ///< the identified wheel plant
  ServoPlantParameters servo;             ///< the servo model

  /// Each field's key, unit, range and source (core/fields.hpp); the nested tables keep their names.
  template <class Visit>
  static constexpr void fields(Visit visit) noexcept {
    using namespace mobarm::fields;
    visit(positive(
        "dt", "s", "fixed step", "Table 1", [](auto& p) -> auto& { return p.dt; }));
    visit(choice(
        "discretization", "plants discretized by zoh (exact) or tustin", "model s4", lti::kDiscretizationNames,
        [](auto& p) -> auto& { return p.discretization; }));
    visit(nested([](auto& p) -> auto& { return p.drive; }));
    visit(nested([](auto& p) -> auto& { return p.wheel; }));
    visit(nested([](auto& p) -> auto& { return p.servo; }));
  }
  /// The first invalid field, named by its scenario key (`dt`, `wheel.b0`), or nothing.
  [[nodiscard]] std::optional<Error> validate() const noexcept { return check_declared(*this); }
};

/// The robot without its controllers (see the file's header): step() advances both wheels, the four servos
/// and the pose by one tick.
template <typename ScalarT, class ServoT = ServoPlant<ScalarT>>
requires ServoPlantModel<ServoT>
class RobotPlant {
 public:
  /// Arithmetic type.
  using Scalar = ScalarT;
  /// The servo model (ServoPlant: exact delay line; ServoPlantPade: Padé).
  using Servo = ServoT;
  /// The inputs.
  using Inputs = PlantInputs<Scalar>;
  /// The outputs.
  using Outputs = PlantOutputs<Scalar>;
  /// The base pose.
  using Pose = kinematics::Pose<Scalar>;

  /// Validates `p`, discretises the plants and builds the robot at rest at the origin; the first error
  /// otherwise.
  [[nodiscard]] static Expected<RobotPlant> create(const RobotPlantParameters& p) noexcept {
    auto checked = parts(p);
    if (!checked) return checked.error();
    return RobotPlant(checked.value());
  }

  /// What the plant is built from, discretised and checked: the wheels' and the servos' models
  /// and the drive; small (no delay line: the plant builds its own in place).
  struct Parts {
    double dt;                                 ///< the tick [s]
    typename WheelPlant<Scalar>::Model wheel;  ///< both wheels' model
    typename Servo::Model servo;               ///< every servo's model
    kinematics::DiffDrive<Scalar> drive;       ///< the drive's kinematics
  };
  /// Validates `p` and discretises the plants; the first error otherwise.
  [[nodiscard]] static Expected<Parts> parts(const RobotPlantParameters& p) noexcept {
    if (auto e = p.validate()) return *e;
    auto wheel = WheelPlant<Scalar>::model(p.wheel, p.dt, p.discretization);
    if (!wheel) return wheel.error();
    auto servo = Servo::model(p.servo, p.dt, p.discretization);
    if (!servo) return servo.error();
    auto drive = kinematics::DiffDrive<Scalar>::create(p.drive);
    if (!drive) return drive.error();
    return Parts{p.dt, wheel.value(), servo.value(), drive.value()};
  }
  /// The robot at rest at the origin, built in place from checked parts (MobileManipulator::create_in).
  explicit RobotPlant(const Parts& parts) noexcept
      : dt_(static_cast<Scalar>(parts.dt)), wheels_(parts.wheel), servos_(parts.servo), drive_(parts.drive) {}
#if MOBARM_HAS_EXCEPTIONS
  /// Host builds: as create(), throwing ParameterError (UnreachableError for an arm target) instead of
  /// returning the error.
  explicit RobotPlant(const RobotPlantParameters& p = {}) : RobotPlant(value_or_throw(create(p))) {}
#endif

  /// Sensor readings at the current tick (before step()).
  [[nodiscard]] const Outputs& outputs() const noexcept { return outputs_; }

  /// Applies `in` for one step.  Returns the faults raised by this step (0 when none).
  std::uint32_t step(const Inputs& in) noexcept {
    const bool taken = all_finite(in);
    const std::uint32_t raised = taken ? kFaultNone : kFaultNonFiniteInput;
    // The inputs are read where they are and kept (to hold against a later non-finite one) once the
    // step is done: copied first, a record its caller has just filled field by field would be read
    // back as vectors at the head of the step, where store-to-load forwarding fails.
    const Inputs& u = taken ? in : last_inputs_;
    const auto keep = [&]() noexcept {
      if (taken) last_inputs_ = in;
    };
    if (frozen_) return keep(), record(raised | kFaultNonFiniteState);
    const auto turned = wheels_.step(u.voltage_right, u.voltage_left);
    servos_.step(u.servo_command);
    const kinematics::WheelSpeeds<Scalar> mean{turned[0] / dt_, turned[1] / dt_};
    const auto twist = drive_.twist(mean);
    const auto increment = kinematics::arc_increment(outputs_.pose.theta, twist, dt_);
    const auto [speed_right, speed_left] = wheels_.speeds();
    const std::array<Scalar, kServos> angles = servos_.angles();
    // Checked before anything is published: a non-finite value freezes the last finite outputs.
    const bool finite = std::isfinite(speed_right) && std::isfinite(speed_left) && increment.allFinite() &&
                        lanes::all_finite<Scalar, kServos>(angles.data());
    if (!finite) {
      frozen_ = true;
      return keep(), record(raised | kFaultNonFiniteState);
    }
    pose_.apply(increment);
    wheel_angle_.add(turned);
    outputs_.wheel_angle = wheel_angle_.values();
    outputs_.wheel_speed_right = speed_right;
    outputs_.wheel_speed_left = speed_left;
    outputs_.joint_angle = angles;
    outputs_.pose = pose_.pose();
    outputs_.twist = twist;
    keep();
    return record(raised);
  }

  /// Puts the plant at rest: pose, wheels stopped, each servo holding `joint_angles` with the
  /// steady command that keeps it there.
  void reset(const Pose& pose, const std::array<Scalar, kServos>& joint_angles) noexcept {
    wheels_.reset();
    for (int j = 0; j < kServos; ++j) {
      servos_.hold(j, joint_angles[j]);
      last_inputs_.servo_command[j] = servos_.servo(j).command_for(joint_angles[j]);
      outputs_.joint_angle[j] = joint_angles[j];
    }
    last_inputs_.voltage_right = last_inputs_.voltage_left = 0;
    outputs_.wheel_speed_right = outputs_.wheel_speed_left = 0;
    pose_.reset(pose);
    outputs_.pose = pose_.pose();
    outputs_.twist = {};
    wheel_angle_ = {};
    outputs_.wheel_angle = {};
    faults_ = kFaultNone;
    // A non-finite rest state would otherwise propagate silently: refuse it the way a step does.
    bool finite = std::isfinite(pose.x) && std::isfinite(pose.y) && std::isfinite(pose.heading);
    for (Scalar a : joint_angles) finite = finite && std::isfinite(a);
    frozen_ = !finite;
    if (frozen_) faults_ = kFaultNonFiniteState;
  }

  /// A disturbance: the base is displaced by (dx, dy) [m] in the world frame.
  void push(Scalar dx, Scalar dy) noexcept {
    if (frozen_) return;
    pose_.translate(dx, dy);
    outputs_.pose = pose_.pose();
  }

  /// Steady servo command for an angle (the inverse of the servo's DC gain).
  [[nodiscard]] Scalar servo_command_for(int joint, Scalar angle) const noexcept {
    return servos_.servo(joint).command_for(angle);
  }
  /// Fault bits raised since the last clear (FAULT_*).
  [[nodiscard]] std::uint32_t faults() const noexcept { return faults_; }
  /// Clears the fault bits.
  void clear_faults() noexcept { faults_ = kFaultNone; }
  /// The inputs the last step applied (after the non-finite hold).
  [[nodiscard]] const Inputs& applied_inputs() const noexcept { return last_inputs_; }
  /// The drive kinematics.
  [[nodiscard]] const kinematics::DiffDrive<Scalar>& drive() const noexcept { return drive_; }
  /// The wheel plant of `side` (0 right, 1 left): its model (both wheels share it; the states are
  /// in outputs()).
  [[nodiscard]] const WheelPlant<Scalar>& wheel(int) const noexcept { return wheels_.model(); }
  /// The servo of `joint` (0 .. 3).
  [[nodiscard]] const Servo& servo(int joint) const noexcept { return servos_.servo(joint); }
  /// The tick [s].
  [[nodiscard]] Scalar dt() const noexcept { return dt_; }

 private:
  static bool all_finite(const Inputs& in) noexcept {
    return std::isfinite(in.voltage_right) && std::isfinite(in.voltage_left) &&
           lanes::all_finite<Scalar, kServos>(in.servo_command.data());
  }
  std::uint32_t record(std::uint32_t raised) noexcept {
    faults_ |= raised;
    return raised;
  }

  Scalar dt_;
  WheelPair<Scalar> wheels_;
  ServoBank<Servo> servos_;
  kinematics::DiffDrive<Scalar> drive_;
  Inputs last_inputs_{};
  kinematics::PoseIntegrator<Scalar> pose_{};
  // Compensated, so that a float build keeps the angle to its increments over thousands of turns.
  kinematics::CompensatedSums<Scalar, 2> wheel_angle_{};
  Outputs outputs_{};
  std::uint32_t faults_ = kFaultNone;
  bool frozen_ = false;
};

}  // namespace mobarm::robot
