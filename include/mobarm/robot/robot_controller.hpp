// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The robot's controller, apart from the plant: measurements in, plant inputs out (docs/model.md,
// "One tick").  It holds the waypoint base controller, the supervisor, the arm setpoints (the IK of
// every target, computed once) and the PI laws of the wheels and the joints.
//
//   update(m)      the discrete logic of a tick: waypoint acceptance, the supervisor's modes and
//                  timers, the setpoint in force.  Changes state only there.
//   step(m)        the fixed-step loop's tick: update(m), then the PI laws with their integrators
//                  advanced by one sample.
//   evaluate(m, I) the same laws as a pure function of the measurements and the integrator states,
//                  with dI/dt: what a continuous-time right-hand side calls between two updates.
//
// The fixed-step loop (MobileManipulator) and the continuous verification both drive this one
// object, so the verification checks the controller that runs, not a copy of it.
// Errors (create): every parameter of the scenario, and each arm target checked with IK (an
// unreachable target names "arm_targets[i]", the limit and the value).

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>

#include "mobarm/control/arm_path.hpp"
#include "mobarm/control/base_controller.hpp"
#include "mobarm/control/pi_controller.hpp"
#include "mobarm/control/supervisor.hpp"
#include "mobarm/core/error.hpp"
#include "mobarm/core/lanes.hpp"
#include "mobarm/kinematics/arm.hpp"
#include "mobarm/kinematics/diff_drive.hpp"
#include "mobarm/robot/command.hpp"
#include "mobarm/robot/controller_parts.hpp"
#include "mobarm/robot/parameters.hpp"
#include "mobarm/robot/robot_plant.hpp"
#include "mobarm/robot/scenario.hpp"
#include "mobarm/robot/valid_scenario.hpp"

namespace mobarm::robot {

/// When RobotController::update(m) would change nothing, as one robot's Scalar or a vector of
/// robots' lanes (core/lanes.hpp): RobotController::quiet_watch() of the state it is in, read by
/// quiet_tick().  A batch runs only the robots whose tick is not quiet through update().
template <typename V>
struct QuietWatch {
  V far_squared{};   ///< quiet only while the squared distance to the goal is at least this [m^2] (NaN: never)
  V near_squared{};  ///< ... and at most this [m^2]
  V still{};         ///< ... and the faster wheel turns at least this fast [rad/s]

  /// Every member, in order (lanes::Columns stores a batch's watches by them).
  static constexpr auto members() noexcept {
    return std::array{&QuietWatch::far_squared, &QuietWatch::near_squared, &QuietWatch::still};
  }
};

/// Whether a robot whose goal is (dx, dy) away and whose wheels turn at (speed_right, speed_left),
/// as update() reads them, has a quiet tick under `w`: update() would change nothing.  A NaN reads
/// as not quiet, so that update() sees it.
template <typename V>
[[nodiscard, gnu::always_inline]] inline auto quiet_tick(const QuietWatch<V>& w, const V& dx, const V& dy,
                                                         const V& speed_right, const V& speed_left) noexcept {
  const V distance_squared = dx * dx + dy * dy;
  const V peak = lanes::max<V>(lanes::abs(speed_right), lanes::abs(speed_left));
  return lanes::both(lanes::both(distance_squared >= w.far_squared, distance_squared <= w.near_squared),
                     peak >= w.still);
}

template <typename ScalarT>
/// The robot's controller apart from the plant: measurements in, plant inputs out (see the file's header).
class RobotController {
 public:
  /// Arithmetic type.
  using Scalar = ScalarT;
  /// What it reads: the plant's outputs.
  using Measurements = PlantOutputs<Scalar>;
  /// What it writes: the plant's inputs.
  using Inputs = PlantInputs<Scalar>;
  /// The base pose.
  using Pose = kinematics::Pose<Scalar>;
  /// The arm's angles.
  using Angles = kinematics::ArmAngles<Scalar>;
  /// One value per servo (theta1, theta2, theta3, gripper).
  using Joints = std::array<Scalar, kServos>;
  /// Integrator states: wheel right, wheel left, then the four joints.
  static constexpr int kIntegrals = 2 + kServos;
  /// The integrator states, kIntegrals of them.
  using Integrals = std::array<Scalar, kIntegrals>;

