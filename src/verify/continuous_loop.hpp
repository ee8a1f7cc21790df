#pragma once
// The fully continuous closed loop of verification 2 and 3 (private to src/verify).
//
// Continuous PI controllers (u = Kc e + I, I' = Kc/Ti e, conditional integration at a clamp), the
// servos as lag + order-N Padé (robot::servo_pade_model), the wheels, the unicycle pose.  Every
// right-hand side comes from the model headers.  The discrete logic -- waypoint acceptance, the
// supervisor's modes and timers, the pushes -- is evaluated on the sample grid with the core's own
// BaseController and Supervisor; when it changes something the integrator restarts.  With
// `exact_switch`, CVODE root functions on |phi| - epsilon_w and on the final accept radius place the
// braking and switch instants exactly instead of on the grid.

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <optional>
#include <vector>

#include "mobarm/control/base_controller.hpp"
#include "mobarm/control/supervisor.hpp"
#include "mobarm/kinematics/arm.hpp"
#include "mobarm/kinematics/diff_drive.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/servo_plant.hpp"
#include "mobarm/robot/wheel_plant.hpp"
#include "mobarm/verify/integrator.hpp"

namespace mobarm::verify::detail {

template <int PadeOrder>
class ContinuousLoop {
 public:
  static constexpr int kServoStates = 1 + PadeOrder;
  enum : std::size_t {
    kWheel = 0,            // 2 x 2
    kWheelIntegral = 4,    // 2
    kX = 6, kY = 7, kHeading = 8,
    kServo = 9,            // 4 x kServoStates
    kServoIntegral = 9 + 4 * kServoStates,  // 4
    kSize = 13 + 4 * kServoStates,
  };

  struct Sample {
    double t;
    robot::Signals<double> signals;  // the probes' fields only
  };

  ContinuousLoop(const robot::Scenario& s, Method method, Tolerances tol, bool exact_switch)
      : scenario_(s),
        dt_(s.robot.plant.dt),
        wheel_(value_or_throw(robot::wheel_plant_model(s.robot.plant.wheel))),
        servo_(value_or_throw(robot::servo_pade_model<PadeOrder>(plant_parameters().servo))),
        drive_(value_or_throw(kinematics::DiffDrive<double>::create(s.robot.plant.drive))),
        arm_(value_or_throw(kinematics::ArmKinematics<double>::create(s.robot.arm))),
        base_(value_or_throw(control::BaseController<double>::create(s.robot.base, s.waypoints))),
        supervisor_(value_or_throw(control::Supervisor<double>::create(s.robot.supervisor, dt_, s.arm_targets.size()))),
        wheel_gains_(value_or_throw(s.robot.wheel_pi_gains())),
        servo_gains_(value_or_throw(s.robot.servo_pi_gains())),
        u_max_(s.robot.voltage_limit_v),
        wheel_limit_(s.robot.wheel_speed_limit()),
        outer_loop_(s.robot.servo_reading == robot::ServoReading::kOuterLoop),
        exact_switch_(exact_switch),
        integrator_(method, kSize, [this](double, const double* y, double* dy) { rhs(y, dy); }, tol,
                    exact_switch ? 3 : 0,
                    [this](double, const double* y, double* g) { roots(y, g); }) {
    // Setpoints: home, then the IK of each target (the same as the core computes).
    const auto& home = s.robot.arm.home;
    home_ = {home[0], home[1], value_or_throw(arm_.servo_from_elbow(home[1], home[2])), s.robot.gripper_home_rad};
    for (const auto& t : s.arm_targets) {
      const auto q = value_or_throw(arm_.inverse({t.x, t.y, t.z}));
      targets_.push_back({q.theta1, q.theta2, q.theta3, std::isnan(t.gripper_rad) ? s.robot.gripper_home_rad : t.gripper_rad});
    }
    y_.fill(0.0);
    y_[kX] = s.waypoints[0].x;
    y_[kY] = s.waypoints[0].y;
    y_[kHeading] = s.initial_heading_rad;
    // Servos at rest at home: lag and Padé at their steady state, integrators holding the command.
    const Eigen::Matrix<double, kServoStates, 1> unit =
        -servo_.a.partialPivLu().solve(servo_.b);  // x = -A^-1 B u for u = 1
    const double gain = (servo_.c * unit)(0);
    for (int j = 0; j < robot::kServos; ++j) {
      const double command = home_[j] / gain;
      for (int i = 0; i < kServoStates; ++i) y_[kServo + j * kServoStates + i] = unit(i) * command;
      y_[kServoIntegral + j] = command;
    }
    setpoint_ = home_;
    pushes_.assign(s.pushes.begin(), s.pushes.end());
    std::sort(pushes_.begin(), pushes_.end(), [](const robot::Push& a, const robot::Push& b) { return a.time_s < b.time_s; });
    integrator_.reset(0.0, y_.data());
  }

