// SPDX-License-Identifier: BSD-3-Clause
// N closed loops at the scenario level stepped together: what MobileManipulator::step does for one
// robot, for N robots with their own scenarios.  Per robot, in scalar code, the discrete logic
// that branches: the waypoint law, the supervisor, the setpoint in force (RobotController::update
// and the setpoint in force: RobotController::update, the same object MobileManipulator runs), and
// the wheel encoders.  In vector lanes, the same laws MobileManipulator runs: the base law's twist
// (control::base_twist), eq. 5 and the curvature-keeping limiter (kinematics::wheel_speeds,
// limit_wheel_speeds_in_place), the PI loops and plants (BatchedRobot), the four-bar's elbow and
// the tool point (ArmKinematics::elbow_angle, tool_point) and its world position.  Each tick writes every robot's full Signals record, as
// MobileManipulator::step returns it.
//
//   pushes due -> measure -> per robot: update, joint references -> lanes: base laws, wheel
//   references, tool points of the arms whose servos moved -> PI laws and plants (lanes) -> per
//   robot: encoders, the record's inputs and faults
//
// What the batch shares is what BatchedRobotPlant shares (dt, the discretisation, the delays in
// samples); everything else is each robot's own, arm geometry included.  The forward kinematics
// runs in lanes when every robot has the same arm, else per robot as MobileManipulator runs it.
// Encoder wheel feedback as MobileManipulator's: the robot's laws and its supervisor read its
// encoders' estimates (BatchedRobot keeps and updates every robot's encoders).
//
// Agrees with N MobileManipulators within rounding, not bit for bit (the lanes' fused
// multiply-adds and sine): tests/robot/test_batched_manipulator.cpp bounds the difference.
// step() is noexcept and allocates nothing; configure() validates each scenario as
// MobileManipulator::create does.
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <optional>
#include <span>

#include "mobarm/core/error.hpp"
#include "mobarm/core/lanes.hpp"
#include "mobarm/kinematics/arm.hpp"
#include "mobarm/robot/batched_loops.hpp"
#include "mobarm/robot/encoder.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/robot_controller.hpp"
#include "mobarm/robot/signals.hpp"

namespace mobarm::robot {

/// N robots' closed loops at the scenario level (see the file's header).
template <typename ScalarT, int N>
class BatchedManipulator {
 public:
  /// Arithmetic type.
  using Scalar = ScalarT;
  /// The inner loops and plants.
  using Robots = BatchedRobot<Scalar, N>;
  /// One value per robot.
  using Lane = typename Robots::Lane;
  /// The per-tick record of one robot (MobileManipulator's).
  using Record = Signals<Scalar>;
  /// Each robot's controller.
  using Controller = RobotController<Scalar>;
  /// Robots per batch.
  static constexpr int kRobots = N;

  /// Takes each robot's scenario, validated as MobileManipulator::create validates it, and puts
  /// every robot at its start (reset()); the first error, with the robot in failed_robot().
  [[nodiscard]] std::optional<Error> configure(std::span<const Scenario, N> scenarios) noexcept {
    for (int i = 0; i < N; ++i) {
      failed_robot_ = i;
      const Scenario& s = scenarios[i];
      auto controller = Controller::create(s);
      if (!controller) return controller.error();
      controllers_[i] = std::move(controller).value();
      auto ticks = MobileManipulator<Scalar>::run_ticks(s);
      if (!ticks) return ticks.error();
      ticks_[i] = ticks.value();
      for (int c = 0; c < 3; ++c) mount_[c][i] = Scalar(s.robot.mount_m[c]);
      base_law_.set(i, controllers_[i]->base().law());
      drive_.set(i, controllers_[i]->drive().geometry());
      wheel_limit_[i] = Scalar(controllers_[i]->wheel_speed_limit());
      start_[i] = kinematics::Pose<Scalar>::at(Scalar(s.waypoints[0].x), Scalar(s.waypoints[0].y),
                                               Scalar(s.initial_heading_rad));
    }
    if (auto e = robots_.configure(scenarios, /*every_encoder=*/true)) {
      failed_robot_ = robots_.failed_robot();
      return e;
    }
    failed_robot_ = -1;
    const auto& arm = scenarios[0].robot.arm;
    same_arm_ = std::all_of(scenarios.begin(), scenarios.end(), [&](const Scenario& s) {
      const auto& a = s.robot.arm;
      return a.l0 == arm.l0 && a.l1 == arm.l1 && a.l2 == arm.l2 && a.l3 == arm.l3 && a.l3_inner == arm.l3_inner &&
             a.l3_outer == arm.l3_outer && a.l4 == arm.l4 && a.d5 == arm.d5 && a.h1 == arm.h1 && a.l5 == arm.l5;
    });
    dt_ = scenarios[0].robot.plant.dt;
    reset();
    return std::nullopt;
  }