  /// What the controller is built from that is checked before it is built (controller_parts.hpp).
  using Parts = ControllerParts<Scalar>;
  /// The parts of the controller of `s`, a scenario that passed Scenario::validate(); the first
  /// error otherwise.
  [[nodiscard]] static Expected<Parts> parts(const Scenario& s) noexcept { return Parts::of(s); }

  /// Validates the scenario, computes every target's IK and tunes the PI laws; the first error otherwise.
  [[nodiscard]] static Expected<RobotController> create(const Scenario& s) noexcept {
    auto valid = ValidScenario::check(s);
    if (!valid) return valid.error();
    return create(valid.value());
  }
  /// As create(), of a scenario already validated.
  [[nodiscard]] static Expected<RobotController> create(const ValidScenario& s) noexcept {
    std::optional<RobotController> built;
    if (auto e = create_in(built, s)) return *e;
    return std::move(*built);
  }

  /// As create(), built in `slot` (the caller's storage: static on a board), with no copy of the
  /// controller on the stack; the first error otherwise, with `slot` empty.
  [[nodiscard]] static std::optional<Error> create_in(std::optional<RobotController>& slot,
                                                      const Scenario& s) noexcept {
    slot.reset();
    auto valid = ValidScenario::check(s);
    if (!valid) return valid.error();
    return create_in(slot, valid.value());
  }
  /// As create_in(), of a scenario already validated.
  [[nodiscard]] static std::optional<Error> create_in(std::optional<RobotController>& slot,
                                                      const ValidScenario& valid) noexcept {
    slot.reset();
    const Scenario& s = valid.get();
    auto p = parts(s);
    if (!p) return p.error();
    std::optional<Error> error;
    slot.emplace(p.value(), s, error);
    if (error) slot.reset();
    return error;
  }

  /// Builds the controller of `s` (validated) from its `parts` in place: the targets' IK and the
  /// path, which can still fail.  On failure `error` holds the first error and the object must
  /// be discarded (create_in() and MobileManipulator do).
  RobotController(const Parts& parts, const Scenario& s, std::optional<Error>& error) noexcept
      : arm_(parts.arm),
        drive_(parts.drive),
        base_(parts.base),
        base_initial_(parts.base),
        supervisor_(parts.supervisor),
        supervisor_initial_(parts.supervisor),
        wheel_pi_{parts.wheel_pi, parts.wheel_pi},
        servo_pi_{parts.servo_pi, parts.servo_pi, parts.servo_pi, parts.servo_pi},
        outer_loop_(s.robot.servo_reading == ServoReading::kOuterLoop),
        wheel_speed_limit_(static_cast<Scalar>(s.robot.wheel_speed_limit())),
        gripper_home_(Scalar(s.robot.gripper_home_rad)),
        target_count_(s.arm_targets.size()),
        dt_(s.robot.plant.dt) {
    MOBARM_COUNT(controller_builds);
    error = plan(s);
  }
#if MOBARM_HAS_EXCEPTIONS
  /// Host builds: as create(), throwing ParameterError (UnreachableError for an arm target) instead of
  /// returning the error.
  explicit RobotController(const Scenario& s) : RobotController(value_or_throw(create(s))) {}
#endif

  /// Back to the start: driving toward waypoint 1, arm at home, wheel integrators at 0 and each
  /// joint integrator holding `servo_hold[j]` (the plant's steady command at home: a bumpless start).
  void reset(const Joints& servo_hold) noexcept {
    base_ = base_initial_;
    supervisor_ = supervisor_initial_;
    path_ticks_ = 0;
    path_reference_ = path_.start();
    for (auto& pi : wheel_pi_) pi.reset();
    for (int j = 0; j < kServos; ++j) servo_pi_[j].hold(servo_hold[j]);
    select_setpoint();
    wheel_reference_ = {};
    inputs_ = Inputs{};
    command_ = command_state(servo_hold);
  }

  /// The command that holds the robot at rest in its home pose at every level: no voltage and the
  /// servos' steady commands `servo_hold` (plant inputs), wheel speeds 0 and the home angles
  /// (setpoints), no twist and the home tool point with the home gripper angle (task).
  [[nodiscard]] Command<Scalar> rest_command(const Joints& servo_hold) const noexcept {
    Command<Scalar> c;
    c.servo_command = servo_hold;
    c.joint_reference = home_joints();
    const auto tool = arm_.forward_joint(home_.theta1, home_.theta2, home_.theta3_0);
    c.tool_point = {tool.x(), tool.y(), tool.z()};
    c.gripper = {gripper_home_};
    return c;
  }

