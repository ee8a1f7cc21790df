// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The fully continuous closed loop of verifications 2 and 3 (private to src/verify).
//
// The plants as one ODE -- the wheels, the unicycle pose, the servos as lag + order-N Padé
// (robot::servo_pade_model) -- closed by the core's own RobotController: its laws, evaluated as a
// pure function of the state (RobotController::evaluate), give the plant inputs and the PI
// integrators' rates inside the right-hand side; its discrete logic (RobotController::update:
// waypoints, supervisor, setpoints) runs on the sample grid, and the pushes come from the core's
// PushSchedule.  When the logic changes something, the integrator restarts.  With `exact_switch`,
// CVODE root functions on the final accept radius and on |phi| - epsilon_w also run the logic at
// the crossing instants, so the braking and switch instants are located exactly instead of on the
// grid.  Nothing here is a second copy of a control law.

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "mobarm/kinematics/diff_drive.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/push_schedule.hpp"
#include "mobarm/robot/robot_controller.hpp"
#include "mobarm/robot/servo_plant.hpp"
#include "mobarm/robot/signals.hpp"
#include "mobarm/robot/wheel_plant.hpp"
#include "mobarm/verify/integrator.hpp"

namespace mobarm::verify::detail {

template <int PadeOrder>
class ContinuousLoop {
 public:
  using Controller = robot::RobotController<double>;
  static constexpr int kServoStates = 1 + PadeOrder;
  enum : std::size_t {
    kWheel = 0,  // 2 x 2
    kX = 4,
    kY = 5,
    kHeading = 6,
    kServo = 7,                        // 4 x kServoStates
    kIntegral = 7 + 4 * kServoStates,  // the controller's integrators, in its order
    kSize = kIntegral + Controller::kIntegrals,
  };

  ContinuousLoop(const robot::Scenario& s, Method method, Tolerances tol, bool exact_switch)
      : dt_(s.robot.plant.dt),
        wheel_still_(s.robot.supervisor.wheel_still_rad_s),
        wheel_(value_or_throw(robot::wheel_plant_model(s.robot.plant.wheel))),
        servo_(value_or_throw(
            robot::servo_pade_model<PadeOrder>(robot::MobileManipulator<double>::plant_parameters(s).servo))),
        drive_(value_or_throw(kinematics::DiffDrive<double>::create(s.robot.plant.drive))),
        controller_(value_or_throw(Controller::create(s))),
        pushes_(value_or_throw(robot::PushSchedule<double>::create(s.pushes, dt_))),
        integrator_(
            method, kSize, [this](double, const double* y, double* dy) { rhs(y, dy); }, tol, exact_switch ? 3 : 0,
            [this](double, const double* y, double* g) { roots(y, g); }) {
    y_.fill(0.0);
    y_[kX] = s.waypoints[0].x;
    y_[kY] = s.waypoints[0].y;
    y_[kHeading] = s.initial_heading_rad;
    // Servos at rest at home: lag and Padé at their steady state, the joint integrators holding
    // the steady command (what MobileManipulator::reset does with the discrete plant).
    const Eigen::Matrix<double, kServoStates, 1> unit = -servo_.a.partialPivLu().solve(servo_.b);  // u = 1
    const double gain = (servo_.c * unit)(0);
    const auto home = controller_.home_joints();
    Controller::Joints hold{};
    for (int j = 0; j < robot::kServos; ++j) {
      hold[j] = home[j] / gain;
      for (int i = 0; i < kServoStates; ++i) y_[kServo + j * kServoStates + i] = unit(i) * hold[j];
    }
    controller_.reset(hold);
    const auto integrals = controller_.integrals();
    std::copy(integrals.begin(), integrals.end(), y_.begin() + kIntegral);
    restart(0.0);
  }

  /// Integrates to `horizon_s`, calling `sample(signals)` every `every_s` (a multiple of dt).
  /// Returns the switch time (NaN if none).  Throws std::runtime_error if SUNDIALS fails.
  /// `at_sample(k)` is called before each sample (where a caller may stop the run by throwing).
  template <class Sink, class AtSample>
  double run(double horizon_s, double every_s, Sink&& sample, AtSample&& at_sample) {
    const auto ticks = std::llround(horizon_s / dt_);
    const auto every = std::max<long long>(1, std::llround(every_s / dt_));
    for (long long k = 0; k <= ticks; ++k) {
      at_sample(k);
      const double t = static_cast<double>(k) * dt_;
      const bool pushed = pushes_.apply_due(k, [this](double dx, double dy) { y_[kX] += dx, y_[kY] += dy; });
      if (logic(t) || pushed) restart(t);
      if (k % every == 0) sample(signals(t));
      if (k == ticks) break;
      const double next = static_cast<double>(k + 1) * dt_;
      double reached = t;
      while (reached < next) {
        const auto a = advance(next);
        reached = a.t;
        if (!a.root) continue;
        // Just past the crossing, so that the supervisor's strict comparisons see it; 1e-10 s is
        // above CVODE's root tolerance and 1e-6 of a sample.
        // CVODE has stepped beyond the root internally: restart from it.
        const double past = std::min(next, reached + 1e-10);
        restart(reached);
        while (reached < past) reached = advance(past).t;
        if (logic(reached)) restart(reached);
      }
    }
    return switch_time_;
  }