  /// The robot whose scenario the last configure() refused (-1: none).
  [[nodiscard]] int failed_robot() const noexcept { return failed_robot_; }

  /// Every robot back to t = 0, as MobileManipulator::reset: at its first waypoint with its
  /// initial heading, wheels at rest, arm at home.  Precondition: configure() succeeded.
  void reset() noexcept {
    tick_ = 0;
    for (int i = 0; i < N; ++i) {
      Controller& c = *controllers_[i];
      const auto home = c.home_joints();
      robots_.reset(i, start_[i], home);
      typename Controller::Joints hold{};
      for (int j = 0; j < kServos; ++j) hold[j] = robots_.plant().servo_command_for(i, home[j]);
      c.reset(hold);
      const auto& h = c.home();
      const auto tool = c.arm().forward_joint(h.theta1, h.theta2, h.theta3_0);
      const Scalar angles[3] = {h.theta1, h.theta2, h.theta3};
      for (int k = 0; k < 3; ++k) tool_[k][i] = tool[k], fk_angles_[k][i] = angles[k];
      elbow_[i] = h.theta3_0;
      tool_faults_[i] = kFaultNone;
      records_[i] = Record{};
    }
  }

  /// One tick of every robot; each one's record is then record(i).  Returns true when any robot
  /// has raised a fault since reset().
  bool step() noexcept {
    robots_.apply_due_pushes();
    const auto& o = robots_.plant().outputs();
    const double time = static_cast<double>(tick_) * dt_;
    // Per robot: the discrete logic (waypoints, supervisor, setpoint) and what the record measures.
    for (int i = 0; i < N; ++i) {
      const PlantOutputs<Scalar> m = measurement(o, i);
      const auto& right = robots_.encoder(i, 0);
      const auto& left = robots_.encoder(i, 1);
      Controller& c = *controllers_[i];
      // Under encoder feedback the supervisor reads the encoders' estimates, as the wheel laws do.
      if (robots_.encoder_feedback(i)) {
        PlantOutputs<Scalar> sensed = m;
        sensed.wheel_speed_right = right.speed();
        sensed.wheel_speed_left = left.speed();
        c.update(sensed);
      } else {
        c.update(m);
      }
      const auto& base = c.base();
      const std::size_t goal = base.waypoint_index();
      const auto point = base.waypoint(goal);
      goal_x_[i] = point[0], goal_y_[i] = point[1], goal_heading_[i] = base.goal_heading(goal);
      drives_[i] = c.supervisor().base_should_drive() ? Scalar(1) : Scalar(0);
      const auto& joints = c.joint_reference();
      for (int j = 0; j < kServos; ++j) setpoints_.joint_reference[j][i] = joints[j];
      Record& r = records_[i];
      r.time = time;
      r.pose = {m.pose.x, m.pose.y, m.pose.theta, m.pose.heading};
      r.twist = {m.twist.v, m.twist.omega};
      r.wheel_speed = {m.wheel_speed_right, m.wheel_speed_left};
      r.wheel_angle = m.wheel_angle;
      r.encoder_count = {right.count(), left.count()};
      r.wheel_speed_estimate = {right.speed(), left.speed()};
      r.joint_reference = joints;
      r.joint_angle = m.joint_angle;
      r.mode = c.mode();
      r.waypoint = static_cast<std::uint8_t>(goal);
      r.target = static_cast<std::uint8_t>(c.supervisor().target_index());
    }
    // In lanes: the base laws' wheel references, the tool points.
    vector_pass();
    robots_.step(setpoints_);
    const auto& in = robots_.inputs();
    bool any = false;
    for (int i = 0; i < N; ++i) {
      Record& r = records_[i];
      r.wheel_reference = {setpoints_.wheel_reference_right[i], setpoints_.wheel_reference_left[i]};
      r.elbow = {controllers_[i]->elbow_reference(), elbow_[i]};
      r.tool_arm = {tool_[0][i], tool_[1][i], tool_[2][i]};
      r.tool_world = {world_[0][i], world_[1][i], world_[2][i]};
      r.wheel_voltage = {in.voltage_right[i], in.voltage_left[i]};
      for (int j = 0; j < kServos; ++j) r.servo_command[j] = in.servo_command[j][i];
      r.faults = robots_.plant().faults(i) | tool_faults_[i] | controllers_[i]->faults();
      any |= r.faults != kFaultNone;
    }
    ++tick_;
    return any;
  }