  /// The discrete logic of one tick from the measurements; returns the mode in force.
  control::Mode update(const Measurements& m) noexcept {
    const bool was_driving = supervisor_.base_should_drive();
    if (was_driving) base_.advance(m.pose);
    Scalar peak_joint_error = 0;
    for (int j = 0; j < kServos; ++j)
      peak_joint_error = std::max(peak_joint_error, std::abs(joint_reference_[j] - m.joint_angle[j]));
    const Scalar distance = base_.distance_to_final(m.pose);
    const control::Mode mode = supervisor_.update(
        {was_driving ? base_.arrived() : distance < base_.final_accept_radius(),
         std::max(std::abs(m.wheel_speed_right), std::abs(m.wheel_speed_left)), distance, base_.final_accept_radius(),
         peak_joint_error, on_path() && double(path_ticks_) * dt_ < path_.duration()});
    if (mode == control::Mode::kArm && on_path()) advance_path();
    select_setpoint();
    return mode;
  }

  /// The conditions under which the next update() changes nothing (quiet_tick()): in driving or
  /// recovering, while the goal is outside advance_radius(); braking, while the faster wheel turns
  /// at wheel_still() or faster; done, always (robust: while inside the final radius); never in arm
  /// mode (its timers count every tick), nor on the first tick of recovering (its arrival is
  /// still the one before the push).  The distances keep a margin of 1e-9 of the radius, so that a batch whose lanes
  /// round the squared distance differently (fused multiply-adds) never calls a tick quiet that is not.
  [[nodiscard]] QuietWatch<Scalar> quiet_watch() const noexcept {
    constexpr Scalar kInf = std::numeric_limits<Scalar>::infinity();
    constexpr Scalar kMargin = Scalar(1e-9);
    QuietWatch<Scalar> w{Scalar(0), kInf, -kInf};
    const auto squared = [](Scalar r) { return r * r; };
    switch (supervisor_.mode()) {
      case control::Mode::kDriving:
      case control::Mode::kRecovering:
        if (base_.arrived())
          w.far_squared = std::numeric_limits<Scalar>::quiet_NaN();
        else
          w.far_squared = squared(base_.advance_radius() * (Scalar(1) + kMargin));
        break;
      case control::Mode::kBraking: w.still = supervisor_.wheel_still(); break;
      case control::Mode::kArm: w.far_squared = std::numeric_limits<Scalar>::quiet_NaN(); break;
      case control::Mode::kDone:
        if (supervisor_.robust()) w.near_squared = squared(base_.final_accept_radius() * (Scalar(1) - kMargin));
        break;
    }
    return w;
  }

  /// Wheel-speed references for the pose `q`: the base law while the supervisor lets the base
  /// drive (zero otherwise), through eq. 5 and the curvature-keeping limiter.
  [[nodiscard]] kinematics::WheelSpeeds<Scalar> wheel_reference(const Pose& q) const noexcept {
    const kinematics::BodyTwist<Scalar> twist =
        supervisor_.base_should_drive() ? base_.twist_toward(q) : kinematics::BodyTwist<Scalar>{};
    return kinematics::limit_wheel_speeds(drive_.wheel_speeds(twist), wheel_speed_limit_).speeds;
  }

  /// The plant inputs of the laws for measurements `m` and integrator states `integrals`, and
  /// dI/dt in `rates` when given.  No state changes.
  [[nodiscard]] Inputs evaluate(const Measurements& m, const Integrals& integrals,
                                Integrals* rates = nullptr) const noexcept {
    Inputs in;
    const auto reference = wheel_reference(m.pose);
    const Scalar e_right = reference.right - m.wheel_speed_right, e_left = reference.left - m.wheel_speed_left;
    in.voltage_right = wheel_pi_[0].output(e_right, integrals[0]);
    in.voltage_left = wheel_pi_[1].output(e_left, integrals[1]);
    if (rates) {
      (*rates)[0] = wheel_pi_[0].integral_rate(e_right, integrals[0]);
      (*rates)[1] = wheel_pi_[1].integral_rate(e_left, integrals[1]);
    }
    for (int j = 0; j < kServos; ++j) {
      const Scalar e = joint_reference_[j] - m.joint_angle[j];
      in.servo_command[j] = outer_loop_ ? servo_pi_[j].output(e, integrals[2 + j]) : joint_reference_[j];
      if (rates) (*rates)[2 + j] = outer_loop_ ? servo_pi_[j].integral_rate(e, integrals[2 + j]) : Scalar(0);
    }
    return in;
  }

