#pragma once
// The composed closed loop of the paper's Fig. 12, stepped at a fixed dt (DESIGN.md, one tick):
//
//   pushes due -> measure (wheel speeds, servo angles, pose) -> base controller (v*, w*) toward
//   the current waypoint -> supervisor -> eq. 5 -> wheel-speed limit (curvature kept) -> wheel PI ->
//   voltage limit -> wheel plants;  supervisor -> arm target -> IK (precomputed) -> joint PI ->
//   servo plants (lag + 128-sample delay);  measured servo angles -> (12F) + (7)-(9) -> tool point.
//
// step() is noexcept, allocates nothing, and returns the tick's Signals (a fixed-size record).
// Everything that can be wrong with a scenario is rejected by create(): bad parameters, and every
// arm target checked with IK (an unreachable target names its index, the limit and the value).
//
// `ServoT` selects the servo realisation at compile time (no virtual call per step):
// ServoPlant<Scalar> (exact delay line, default) or ServoPlantPade<Scalar, N>.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>

#include "mobarm/control/base_controller.hpp"
#include "mobarm/control/pi_controller.hpp"
#include "mobarm/control/supervisor.hpp"
#include "mobarm/core/error.hpp"
#include "mobarm/kinematics/arm.hpp"
#include "mobarm/kinematics/diff_drive.hpp"
#include "mobarm/robot/parameters.hpp"
#include "mobarm/robot/robot_plant.hpp"
#include "mobarm/robot/scenario.hpp"

namespace mobarm::robot {

/// One tick of the closed loop.  Wheel pairs are (right, left); joints are (theta1, theta2,
/// theta3, gripper) servo angles.
template <typename Scalar>
struct Signals {
  double time_s = 0.0;
  Scalar x = 0, y = 0;          ///< base position [m]
  Scalar theta = 0;             ///< heading wrapped to (-pi, pi] [rad]
  Scalar heading = 0;           ///< heading, continuous [rad]
  Scalar v = 0, omega = 0;      ///< body twist, mean over the previous step [m/s], [rad/s]
  std::array<Scalar, 2> wheel_reference{};  ///< [rad/s]
  std::array<Scalar, 2> wheel_speed{};      ///< [rad/s]
  std::array<Scalar, 2> wheel_voltage{};    ///< [V]
  std::array<Scalar, kServos> joint_reference{};  ///< [rad]
  std::array<Scalar, kServos> joint_angle{};      ///< [rad]
  std::array<Scalar, kServos> servo_command{};    ///< servo plant input
  Scalar elbow_reference = 0;   ///< theta3_0 of the setpoint [rad]
  Scalar elbow = 0;             ///< theta3_0 from the measured servo angles (12F) [rad]
  std::array<Scalar, 3> tool_arm{};    ///< tool point, arm frame [m]
  std::array<Scalar, 3> tool_world{};  ///< tool point, world frame [m]
  control::Mode mode = control::Mode::kDriving;
  std::uint8_t waypoint_index = 0;  ///< waypoint being steered to
  std::uint8_t target_index = 0;    ///< arm target in progress (== count when done)
  std::uint32_t faults = kFaultNone;  ///< Fault bits raised so far
};

/// `PlantT` is RobotPlant (the fixed-step core) unless a verification substitutes a plant with the
/// same interface (verify::SampledDataPlant integrates the continuous plants with SUNDIALS).
template <typename ScalarT, class ServoT = ServoPlant<ScalarT>, class PlantT = RobotPlant<ScalarT, ServoT>>
class MobileManipulator {
 public:
  using Scalar = ScalarT;
  using Plant = PlantT;
  using Pose = kinematics::Pose<Scalar>;
  using Angles = kinematics::ArmAngles<Scalar>;
  using Record = Signals<Scalar>;

  /// The plant parameters in force: reading (a) runs the servo at unit gain.
  [[nodiscard]] static RobotPlantParameters plant_parameters(const Scenario& s) noexcept {
    RobotPlantParameters p = s.robot.plant;
    if (s.robot.servo_reading == ServoReading::kUnitGain) p.servo.gain = 1.0;
    return p;
  }

  [[nodiscard]] static Expected<MobileManipulator> create(const Scenario& s) noexcept {
    if (auto e = s.validate()) return *e;
    auto plant = Plant::create(plant_parameters(s));
    if (!plant) return plant.error();
    return create(s, std::move(plant).value());
  }