  [[nodiscard]] IntegratorStats stats() const { return integrator_.stats(); }

 private:
  Integrator::Advance advance(double t) {
    const auto a = integrator_.advance(t, y_.data());
    if (!a.ok) throw std::runtime_error(integrator_.failure());
    return a;
  }
  void restart(double t) {
    if (!integrator_.reset(t, y_.data())) throw std::runtime_error(integrator_.failure());
  }

  [[nodiscard]] double wheel_speed(const double* y, int side) const noexcept {
    return wheel_.c(0, 0) * y[kWheel + 2 * side] + wheel_.c(0, 1) * y[kWheel + 2 * side + 1];
  }
  [[nodiscard]] Controller::Measurements measurements(const double* y) const noexcept {
    Controller::Measurements m;
    m.wheel_speed_right = wheel_speed(y, 0);
    m.wheel_speed_left = wheel_speed(y, 1);
    for (int j = 0; j < robot::kServos; ++j) {
      double a = 0;
      for (int i = 0; i < kServoStates; ++i) a += servo_.c(0, i) * y[kServo + j * kServoStates + i];
      m.joint_angle[j] = a;
    }
    m.pose = kinematics::Pose<double>::at(y[kX], y[kY], y[kHeading]);
    return m;
  }
  [[nodiscard]] static Controller::Integrals integrals(const double* y) noexcept {
    Controller::Integrals out{};
    std::copy(y + kIntegral, y + kIntegral + Controller::kIntegrals, out.begin());
    return out;
  }

  void rhs(const double* y, double* dy) const noexcept {
    const auto m = measurements(y);
    Controller::Integrals rates{};
    const auto in = controller_.evaluate(m, integrals(y), &rates);
    const double voltage[2] = {in.voltage_right, in.voltage_left};
    for (int side = 0; side < 2; ++side) {
      const Eigen::Vector2d x(y[kWheel + 2 * side], y[kWheel + 2 * side + 1]);
      const Eigen::Vector2d dx = wheel_.derivative(x, Eigen::Matrix<double, 1, 1>(voltage[side]));
      dy[kWheel + 2 * side] = dx(0);
      dy[kWheel + 2 * side + 1] = dx(1);
    }
    const Eigen::Vector3d dq =
        kinematics::pose_derivative(m.pose, drive_.twist({m.wheel_speed_right, m.wheel_speed_left}));
    dy[kX] = dq(0);
    dy[kY] = dq(1);
    dy[kHeading] = dq(2);
    for (int j = 0; j < robot::kServos; ++j) {
      Eigen::Map<const Eigen::Matrix<double, kServoStates, 1>> z(y + kServo + j * kServoStates);
      Eigen::Map<Eigen::Matrix<double, kServoStates, 1>> dz(dy + kServo + j * kServoStates);
      dz = servo_.derivative(z, Eigen::Matrix<double, 1, 1>(in.servo_command[j]));
    }
    std::copy(rates.begin(), rates.end(), dy + kIntegral);
  }

  /// The crossings of the switch condition's pieces (exact_switch only).
  void roots(const double* y, double* g) const noexcept {
    const auto m = measurements(y);
    const auto& base = controller_.base();
    g[0] = base.distance_to_final(m.pose) - base.final_accept_radius();
    g[1] = m.wheel_speed_right * m.wheel_speed_right - wheel_still_ * wheel_still_;
    g[2] = m.wheel_speed_left * m.wheel_speed_left - wheel_still_ * wheel_still_;
  }

  /// The controller's discrete logic at `t`; true when it changed the right-hand side.
  bool logic(double t) {
    const auto mode = controller_.mode();
    const auto waypoint = controller_.base().waypoint_index();
    const auto target = controller_.supervisor().target_index();
    controller_.update(measurements(y_.data()));
    if (controller_.mode() == control::Mode::kArm && std::isnan(switch_time_)) switch_time_ = t;
    return controller_.mode() != mode || controller_.base().waypoint_index() != waypoint ||
           controller_.supervisor().target_index() != target;
  }

  [[nodiscard]] robot::Signals<double> signals(double t) const {
    robot::Signals<double> r;
    r.time = t;
    const auto m = measurements(y_.data());
    const auto in = controller_.evaluate(m, integrals(y_.data()));
    r.pose = {m.pose.x, m.pose.y, m.pose.theta, m.pose.heading};
    r.wheel_speed = {m.wheel_speed_right, m.wheel_speed_left};
    r.wheel_voltage = {in.voltage_right, in.voltage_left};
    r.joint_angle = m.joint_angle;
    const auto tool = controller_.arm().forward(m.joint_angle[0], m.joint_angle[1], m.joint_angle[2]);
    if (tool) r.tool_arm = {tool.value().x(), tool.value().y(), tool.value().z()};
    r.mode = controller_.mode();
    return r;
  }

  double dt_;
  double wheel_still_;
  lti::StateSpace<2, 1, 1> wheel_;
  lti::StateSpace<kServoStates, 1, 1> servo_;
  kinematics::DiffDrive<double> drive_;
  Controller controller_;
  robot::PushSchedule<double> pushes_;
  double switch_time_ = std::numeric_limits<double>::quiet_NaN();
  std::array<double, kSize> y_{};
  Integrator integrator_;
};

}  // namespace mobarm::verify::detail