  /// Integrates to `horizon_s`, calling `sample(t, signals)` every `every_s` (a multiple of dt).
  /// Returns the switch time (NaN if none).
  template <class Sink>
  double run(double horizon_s, double every_s, Sink&& sample) {
    const auto ticks = std::llround(horizon_s / dt_);
    const auto every = std::max<long long>(1, std::llround(every_s / dt_));
    double switch_time = std::numeric_limits<double>::quiet_NaN();
    for (long long k = 0; k <= ticks; ++k) {
      const double t = static_cast<double>(k) * dt_;
      logic(t, switch_time);
      if (k % every == 0) sample(t, signals(t));
      if (k == ticks) break;
      const double next = static_cast<double>(k + 1) * dt_;
      double reached = t;
      while (reached < next) {
        const auto a = integrator_.advance(next, y_.data());
        reached = a.t;
        if (a.root) on_root(reached, switch_time);
      }
    }
    return switch_time;
  }

  [[nodiscard]] IntegratorStats stats() const { return integrator_.stats(); }

 private:
  [[nodiscard]] robot::RobotPlantParameters plant_parameters() const {
    return robot::MobileManipulator<double>::plant_parameters(scenario_);
  }
  [[nodiscard]] kinematics::Pose<double> pose(const double* y) const noexcept {
    return kinematics::Pose<double>::at(y[kX], y[kY], y[kHeading]);
  }
  [[nodiscard]] double wheel_speed(const double* y, int side) const noexcept {
    return wheel_.c(0, 0) * y[kWheel + 2 * side] + wheel_.c(0, 1) * y[kWheel + 2 * side + 1];
  }
  [[nodiscard]] double joint_angle(const double* y, int j) const noexcept {
    double a = 0;
    for (int i = 0; i < kServoStates; ++i) a += servo_.c(0, i) * y[kServo + j * kServoStates + i];
    return a;
  }

  void rhs(const double* y, double* dy) const noexcept {
    const auto q = pose(y);
    const kinematics::BodyTwist<double> command = driving_ ? base_.twist_toward(q) : kinematics::BodyTwist<double>{};
    const auto limited = kinematics::limit_wheel_speeds(drive_.wheel_speeds(command), wheel_limit_);
    const double reference[2] = {limited.speeds.right, limited.speeds.left};
    double speed[2];
    for (int side = 0; side < 2; ++side) {
      speed[side] = wheel_speed(y, side);
      const double e = reference[side] - speed[side];
      const double raw = wheel_gains_.kc * e + y[kWheelIntegral + side];
      const double u = std::clamp(raw, -u_max_, u_max_);
      const bool deeper = (raw > u_max_ && e > 0) || (raw < -u_max_ && e < 0);
      dy[kWheelIntegral + side] = deeper ? 0.0 : wheel_gains_.kc / wheel_gains_.ti_s * e;
      const Eigen::Vector2d x(y[kWheel + 2 * side], y[kWheel + 2 * side + 1]);
      const Eigen::Vector2d dx = wheel_.derivative(x, Eigen::Matrix<double, 1, 1>(u));
      dy[kWheel + 2 * side] = dx(0);
      dy[kWheel + 2 * side + 1] = dx(1);
    }
    const Eigen::Vector3d dq = kinematics::pose_derivative(q, drive_.twist({speed[0], speed[1]}));
    dy[kX] = dq(0);
    dy[kY] = dq(1);
    dy[kHeading] = dq(2);
    for (int j = 0; j < robot::kServos; ++j) {
      const double e = setpoint_[j] - joint_angle(y, j);
      const double u = outer_loop_ ? servo_gains_.kc * e + y[kServoIntegral + j] : setpoint_[j];
      dy[kServoIntegral + j] = outer_loop_ ? servo_gains_.kc / servo_gains_.ti_s * e : 0.0;
      Eigen::Map<const Eigen::Matrix<double, kServoStates, 1>> z(y + kServo + j * kServoStates);
      Eigen::Map<Eigen::Matrix<double, kServoStates, 1>> dz(dy + kServo + j * kServoStates);
      dz = servo_.derivative(z, Eigen::Matrix<double, 1, 1>(u));
    }
  }

  /// The switch condition's pieces as roots (exact_switch only).
  void roots(const double* y, double* g) const noexcept {
    const double eps = scenario_.robot.supervisor.wheel_still_rad_s;
    g[0] = base_.distance_to_final(pose(y)) - base_.final_accept_radius();
    g[1] = wheel_speed(y, 0) * wheel_speed(y, 0) - eps * eps;
    g[2] = wheel_speed(y, 1) * wheel_speed(y, 1) - eps * eps;
  }