  /// With a plant built by the caller (from plant_parameters(s)).
  [[nodiscard]] static Expected<MobileManipulator> create(const Scenario& s, Plant plant) noexcept {
    if (auto e = s.validate()) return *e;
    auto arm = kinematics::ArmKinematics<Scalar>::create(s.robot.arm);
    if (!arm) return arm.error();
    auto base = control::BaseController<Scalar>::create(s.robot.base, s.waypoints);
    if (!base) return base.error();
    auto supervisor = control::Supervisor<Scalar>::create(s.robot.supervisor, s.robot.plant.dt, s.arm_targets.size());
    if (!supervisor) return supervisor.error();
    auto wheel_gains = s.robot.wheel_pi_gains();
    if (!wheel_gains) return wheel_gains.error();
    auto servo_gains = s.robot.servo_pi_gains();
    if (!servo_gains) return servo_gains.error();
    const double u_max = s.robot.voltage_limit_v;
    auto wheel_pi = control::PiController<Scalar>::create({wheel_gains.value(), s.robot.plant.dt, -u_max, u_max});
    if (!wheel_pi) return wheel_pi.error();
    auto servo_pi = control::PiController<Scalar>::create({servo_gains.value(), s.robot.plant.dt});
    if (!servo_pi) return servo_pi.error();

    MobileManipulator m(s, std::move(plant), arm.value(), base.value(), supervisor.value(), wheel_pi.value(),
                        servo_pi.value());
    // Every target must be reachable: the setpoints are the IK of each, computed once here.
    static constexpr const char* kTargetNames[kMaxArmTargets] = {
        "arm_targets[0]", "arm_targets[1]", "arm_targets[2]",  "arm_targets[3]",  "arm_targets[4]",  "arm_targets[5]",
        "arm_targets[6]", "arm_targets[7]", "arm_targets[8]",  "arm_targets[9]",  "arm_targets[10]", "arm_targets[11]",
        "arm_targets[12]", "arm_targets[13]", "arm_targets[14]", "arm_targets[15]"};
    for (std::size_t i = 0; i < s.arm_targets.size(); ++i) {
      const ArmTarget& t = s.arm_targets[i];
      auto q = m.arm_.inverse(Eigen::Matrix<Scalar, 3, 1>(Scalar(t.x), Scalar(t.y), Scalar(t.z)));
      if (!q) {
        Error e = q.error();
        e.parameter = kTargetNames[i];
        return e;
      }
      m.targets_[i] = q.value();
      m.target_gripper_[i] = Scalar(std::isnan(t.gripper_rad) ? s.robot.gripper_home_rad : t.gripper_rad);
    }
    // The home pose as servo angles (validated with the arm parameters).
    const auto& home = s.robot.arm.home;
    m.home_.theta1 = Scalar(home[0]);
    m.home_.theta2 = Scalar(home[1]);
    m.home_.theta3_0 = Scalar(home[2]);
    m.home_.theta3 = m.arm_.servo_from_elbow(m.home_.theta2, m.home_.theta3_0).value();
    m.reset();
    return Expected<MobileManipulator>(std::move(m));
  }
#if MOBARM_HAS_EXCEPTIONS
  explicit MobileManipulator(const Scenario& s) : MobileManipulator(value_or_throw(create(s))) {}
#endif

  /// Back to t = 0: base at the first waypoint with the initial heading, wheels at rest, arm at home.
  void reset() noexcept {
    tick_ = 0;
    next_push_ = 0;
    const Pose start = Pose::at(Scalar(waypoints_[0].x), Scalar(waypoints_[0].y), initial_heading_);
    const std::array<Scalar, kServos> angles{home_.theta1, home_.theta2, home_.theta3, gripper_home_};
    plant_.reset(start, angles);
    base_ = base_initial_;
    supervisor_ = supervisor_initial_;
    for (auto& pi : wheel_pi_) pi.reset();
    for (int j = 0; j < kServos; ++j) servo_pi_[j].hold(plant_.servo_command_for(j, angles[j]));
    faults_ = kFaultNone;
    last_tool_ = arm_.forward_joint(home_.theta1, home_.theta2, home_.theta3_0);
    last_elbow_ = home_.theta3_0;
    fk_angles_ = {home_.theta1, home_.theta2, home_.theta3};
    record_ = Record{};
  }