  /// Robot `i`'s record of the last tick (precondition: 0 <= i < N).
  [[nodiscard]] const Record& record(int i) const noexcept { return records_[i]; }
  /// The ticks of robot `i`'s scenario (its duration_s at dt).
  [[nodiscard]] std::int64_t run_ticks(int i) const noexcept { return ticks_[i]; }
  /// Ticks taken since reset.
  [[nodiscard]] std::int64_t tick() const noexcept { return tick_; }
  /// The tick [s].
  [[nodiscard]] double dt() const noexcept { return dt_; }
  /// Robot `i`'s controller.
  [[nodiscard]] const Controller& controller(int i) const noexcept { return *controllers_[i]; }
  /// Robot `i`'s wheel encoder of `side` (0 right, 1 left).
  [[nodiscard]] const Encoder<Scalar>& encoder(int i, int side) const noexcept { return robots_.encoder(i, side); }
  /// The inner loops and plants (the instruction level is the plants').
  [[nodiscard]] Robots& robots() noexcept { return robots_; }
  /// The inner loops and plants, read-only.
  [[nodiscard]] const Robots& robots() const noexcept { return robots_; }
  /// True when the tool points are computed in lanes (every robot has the same arm geometry).
  [[nodiscard]] bool tool_points_vectorised() const noexcept { return same_arm_; }

 private:
  [[nodiscard]] static PlantOutputs<Scalar> measurement(const typename Robots::Plant::Outputs& o, int i) noexcept {
    PlantOutputs<Scalar> m;
    m.wheel_speed_right = o.wheel_speed_right[i];
    m.wheel_speed_left = o.wheel_speed_left[i];
    m.wheel_angle = {o.wheel_angle[0][i], o.wheel_angle[1][i]};
    for (int j = 0; j < kServos; ++j) m.joint_angle[j] = o.joint_angle[j][i];
    m.pose = {o.x[i], o.y[i], o.theta[i], o.heading[i]};
    m.twist = {o.v[i], o.omega[i]};
    return m;
  }

  /// In vectors of robots: the wheel references of the base laws (zero where the supervisor holds
  /// the base), and every robot's tool point from its measured servo angles, recomputed only where
  /// they moved (as MobileManipulator: the arm is still for most of a run); where the four-bar
  /// cannot be assembled a robot keeps its last point and raises kFaultToolPointUnavailable.
  /// Then every tool point in the world.
  void vector_pass() noexcept {
    lanes::dispatch(robots_.plant().instruction_level(), [&]<int kBytes>() MOBARM_INLINE_LAMBDA {
      vector_pass_at<lanes::batch_width<Scalar>(kBytes, N)>();
    });
  }

  template <int W>
  [[gnu::always_inline]] void vector_pass_at() noexcept {
    using L = lanes::Lanes<Scalar, W>;
    static_assert(N % L::kWidth == 0, "whole vectors");
    using V = typename L::Vector;
    const auto& o = robots_.plant().outputs();
    for (int i = 0; i < N; i += L::kWidth) {
      const V x = L::load(o.x.data() + i), y = L::load(o.y.data() + i), theta = L::load(o.theta.data() + i);
      const auto drives = L::load(drives_.data() + i) != Scalar(0);
      kinematics::WheelSpeeds<V> wheels{};
      if (L::any(drives)) {
        const auto twist = control::base_twist(base_law_.template load<V>(i), L::load(goal_x_.data() + i) - x,
                                               L::load(goal_y_.data() + i) - y, theta,
                                               L::load(goal_heading_.data() + i));
        const auto g = drive_.template load<V>(i);
        wheels = kinematics::wheel_speeds(twist, g.radius_right, g.radius_left, g.half_track);
        kinematics::limit_wheel_speeds_in_place(wheels, L::load(wheel_limit_.data() + i));
        wheels.right = L::select(drives, wheels.right, L::splat(0));
        wheels.left = L::select(drives, wheels.left, L::splat(0));
      }
      L::store(setpoints_.wheel_reference_right.data() + i, wheels.right);
      L::store(setpoints_.wheel_reference_left.data() + i, wheels.left);

      const V q[3] = {L::load(o.joint_angle[0].data() + i), L::load(o.joint_angle[1].data() + i),
                      L::load(o.joint_angle[2].data() + i)};
      const V fk[3] = {L::load(fk_angles_[0].data() + i), L::load(fk_angles_[1].data() + i),
                       L::load(fk_angles_[2].data() + i)};
      const auto moved = L::either(L::either(q[0] != fk[0], q[1] != fk[1]), q[2] != fk[2]);
      if (L::any(moved)) [[unlikely]] {
        if (same_arm_) {
          const auto& arm = controllers_[0]->arm();
          const auto elbow = arm.template elbow_angle<V>(q[1], q[2]);
          const auto p = arm.template tool_point<V>(q[0], q[1], elbow.theta3_0);
          const V point[3] = {p.x, p.y, p.z};
          const auto renewed = L::both(moved, elbow.ok);
          for (int c = 0; c < 3; ++c) {
            L::store(tool_[c].data() + i, L::select(renewed, point[c], L::load(tool_[c].data() + i)));
            L::store(fk_angles_[c].data() + i, L::select(renewed, q[c], fk[c]));
          }
          L::store(elbow_.data() + i, L::select(renewed, elbow.theta3_0, L::load(elbow_.data() + i)));
          if (!L::all(L::either(renewed, L::negate(moved)))) [[unlikely]] {
            for (int k = 0; k < L::kWidth; ++k)
              if (moved[k] && !renewed[k]) tool_faults_[i + k] |= kFaultToolPointUnavailable;
          }
        } else {
          for (int k = 0; k < L::kWidth; ++k)
            if (moved[k]) measure_tool(i + k, q[0][k], q[1][k], q[2][k]);
        }
      }
      // The world point: the pose plus the chassis point (mount + tool) turned by theta.
      const kinematics::Point3<V> mount{L::load(mount_[0].data() + i), L::load(mount_[1].data() + i),
                                        L::load(mount_[2].data() + i)};
      const kinematics::Point3<V> tool{L::load(tool_[0].data() + i), L::load(tool_[1].data() + i),
                                       L::load(tool_[2].data() + i)};
      const auto world = kinematics::tool_point_in_world(x, y, theta, mount, tool);
      for (int c = 0; c < 3; ++c) L::store(world_[c].data() + i, world[c]);
    }
  }