  /// One fixed-step tick: update(m), then the laws, their integrators advanced by one sample.
  const Inputs& step(const Measurements& m) noexcept {
    update(m);
    wheel_reference_ = wheel_reference(m.pose);
    return track(m);
  }

  /// One fixed-step tick driven by `c` at its level (command.hpp); kScenario is step(m).  The
  /// supervisor and the base controller do not run at the other levels.
  /// A field of `c` at its level that is not finite in every component is not taken: the last
  /// finite value of that field holds (the rest command after reset()) and kFaultNonFiniteCommand
  /// is raised, so no integrator, IK latch or plant input ever sees the NaN and the loops recover
  /// on the first finite command.
  const Inputs& step(const Measurements& m, const Command<Scalar>& command) noexcept {
    if (command.level == CommandLevel::kScenario) return step(m);
    if (apply_command(command, command_, wheel_reference_, joint_reference_, inputs_) == CommandLevel::kPlantInputs)
      return inputs_;
    return track(m);
  }

  /// What a command level keeps between ticks (command.hpp).
  using CommandState = robot::CommandState<Scalar>;

  /// A command state at rest: the rest command with the servos' steady commands `servo_hold`, the
  /// IK latch at home (its point never equal to a command's, so the first task point is solved).
  [[nodiscard]] CommandState command_state(const Joints& servo_hold) const noexcept {
    CommandState s;
    s.accepted = rest_command(servo_hold);
    s.task_angles = home_;
    s.task_point.fill(std::numeric_limits<Scalar>::quiet_NaN());
    return s;
  }

  /// The references (setpoints, task) or the plant inputs (plant_inputs) of command `command` at
  /// its level, as step(m, command) takes them, with `state` the robot's command state: a field
  /// that is not finite in every component is not taken (the last finite value of that field
  /// holds and kFaultNonFiniteCommand is raised), the task level's twist goes through eq. 5 and the
  /// limiter and its tool point through the IK when it moves (kFaultCommandUnreachable while it
  /// cannot be reached, the last reachable angles held).  Returns the level applied.
  /// Precondition: command.level is not kScenario.
  CommandLevel apply_command(const Command<Scalar>& command, CommandState& state,
                             kinematics::WheelSpeeds<Scalar>& wheel, Joints& joint, Inputs& inputs) const noexcept {
    return robot::apply_command(command, state, drive_, wheel_speed_limit_, arm_, wheel, joint, inputs);
  }

  /// Faults raised by commands (kFaultCommandUnreachable); cleared by reset().
  [[nodiscard]] std::uint32_t faults() const noexcept { return command_.faults; }

  /// The integrator states (the order of Integrals).
  [[nodiscard]] Integrals integrals() const noexcept {
    Integrals out{wheel_pi_[0].integral(), wheel_pi_[1].integral()};
    for (int j = 0; j < kServos; ++j) out[2 + j] = servo_pi_[j].integral();
    return out;
  }