  void on_root(double t, double& switch_time) {
    if (!std::isnan(switch_time)) return;
    const auto q = pose(y_.data());
    const bool at_last = base_.waypoint_index() + 1 == scenario_.waypoints.size();
    if (driving_ && at_last && base_.distance_to_final(q) <= base_.final_accept_radius() * (1 + 1e-12)) {
      driving_ = false;  // braking
      braking_ = true;
      integrator_.reset(t, y_.data());
    }
    const double eps = scenario_.robot.supervisor.wheel_still_rad_s;
    if (braking_ && std::abs(wheel_speed(y_.data(), 0)) <= eps * (1 + 1e-9) &&
        std::abs(wheel_speed(y_.data(), 1)) <= eps * (1 + 1e-9)) {
      switch_time = t;
    }
  }

  /// The discrete logic at a grid point.
  void logic(double t, double& switch_time) {
    bool changed = false;
    while (next_push_ < pushes_.size() && std::llround(pushes_[next_push_].time_s / dt_) <= std::llround(t / dt_)) {
      y_[kX] += pushes_[next_push_].dx_m;
      y_[kY] += pushes_[next_push_].dy_m;
      ++next_push_;
      changed = true;
    }
    const auto q = pose(y_.data());
    if (exact_switch_) {
      // Braking and the switch come from the roots; the waypoint sequence from the grid.
      const std::size_t before = base_.waypoint_index();
      if (driving_) base_.advance(q);
      changed = changed || base_.waypoint_index() != before;
      if (changed) integrator_.reset(t, y_.data());
      (void)switch_time;
      return;
    }
    const std::size_t before = base_.waypoint_index();
    const bool drove = supervisor_.base_should_drive();
    if (drove) base_.advance(q);
    double peak_error = 0;
    for (int j = 0; j < robot::kServos; ++j) peak_error = std::max(peak_error, std::abs(setpoint_[j] - joint_angle(y_.data(), j)));
    const double distance = base_.distance_to_final(q);
    const auto mode_before = supervisor_.mode();
    const auto target_before = supervisor_.target_index();
    supervisor_.update({drove ? base_.arrived() : distance < base_.final_accept_radius(),
                        std::max(std::abs(wheel_speed(y_.data(), 0)), std::abs(wheel_speed(y_.data(), 1))), distance,
                        base_.final_accept_radius(), peak_error});
    if (supervisor_.mode() == control::Mode::kArm && std::isnan(switch_time)) switch_time = t;
    driving_ = supervisor_.base_should_drive();
    if (supervisor_.latched() && !targets_.empty())
      setpoint_ = targets_[std::min(supervisor_.target_index(), targets_.size() - 1)];
    changed = changed || base_.waypoint_index() != before || supervisor_.mode() != mode_before ||
              supervisor_.target_index() != target_before;
    if (changed) integrator_.reset(t, y_.data());
  }

  [[nodiscard]] robot::Signals<double> signals(double t) const {
    robot::Signals<double> r;
    r.time_s = t;
    const auto q = pose(y_.data());
    r.x = q.x;
    r.y = q.y;
    r.theta = q.theta;
    r.heading = q.heading;
    const auto command = driving_ ? base_.twist_toward(q) : kinematics::BodyTwist<double>{};
    const auto limited = kinematics::limit_wheel_speeds(drive_.wheel_speeds(command), wheel_limit_);
    const double reference[2] = {limited.speeds.right, limited.speeds.left};
    for (int side = 0; side < 2; ++side) {
      r.wheel_speed[side] = wheel_speed(y_.data(), side);
      const double e = reference[side] - r.wheel_speed[side];
      r.wheel_voltage[side] = std::clamp(wheel_gains_.kc * e + y_[kWheelIntegral + side], -u_max_, u_max_);
    }
    for (int j = 0; j < robot::kServos; ++j) r.joint_angle[j] = joint_angle(y_.data(), j);
    const auto tool = arm_.forward(r.joint_angle[0], r.joint_angle[1], r.joint_angle[2]);
    if (tool) r.tool_arm = {tool.value().x(), tool.value().y(), tool.value().z()};
    return r;
  }

  const robot::Scenario& scenario_;
  double dt_;
  lti::StateSpace<2, 1, 1> wheel_;
  lti::StateSpace<kServoStates, 1, 1> servo_;
  kinematics::DiffDrive<double> drive_;
  kinematics::ArmKinematics<double> arm_;
  control::BaseController<double> base_;
  control::Supervisor<double> supervisor_;
  control::PiGains wheel_gains_, servo_gains_;
  double u_max_, wheel_limit_;
  bool outer_loop_, exact_switch_;
  bool driving_ = true, braking_ = false;
  std::array<double, robot::kServos> home_{}, setpoint_{};
  std::vector<std::array<double, robot::kServos>> targets_;
  std::vector<robot::Push> pushes_;
  std::size_t next_push_ = 0;
  std::array<double, kSize> y_{};
  Integrator integrator_;
};

}  // namespace mobarm::verify::detail