  /// One tick.  Returns the record of this tick (valid until the next call).
  const Record& step() noexcept {
    while (next_push_ < push_count_ && push_ticks_[next_push_] <= tick_) {
      plant_.push(push_dx_[next_push_], push_dy_[next_push_]);
      ++next_push_;
    }
    const auto& meas = plant_.outputs();
    const Pose& pose = meas.pose;

    // Base: the controller runs while the supervisor lets the base drive; it also tells arrival.
    kinematics::BodyTwist<Scalar> command{};
    const bool was_driving = supervisor_.base_should_drive();
    if (was_driving) command = base_.command(pose);
    const Angles& setpoint = current_setpoint();
    Scalar peak_joint_error = 0;
    const std::array<Scalar, kServos> reference{setpoint.theta1, setpoint.theta2, setpoint.theta3,
                                                current_gripper()};
    for (int j = 0; j < kServos; ++j)
      peak_joint_error = std::max(peak_joint_error, std::abs(reference[j] - meas.joint_angle[j]));
    const Scalar distance = base_.distance_to_final(pose);
    const control::Mode mode = supervisor_.update(
        {was_driving ? base_.arrived() : distance < base_.final_accept_radius(),
         std::max(std::abs(meas.wheel_speed_right), std::abs(meas.wheel_speed_left)), distance,
         base_.final_accept_radius(), peak_joint_error});
    if (!supervisor_.base_should_drive()) command = {};

    // Wheels: eq. 5, limit (curvature kept), PI, voltage limit.
    const auto limited = kinematics::limit_wheel_speeds(plant_.drive().wheel_speeds(command), wheel_speed_limit_);
    typename Plant::Inputs in;
    in.voltage_right = wheel_pi_[0].step(limited.speeds.right - meas.wheel_speed_right);
    in.voltage_left = wheel_pi_[1].step(limited.speeds.left - meas.wheel_speed_left);

    // Joints: the setpoint of this tick (it may have advanced in update()).
    const Angles& target = current_setpoint();
    const std::array<Scalar, kServos> joint_ref{target.theta1, target.theta2, target.theta3, current_gripper()};
    for (int j = 0; j < kServos; ++j)
      in.servo_command[j] = outer_loop_ ? servo_pi_[j].step(joint_ref[j] - meas.joint_angle[j]) : joint_ref[j];

    // The tool point from what the servos measure now; recomputed only when they moved (the arm is
    // still for most of a run, and FK costs half a dozen transcendental calls).
    const std::array<Scalar, 3> servo_angles{meas.joint_angle[0], meas.joint_angle[1], meas.joint_angle[2]};
    if (servo_angles != fk_angles_) {
      auto elbow = arm_.elbow_from_servo(servo_angles[1], servo_angles[2]);
      if (elbow) {
        last_elbow_ = elbow.value();
        last_tool_ = arm_.forward_joint(servo_angles[0], servo_angles[1], last_elbow_);
        fk_angles_ = servo_angles;
      } else {
        faults_ |= kFaultToolPointUnavailable;
      }
    }
    const Eigen::Matrix<Scalar, 3, 1> world = kinematics::tool_in_world(pose, mount_, last_tool_);

    Record& r = record_;
    r.time_s = static_cast<double>(tick_) * dt_;
    r.x = pose.x;
    r.y = pose.y;
    r.theta = pose.theta;
    r.heading = pose.heading;
    r.v = meas.twist.v;
    r.omega = meas.twist.omega;
    r.wheel_reference = {limited.speeds.right, limited.speeds.left};
    r.wheel_speed = {meas.wheel_speed_right, meas.wheel_speed_left};
    r.wheel_voltage = {in.voltage_right, in.voltage_left};
    r.joint_reference = joint_ref;
    r.joint_angle = meas.joint_angle;
    r.servo_command = in.servo_command;
    r.elbow_reference = target.theta3_0;
    r.elbow = last_elbow_;
    r.tool_arm = {last_tool_.x(), last_tool_.y(), last_tool_.z()};
    r.tool_world = {world.x(), world.y(), world.z()};
    r.mode = mode;
    r.waypoint_index = static_cast<std::uint8_t>(base_.waypoint_index());
    r.target_index = static_cast<std::uint8_t>(supervisor_.target_index());

    faults_ |= plant_.step(in);
    r.faults = faults_;
    ++tick_;
    return r;
  }

  /// Steps round(duration_s / dt) ticks, handing each tick's record to `sink` (a Recorder, or any
  /// callable taking `const Record&`).
  template <class Sink>
  void run(double duration_s, Sink&& sink) noexcept {
    const auto ticks = static_cast<std::int64_t>(std::llround(duration_s / dt_));
    for (std::int64_t k = 0; k < ticks; ++k) sink(step());
  }

  [[nodiscard]] const Record& last() const noexcept { return record_; }
  [[nodiscard]] std::int64_t tick() const noexcept { return tick_; }
  [[nodiscard]] double time_s() const noexcept { return static_cast<double>(tick_) * dt_; }
  [[nodiscard]] double dt() const noexcept { return dt_; }
  [[nodiscard]] const Plant& plant() const noexcept { return plant_; }
  [[nodiscard]] const control::Supervisor<Scalar>& supervisor() const noexcept { return supervisor_; }
  [[nodiscard]] const kinematics::ArmKinematics<Scalar>& arm() const noexcept { return arm_; }
  [[nodiscard]] const Angles& target_setpoint(std::size_t i) const noexcept { return targets_[i]; }
  [[nodiscard]] const Angles& home() const noexcept { return home_; }
  [[nodiscard]] std::size_t target_count() const noexcept { return target_count_; }
  [[nodiscard]] const control::PiController<Scalar>& wheel_controller(int side) const noexcept {
    return wheel_pi_[side];
  }
  [[nodiscard]] const control::PiController<Scalar>& joint_controller(int joint) const noexcept {
    return servo_pi_[joint];
  }
  [[nodiscard]] double wheel_speed_limit() const noexcept { return static_cast<double>(wheel_speed_limit_); }