  /// The arm at home as servo angles (theta1, theta2, theta3, gripper).
  [[nodiscard]] Joints home_joints() const noexcept {
    return {home_.theta1, home_.theta2, home_.theta3, gripper_home_};
  }
  /// The joint references of the last step() [rad].
  [[nodiscard]] const Joints& joint_reference() const noexcept { return joint_reference_; }
  /// theta3_0 of the setpoint in force (of the scenario's or the task level's; NaN at the
  /// plant-input and setpoint levels, where the elbow joint angle is not set).
  [[nodiscard]] Scalar elbow_reference(CommandLevel level = CommandLevel::kScenario) const noexcept {
    if (level == CommandLevel::kTask) return command_.task_angles.theta3_0;
    if (level != CommandLevel::kScenario) return std::numeric_limits<Scalar>::quiet_NaN();
    return setpoint().theta3_0;
  }
  /// The references of the last step() (not of evaluate()).
  [[nodiscard]] const kinematics::WheelSpeeds<Scalar>& last_wheel_reference() const noexcept {
    return wheel_reference_;
  }
  /// The supervisor's mode.
  [[nodiscard]] control::Mode mode() const noexcept { return supervisor_.mode(); }
  /// The supervisor.
  [[nodiscard]] const control::Supervisor<Scalar>& supervisor() const noexcept { return supervisor_; }
  /// The base controller.
  [[nodiscard]] const control::BaseController<Scalar>& base() const noexcept { return base_; }
  /// The arm kinematics.
  [[nodiscard]] const kinematics::ArmKinematics<Scalar>& arm() const noexcept { return arm_; }
  /// The drive kinematics.
  [[nodiscard]] const kinematics::DiffDrive<Scalar>& drive() const noexcept { return drive_; }
  /// The servo angles of arm target `i` (from IK at construction).
  [[nodiscard]] const Angles& target_setpoint(std::size_t i) const noexcept { return targets_[i]; }
  /// The home pose's angles.
  [[nodiscard]] const Angles& home() const noexcept { return home_; }
  /// The number of arm targets.
  [[nodiscard]] std::size_t target_count() const noexcept { return target_count_; }
  /// The arm path, when the scenario has one (has_path()).
  [[nodiscard]] const control::ArmPath<Scalar>& path() const noexcept { return path_; }
  /// Whether the scenario has an arm path.
  [[nodiscard]] bool has_path() const noexcept { return has_path_; }
  /// True once every arm target is reached and the path is in force (to its end and after).
  [[nodiscard]] bool on_path() const noexcept {
    return has_path_ && supervisor_.latched() && supervisor_.target_index() >= target_count_;
  }
  /// How far the joint setpoints lead the path's schedule [s] (0 without preview): the path is
  /// commanded from its first tick, and scheduled to start this much later, when the joints,
  /// lagging by as much, begin to move.
  [[nodiscard]] double path_lead() const noexcept { return path_lead_s_; }
  /// Time along the path commanded so far: ticks in arm mode on it [s].
  [[nodiscard]] double path_time() const noexcept { return double(path_ticks_) * dt_; }
  /// Where the schedule is: path_time() - path_lead() [s] (negative during the lead).
  [[nodiscard]] double path_schedule_time() const noexcept { return path_time() - path_lead_s_; }
  /// The path's reference in force (its start until the path begins).
  [[nodiscard]] const typename control::ArmPath<Scalar>::Reference& path_reference() const noexcept {
    return path_reference_;
  }

  /// The wheel-speed PI of `side` (0 right, 1 left).
  [[nodiscard]] const control::PiController<Scalar>& wheel_controller(int side) const noexcept {
    return wheel_pi_[side];
  }
  /// The joint-position PI of `joint` (0 .. 3).
  [[nodiscard]] const control::PiController<Scalar>& joint_controller(int joint) const noexcept {
    return servo_pi_[joint];
  }
  /// The wheel-speed limit the references are scaled to [rad/s].
  [[nodiscard]] double wheel_speed_limit() const noexcept { return static_cast<double>(wheel_speed_limit_); }