  /// Robot i's tool point from its servo angles, as MobileManipulator::step computes it.
  void measure_tool(int i, Scalar theta1, Scalar theta2, Scalar theta3) noexcept {
    const auto& arm = controllers_[i]->arm();
    auto elbow = arm.elbow_from_servo(theta2, theta3);
    if (!elbow) {
      tool_faults_[i] |= kFaultToolPointUnavailable;
      return;
    }
    elbow_[i] = elbow.value();
    const auto tool = arm.forward_joint(theta1, theta2, elbow_[i]);
    const Scalar angles[3] = {theta1, theta2, theta3};
    for (int c = 0; c < 3; ++c) tool_[c][i] = tool[c], fk_angles_[c][i] = angles[c];
  }

  Robots robots_;
  typename Robots::Setpoints setpoints_;
  std::array<std::optional<Controller>, N> controllers_{};
  std::array<kinematics::Pose<Scalar>, N> start_{};
  std::array<std::int64_t, N> ticks_{};
  std::array<std::uint32_t, N> tool_faults_{};
  /// The tool point in the arm frame and in the world, the mount, and the servo angles the tool
  /// point was last computed from, one lane per robot.
  alignas(Robots::Plant::kLaneBytes) std::array<Lane, 3> tool_{Lane::Zero(), Lane::Zero(), Lane::Zero()};
  alignas(Robots::Plant::kLaneBytes) std::array<Lane, 3> world_{Lane::Zero(), Lane::Zero(), Lane::Zero()};
  alignas(Robots::Plant::kLaneBytes) std::array<Lane, 3> mount_{Lane::Zero(), Lane::Zero(), Lane::Zero()};
  alignas(Robots::Plant::kLaneBytes) std::array<Lane, 3> fk_angles_{Lane::Zero(), Lane::Zero(), Lane::Zero()};
  alignas(Robots::Plant::kLaneBytes) Lane elbow_ = Lane::Zero();
  /// The base laws: each robot's goal (its waypoint in progress), whether it drives, its gains
  /// and drive geometry.
  alignas(Robots::Plant::kLaneBytes) Lane goal_x_ = Lane::Zero();
  alignas(Robots::Plant::kLaneBytes) Lane goal_y_ = Lane::Zero();
  alignas(Robots::Plant::kLaneBytes) Lane goal_heading_ = Lane::Zero();
  alignas(Robots::Plant::kLaneBytes) Lane drives_ = Lane::Zero();
  lanes::Columns<control::BaseLaw, Scalar, N> base_law_;
  lanes::Columns<kinematics::DriveGeometry, Scalar, N> drive_;
  alignas(Robots::Plant::kLaneBytes) Lane wheel_limit_ = Lane::Zero();
  std::array<Record, N> records_{};
  std::int64_t tick_ = 0;
  double dt_ = 0;
  bool same_arm_ = true;
  int failed_robot_ = -1;
};

}  // namespace mobarm::robot