 private:
  MobileManipulator(const Scenario& s, Plant&& plant, const kinematics::ArmKinematics<Scalar>& arm,
                    const control::BaseController<Scalar>& base, const control::Supervisor<Scalar>& supervisor,
                    const control::PiController<Scalar>& wheel_pi, const control::PiController<Scalar>& servo_pi) noexcept
      : dt_(s.robot.plant.dt),
        plant_(std::move(plant)),
        arm_(arm),
        base_(base),
        base_initial_(base),
        supervisor_(supervisor),
        supervisor_initial_(supervisor),
        wheel_pi_{wheel_pi, wheel_pi},
        servo_pi_{servo_pi, servo_pi, servo_pi, servo_pi},
        outer_loop_(s.robot.servo_reading == ServoReading::kOuterLoop),
        wheel_speed_limit_(static_cast<Scalar>(s.robot.wheel_speed_limit())),
        mount_(Scalar(s.robot.mount_m[0]), Scalar(s.robot.mount_m[1]), Scalar(s.robot.mount_m[2])),
        gripper_home_(Scalar(s.robot.gripper_home_rad)),
        initial_heading_(Scalar(s.initial_heading_rad)),
        waypoints_(s.waypoints),
        target_count_(s.arm_targets.size()) {
    // Pushes in time order, as tick indices, so that step() compares integers.
    std::array<Push, kMaxPushes> sorted{};
    std::copy(s.pushes.begin(), s.pushes.end(), sorted.begin());
    std::sort(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(s.pushes.size()),
              [](const Push& a, const Push& b) { return a.time_s < b.time_s; });
    push_count_ = s.pushes.size();
    for (std::size_t i = 0; i < push_count_; ++i) {
      push_ticks_[i] = std::llround(sorted[i].time_s / dt_);
      push_dx_[i] = Scalar(sorted[i].dx_m);
      push_dy_[i] = Scalar(sorted[i].dy_m);
    }
  }

  /// Home until the switch; then the target in progress (the last one once done).
  [[nodiscard]] const Angles& current_setpoint() const noexcept {
    if (!supervisor_.latched() || target_count_ == 0) return home_;
    return targets_[std::min(supervisor_.target_index(), target_count_ - 1)];
  }
  [[nodiscard]] Scalar current_gripper() const noexcept {
    if (!supervisor_.latched() || target_count_ == 0) return gripper_home_;
    return target_gripper_[std::min(supervisor_.target_index(), target_count_ - 1)];
  }

  double dt_;
  Plant plant_;
  kinematics::ArmKinematics<Scalar> arm_;
  control::BaseController<Scalar> base_;
  control::BaseController<Scalar> base_initial_;
  control::Supervisor<Scalar> supervisor_;
  control::Supervisor<Scalar> supervisor_initial_;
  std::array<control::PiController<Scalar>, 2> wheel_pi_;
  std::array<control::PiController<Scalar>, kServos> servo_pi_;
  bool outer_loop_;
  Scalar wheel_speed_limit_;
  Eigen::Matrix<Scalar, 3, 1> mount_;
  Scalar gripper_home_;
  Scalar initial_heading_;
  control::WaypointList waypoints_;
  std::size_t target_count_;
  std::array<Angles, kMaxArmTargets> targets_{};
  std::array<Scalar, kMaxArmTargets> target_gripper_{};
  Angles home_{};
  std::array<std::int64_t, kMaxPushes> push_ticks_{};
  std::array<Scalar, kMaxPushes> push_dx_{};
  std::array<Scalar, kMaxPushes> push_dy_{};
  std::size_t push_count_ = 0;
  std::size_t next_push_ = 0;
  std::int64_t tick_ = 0;
  std::uint32_t faults_ = kFaultNone;
  Eigen::Matrix<Scalar, 3, 1> last_tool_ = Eigen::Matrix<Scalar, 3, 1>::Zero();
  Scalar last_elbow_ = 0;
  std::array<Scalar, 3> fk_angles_{};  // servo angles last_tool_ was computed from
  Record record_{};
};

}  // namespace mobarm::robot