 private:
  /// The targets' IK, the home pose and the path, planned into this object; the first error.
  [[nodiscard]] std::optional<Error> plan(const Scenario& s) noexcept {
    for (std::size_t i = 0; i < s.arm_targets.size(); ++i) {
      const ArmTarget& t = s.arm_targets[i];
      auto q = arm_.inverse(Eigen::Matrix<Scalar, 3, 1>(Scalar(t.x), Scalar(t.y), Scalar(t.z)));
      if (!q) {
        Error e = q.error();
        e.parameter = arm_target_name(i);
        return e;
      }
      targets_[i] = q.value();
      target_gripper_[i] = Scalar(std::isnan(t.gripper_rad) ? s.robot.gripper_home_rad : t.gripper_rad);
    }
    const auto& home = s.robot.arm.home;
    home_.theta1 = Scalar(home[0]);
    home_.theta2 = Scalar(home[1]);
    home_.theta3_0 = Scalar(home[2]);
    auto theta3 = arm_.servo_from_elbow(home_.theta2, home_.theta3_0);
    if (!theta3) return theta3.error();
    home_.theta3 = theta3.value();
    if (!s.arm_path.empty()) {
      // The path starts where the targets leave the arm.
      const bool after_targets = target_count_ > 0;
      const Angles& start = after_targets ? targets_[target_count_ - 1] : home_;
      const Scalar gripper = after_targets ? target_gripper_[target_count_ - 1] : gripper_home_;
      // A world-frame path is moved into the arm frame where the base will stand: the last
      // waypoint, at the base law's goal heading there (a single waypoint: the start heading).
      const std::size_t last = s.waypoints.size() - 1;
      const double heading = last > 0 ? double(base_.goal_heading(last)) : s.initial_heading_rad;
      std::optional<Error> e;
      if (s.robot.path.frame == control::PathFrame::kWorld) {
        const control::PathSegments segments =
            control::path_in_arm_frame(s.arm_path, s.waypoints[last].x, s.waypoints[last].y, heading, s.robot.mount_m);
        e = path_.plan(segments, s.robot.path, arm_, start, double(gripper), s.robot.gripper);
      } else {
        e = path_.plan(s.arm_path, s.robot.path, arm_, start, double(gripper), s.robot.gripper);
      }
      if (e) return e;
      has_path_ = true;
      if (s.robot.path.preview) {
        auto servo_gains = s.robot.servo_pi_gains();
        if (!servo_gains) return servo_gains.error();
        path_lead_s_ = s.robot.servo_velocity_lag(servo_gains.value()) + s.robot.path.preview_extra_s;
      }
    }
    reset(home_joints());
    return std::nullopt;
  }

  /// One tick along the path; an IK failure between the checked samples holds the last angles.
  void advance_path() noexcept {
    ++path_ticks_;
    const auto r = path_.at(double(path_ticks_) * dt_, arm_);
    if (r.reachable) path_reference_ = r;
  }

  /// The wheel and joint PI laws on the references in force, integrators advanced by one sample.
  const Inputs& track(const Measurements& m) noexcept {
    inputs_.voltage_right = wheel_pi_[0].step(wheel_reference_.right - m.wheel_speed_right);
    inputs_.voltage_left = wheel_pi_[1].step(wheel_reference_.left - m.wheel_speed_left);
    for (int j = 0; j < kServos; ++j)
      inputs_.servo_command[j] =
          outer_loop_ ? servo_pi_[j].step(joint_reference_[j] - m.joint_angle[j]) : joint_reference_[j];
    return inputs_;
  }

  /// Home until the switch; then the target in progress (the last one once done), then the path.
  [[nodiscard]] const Angles& setpoint() const noexcept {
    if (on_path()) return path_reference_.angles;
    if (!supervisor_.latched() || target_count_ == 0) return home_;
    return targets_[std::min(supervisor_.target_index(), target_count_ - 1)];
  }
  void select_setpoint() noexcept {
    const Angles& a = setpoint();
    const bool home = !supervisor_.latched() || target_count_ == 0;
    const Scalar gripper = on_path() ? path_reference_.gripper
                           : home    ? gripper_home_
                                     : target_gripper_[std::min(supervisor_.target_index(), target_count_ - 1)];
    joint_reference_ = {a.theta1, a.theta2, a.theta3, gripper};
  }

  kinematics::ArmKinematics<Scalar> arm_;
  kinematics::DiffDrive<Scalar> drive_;
  control::BaseController<Scalar> base_;
  control::BaseController<Scalar> base_initial_;
  control::Supervisor<Scalar> supervisor_;
  control::Supervisor<Scalar> supervisor_initial_;
  std::array<control::PiController<Scalar>, 2> wheel_pi_;
  std::array<control::PiController<Scalar>, kServos> servo_pi_;
  bool outer_loop_;
  Scalar wheel_speed_limit_;
  Scalar gripper_home_;
  std::size_t target_count_;
  std::array<Angles, kMaxArmTargets> targets_{};
  std::array<Scalar, kMaxArmTargets> target_gripper_{};
  Angles home_{};
  Joints joint_reference_{};
  kinematics::WheelSpeeds<Scalar> wheel_reference_{};
  Inputs inputs_{};
  double dt_;
  control::ArmPath<Scalar> path_{};
  bool has_path_ = false;
  double path_lead_s_ = 0.0;
  std::uint64_t path_ticks_ = 0;
  typename control::ArmPath<Scalar>::Reference path_reference_{};
  CommandState command_{};  // step(m, c)'s: the last finite command fields, the IK latch, the faults
};

}  // namespace mobarm::robot
