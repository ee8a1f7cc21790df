// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The closed loop of MobileManipulator::step() written out by hand for one configuration (the
// paper's: exact wheel feedback, the joint PI outer loop, move-to-point, the settled advance rule,
// a single-channel encoder counting per sample), the way a C++ programmer
// would write it for that one robot: plain doubles in one struct, no templates, no Expected, no
// abstraction between the blocks.  The arithmetic is the library's, operation for operation (the
// plant's finite checks and subnormal flushes, the compensated sums, the anti-windup, the
// four-bar's geometric closure), so its records equal MobileManipulator's bit for bit and the
// benchmark's ratio is the cost of the abstraction alone.  The constants are read from the
// scenario and from the library's own set-up (discretisation, PI tuning, the targets' IK): set-up
// is not what is measured.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <optional>
#include <string>

#include "mobarm/core/numeric.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"

namespace mobarm::bench {

class HandClosedLoop {
 public:
  using Record = robot::Signals<double>;

  /// Reads the constants; an empty result names what this hand loop does not cover.
  static std::optional<HandClosedLoop> create(const robot::Scenario& s, std::string& unsupported) {
    using namespace robot;
    const auto& r = s.robot;
    if (r.sensors.wheel_feedback != WheelFeedback::kExact) unsupported = "encoder feedback";
    if (r.servo_reading != ServoReading::kOuterLoop) unsupported = "servo_reading other than outer_loop";
    if (r.base.law != control::BaseControlLaw::kMoveToPoint) unsupported = "the polar base law";
    if (r.supervisor.advance != control::AdvanceRule::kSettled || r.supervisor.robust) unsupported = "supervisor";
    if (r.sensors.encoder.channels != EncoderChannels::kSingle ||
        r.sensors.encoder.estimator != SpeedEstimator::kCountsPerSample)
      unsupported = "this encoder";
    if (r.plant.wheel.delay_s != 0.0 || r.plant.discretization != lti::Discretization::kZeroOrderHold)
      unsupported = "a wheel delay or Tustin";
    if (!unsupported.empty()) return std::nullopt;

    HandClosedLoop h;
    const MobileManipulator<double> reference(s);  // its set-up only: plant coefficients, PI, IK
    const auto& plant = reference.plant();
    const auto& wheel = plant.wheel(0);
    h.wa00_ = wheel.plant().a_minus_identity()(0, 0), h.wa01_ = wheel.plant().a_minus_identity()(0, 1);
    h.wa10_ = wheel.plant().a_minus_identity()(1, 0), h.wa11_ = wheel.plant().a_minus_identity()(1, 1);
    h.wb0_ = wheel.plant().b()(0), h.wb1_ = wheel.plant().b()(1);
    h.wc0_ = wheel.plant().c()(0), h.wc1_ = wheel.plant().c()(1);
    h.wg0_ = wheel.increment_state()(0), h.wg1_ = wheel.increment_state()(1), h.wh_ = wheel.increment_input();
    const auto& lag = plant.servo(0).lag();
    h.la_ = lag.a_minus_identity()(0, 0), h.lb_ = lag.b()(0, 0), h.lc_ = lag.c()(0, 0);
    h.delay_ = plant.servo(0).delay().samples();
    h.dt_ = r.plant.dt;
    h.radius_r_ = r.plant.drive.wheel_radius_right_m, h.radius_l_ = r.plant.drive.wheel_radius_left_m;
    h.half_track_ = r.plant.drive.half_track_m;
    const auto wheel_gains = r.wheel_pi_gains().value(), servo_gains = r.servo_pi_gains().value();
    h.wheel_kc_ = wheel_gains.kc, h.wheel_ig_ = wheel_gains.kc * r.plant.dt / wheel_gains.ti_s;
    h.servo_kc_ = servo_gains.kc, h.servo_ig_ = servo_gains.kc * r.plant.dt / servo_gains.ti_s;
    h.speed_limit_ = reference.controller().wheel_speed_limit();
    h.u_max_ = r.voltage_limit_v;
    const auto& b = r.base;
    h.k_rho_ = b.k_rho, h.k_alpha_ = b.k_alpha, h.v_max_ = b.v_max, h.omega_max_ = b.omega_max;
    h.accept_ = b.accept_radius_m, h.accept_final_ = b.final_accept_radius_m;
    h.waypoints_ = static_cast<int>(s.waypoints.size());
    for (int i = 0; i < h.waypoints_; ++i) h.wx_[i] = s.waypoints[i].x, h.wy_[i] = s.waypoints[i].y;
    h.still_ = r.supervisor.wheel_still_rad_s, h.tolerance_ = r.supervisor.joint_tolerance_rad;
    h.settle_ticks_ = static_cast<std::uint32_t>(ticks_for("settle", r.supervisor.settle_time_s, r.plant.dt).value());
    h.targets_ = static_cast<int>(s.arm_targets.size());
    const auto& c = reference.controller();
    for (int i = 0; i < h.targets_; ++i) {
      const auto& q = c.target_setpoint(i);
      h.target_[i] = {q.theta1, q.theta2, q.theta3,
                      std::isnan(s.arm_targets[i].gripper_rad) ? r.gripper_home_rad : s.arm_targets[i].gripper_rad};
      h.target_elbow_[i] = q.theta3_0;
    }
    h.home_ = {c.home().theta1, c.home().theta2, c.home().theta3, r.gripper_home_rad};
    h.home_elbow_ = c.home().theta3_0;
    const auto& a = r.arm;
    h.l0_ = a.l0, h.l1_ = a.l1, h.l2_ = a.l2, h.l3_ = a.l3, h.l3i_ = a.l3_inner, h.l3o_ = a.l3_outer;
    h.l4_ = a.l4, h.d5_ = a.d5, h.h1_ = a.h1, h.l5_ = a.l5;
    h.mount_ = {r.mount_m[0], r.mount_m[1], r.mount_m[2]};
    h.pushes_ = static_cast<int>(s.pushes.size());
    for (int i = 0; i < h.pushes_; ++i) {
      h.push_tick_[i] = ticks_for("push", s.pushes[i].time_s, r.plant.dt).value();
      h.push_dx_[i] = s.pushes[i].dx_m, h.push_dy_[i] = s.pushes[i].dy_m;
    }
    const auto& e = r.sensors.encoder;
    const int edges = e.edges_per_revolution();
    h.sample_ticks_ = ticks_for("sample", e.sample_period_s, r.plant.dt).value();
    h.edges_per_radian_ = edges / (2.0 * std::numbers::pi);
    h.counts_to_speed_ = 2.0 * std::numbers::pi / (edges * (double(h.sample_ticks_) * r.plant.dt));
    h.start_ = {s.waypoints[0].x, s.waypoints[0].y, s.initial_heading_rad};
    h.reset();
    return h;
  }

  void reset() {
    tick_ = 0;
    next_push_ = 0;
    w_ = {};
    for (int j = 0; j < 4; ++j) {
      lag_[j] = home_[j] / lc_;
      for (std::size_t k = 0; k < delay_; ++k) ring_[j][k] = home_[j];
      applied_command_[j] = home_[j] * -la_ / (lb_ * lc_);
      servo_integral_[j] = applied_command_[j];
      angle_[j] = home_[j];
    }
    head_ = 0;
    applied_voltage_ = {0, 0};
    wheel_integral_ = {0, 0};
    speed_ = {0, 0};
    x_ = start_[0], y_ = start_[1], heading_ = start_[2];
    theta_ = kinematics::wrap_angle(start_[2]);
    cx_ = cy_ = ct_ = ch_ = 0;
    wheel_angle_ = {0, 0}, cwheel_ = {0, 0};
    v_ = omega_ = 0;
    mode_ = control::Mode::kDriving;
    latched_ = false;
    target_index_ = 0;
    ticks_settled_ = 0;
    waypoint_ = 1;
    arrived_ = false;
    reference_ = home_;
    reference_elbow_ = home_elbow_;
    fk_angles_ = {home_[0], home_[1], home_[2]};
    elbow_ = home_elbow_;
    tool_ = forward(home_[0], home_[1], home_elbow_);
    for (auto& e : encoder_) e = Encoder{};
    for (auto& e : encoder_) e.until_sample = sample_ticks_;
    faults_ = 0;
    record_ = Record{};
  }

  const Record& step() {
    // Pushes due at this tick.
    for (; next_push_ < pushes_ && push_tick_[next_push_] <= tick_; ++next_push_) {
      add(x_, cx_, push_dx_[next_push_]);
      add(y_, cy_, push_dy_[next_push_]);
    }
    const double px = x_ + cx_, py = y_ + cy_, ptheta = theta_ + ct_, pheading = heading_ + ch_;

    // Supervisor and base: the discrete logic of the tick.
    const bool was_driving = mode_ == control::Mode::kDriving || mode_ == control::Mode::kRecovering;
    if (was_driving) {
      while (waypoint_ + 1 < waypoints_ && distance(waypoint_, px, py) < accept_) ++waypoint_;
      arrived_ = waypoint_ + 1 == waypoints_ && distance(waypoint_, px, py) < accept_final_;
    }
    double peak_joint_error = 0;
    for (int j = 0; j < 4; ++j) peak_joint_error = std::max(peak_joint_error, std::abs(reference_[j] - angle_[j]));
    const double to_goal = distance(waypoints_ - 1, px, py);
    const bool base_arrived = was_driving ? arrived_ : to_goal < accept_final_;
    switch (mode_) {
      case control::Mode::kDriving:
      case control::Mode::kRecovering:
        if (base_arrived) mode_ = control::Mode::kBraking;
        break;
      case control::Mode::kBraking:
        if (std::max(std::abs(speed_[0]), std::abs(speed_[1])) < still_) {
          latched_ = true;
          mode_ = target_index_ < targets_ ? control::Mode::kArm : control::Mode::kDone;
          ticks_settled_ = 0;
        }
        break;
      case control::Mode::kArm:
        ticks_settled_ = peak_joint_error < tolerance_ ? ticks_settled_ + 1 : 0;
        if (ticks_settled_ >= settle_ticks_) {
          ++target_index_;
          ticks_settled_ = 0;
          if (target_index_ == targets_) mode_ = control::Mode::kDone;
        }
        break;
      case control::Mode::kDone: break;
    }
    if (latched_ && targets_ > 0) {
      const int t = std::min(target_index_, targets_ - 1);
      reference_ = target_[t];
      reference_elbow_ = target_elbow_[t];
    } else {
      reference_ = home_;
      reference_elbow_ = home_elbow_;
    }

    // Wheel references: the move-to-point law, eq. 5, the curvature-keeping limit.
    double v_ref = 0, omega_ref = 0;
    if (mode_ == control::Mode::kDriving || mode_ == control::Mode::kRecovering) {
      const double dx = wx_[waypoint_] - px, dy = wy_[waypoint_] - py;
      const double rho = std::sqrt(dx * dx + dy * dy);
      const double alpha = kinematics::wrap_angle(std::atan2(dy, dx) - ptheta);
      v_ref = std::min(k_rho_ * rho, v_max_) * std::max(std::cos(alpha), 0.0);
      omega_ref = std::clamp(k_alpha_ * alpha, -omega_max_, omega_max_);
    }
    double ref_r = (v_ref + half_track_ * omega_ref) / radius_r_, ref_l = (v_ref - half_track_ * omega_ref) / radius_l_;
    const double peak = std::max(std::abs(ref_r), std::abs(ref_l));
    if (peak > speed_limit_) {
      const double factor = speed_limit_ / peak;
      ref_r *= factor, ref_l *= factor;
    }

    // PI laws.
    const double volts_r = pi(wheel_kc_, wheel_ig_, -u_max_, u_max_, wheel_integral_[0], ref_r - speed_[0]);
    const double volts_l = pi(wheel_kc_, wheel_ig_, -u_max_, u_max_, wheel_integral_[1], ref_l - speed_[1]);
    constexpr double kNone = std::numeric_limits<double>::infinity();
    std::array<double, 4> command;
    for (int j = 0; j < 4; ++j)
      command[j] = pi(servo_kc_, servo_ig_, -kNone, kNone, servo_integral_[j], reference_[j] - angle_[j]);

    // Tool point from the measured servo angles, recomputed when they moved.
    if (angle_[0] != fk_angles_[0] || angle_[1] != fk_angles_[1] || angle_[2] != fk_angles_[2]) {
      double elbow;
      if (elbow_from_servo(angle_[1], angle_[2], elbow)) {
        elbow_ = elbow;
        tool_ = forward(angle_[0], angle_[1], elbow_);
        fk_angles_ = {angle_[0], angle_[1], angle_[2]};
      } else {
        faults_ |= robot::kFaultToolPointUnavailable;
      }
    }
    const double cx = mount_[0] + tool_[0], cy = mount_[1] + tool_[1], cz = mount_[2] + tool_[2];
    const double cos_t = std::cos(ptheta), sin_t = std::sin(ptheta);

    Record& rec = record_;
    rec.time = static_cast<double>(tick_) * dt_;
    rec.pose = {px, py, ptheta, pheading};
    rec.twist = {v_, omega_};
    rec.wheel_reference = {ref_r, ref_l};
    rec.wheel_speed = speed_;
    rec.wheel_angle = {wheel_angle_[0] + cwheel_[0], wheel_angle_[1] + cwheel_[1]};
    rec.encoder_count = {encoder_[0].count, encoder_[1].count};
    rec.wheel_speed_estimate = {encoder_[0].estimate, encoder_[1].estimate};
    rec.wheel_voltage = {volts_r, volts_l};
    rec.joint_reference = reference_;
    rec.joint_angle = angle_;
    rec.servo_command = command;
    rec.elbow = {reference_elbow_, elbow_};
    rec.tool_arm = tool_;
    rec.tool_world = {px + (cos_t * cx - sin_t * cy), py + (sin_t * cx + cos_t * cy), cz};
    rec.mode = mode_;
    rec.waypoint = static_cast<std::uint8_t>(waypoint_);
    rec.target = static_cast<std::uint8_t>(target_index_);

    step_plant(volts_r, volts_l, command);
    const double angle_r = wheel_angle_[0] + cwheel_[0], angle_l = wheel_angle_[1] + cwheel_[1];
    update_encoder(encoder_[0], angle_r, volts_r);
    update_encoder(encoder_[1], angle_l, volts_l);
    rec.faults = faults_;
    ++tick_;
    return rec;
  }

 private:
  struct Encoder {
    std::int64_t index = 0, count = 0, sampled = 0, direction = 1, until_sample = 1;
    double lower = 0, upper = 1, estimate = 0;
  };

  static void add(double& sum, double& compensation, double v) {
    const double t = sum + v;
    compensation += std::abs(sum) >= std::abs(v) ? (sum - t) + v : (v - t) + sum;
    sum = t;
  }
  static double flush(double v) { return std::abs(v) < kFlushBelow<double> ? 0.0 : v; }
  double distance(int i, double px, double py) const {
    const double dx = wx_[i] - px, dy = wy_[i] - py;
    return std::sqrt(dx * dx + dy * dy);
  }
  /// The PI law with its output limits and conditional integration (anti-windup), as the
  /// library's: the wheels' limits are the voltage limit (infinite in the paper), the joints' none.
  static double pi(double kc, double ig, double lo, double hi, double& integral, double e) {
    const double raw = kc * e + integral;
    const double u = std::clamp(raw, lo, hi);
    if (!((raw > hi && e > 0) || (raw < lo && e < 0))) integral = flush(integral + ig * e);
    return u;
  }
  std::array<double, 3> forward(double theta1, double theta2, double theta3_0) const {
    const double r = -l2_ * std::cos(theta2) - l3_ * std::cos(theta2 + theta3_0);
    const double z = h1_ + l2_ * std::sin(theta2) + l3_ * std::sin(theta2 + theta3_0);
    const double reach = r + l1_ + l5_;
    return {l0_ + reach * std::sin(theta1) - d5_ * std::cos(theta1), -reach * std::cos(theta1) - d5_ * std::sin(theta1),
            z};
  }
  bool elbow_from_servo(double theta2, double theta3, double& elbow_out) const {
    const double l2x = -std::cos(theta2), l2y = std::sin(theta2);
    const double ex = l2_ * l2x, ey = l2_ * l2y;
    const double cx = l3i_ * -std::sin(theta3), cy = l3i_ * std::cos(theta3);
    const double fx = cx - ex, fy = cy - ey;
    const double f = std::sqrt(fx * fx + fy * fy);
    if (!(f >= std::abs(l4_ - l3o_) && f <= l4_ + l3o_ && f > 0)) return false;
    const double ax = fx / f, ay = fy / f;
    const double a = (l3o_ * l3o_ - l4_ * l4_ + f * f) / (2 * f);
    const double h = std::sqrt(std::max(0.0, l3o_ * l3o_ - a * a));
    for (const double side : {1.0, -1.0}) {
      const double bx = ex + a * ax + side * h * -ay, by = ey + a * ay + side * h * ax;
      if (ex * by - ey * bx > 0 && bx * cy - by * cx >= 0) {
        const double k3x = (ex - bx) / l3o_, k3y = (ey - by) / l3o_;
        elbow_out = std::atan2(k3x * l2y - k3y * l2x, l2x * k3x + l2y * k3y);
        return true;
      }
    }
    return false;
  }

  void step_plant(double volts_r, double volts_l, const std::array<double, 4>& command) {
    bool finite_in = std::isfinite(volts_r) && std::isfinite(volts_l);
    for (double c : command) finite_in = finite_in && std::isfinite(c);
    if (finite_in) {
      applied_voltage_ = {volts_r, volts_l};
      applied_command_ = command;
    } else {
      faults_ |= robot::kFaultNonFiniteInput;
    }
    if (frozen_) {
      faults_ |= robot::kFaultNonFiniteState;
      return;
    }
    double increment[2], speed[2];
    for (int s = 0; s < 2; ++s) {
      const double a = w_[s][0], b = w_[s][1], u = applied_voltage_[s];
      increment[s] = wg0_ * a + wg1_ * b + wh_ * u;
      w_[s][0] = flush(a + (wa00_ * a + wa01_ * b + wb0_ * u));
      w_[s][1] = flush(b + (wa10_ * a + wa11_ * b + wb1_ * u));
      speed[s] = wc0_ * w_[s][0] + wc1_ * w_[s][1];
    }
    const std::size_t next = head_ + 1 == delay_ ? 0 : head_ + 1;
    std::array<double, 4> angle;
    for (int j = 0; j < 4; ++j) {
      const double x = lag_[j];
      ring_[j][head_] = lc_ * x;
      lag_[j] = flush(x + (la_ * x + lb_ * applied_command_[j]));
      angle[j] = ring_[j][next];
    }
    head_ = next;
    const double rim_r = radius_r_ * (increment[0] / dt_), rim_l = radius_l_ * (increment[1] / dt_);
    const double v = (rim_r + rim_l) / 2, omega = (rim_r - rim_l) / (2 * half_track_);
    const double half_turn = omega * dt_ / 2;
    const double h2 = half_turn * half_turn;
    const double sinc = std::abs(half_turn) < 1e-3 ? 1 - h2 / 6 * (1 - h2 / 20) : std::sin(half_turn) / half_turn;
    const double chord = v * dt_ * sinc, mid = (theta_ + ct_) + half_turn;
    const double dx = chord * std::cos(mid), dy = chord * std::sin(mid), dtheta = omega * dt_;
    bool finite = std::isfinite(speed[0]) && std::isfinite(speed[1]) && std::isfinite(dx) && std::isfinite(dy) &&
                  std::isfinite(dtheta);
    for (double a : angle) finite = finite && std::isfinite(a);
    if (!finite) {
      frozen_ = true;
      faults_ |= robot::kFaultNonFiniteState;
      return;
    }
    add(x_, cx_, dx);
    add(y_, cy_, dy);
    add(heading_, ch_, dtheta);
    add(theta_, ct_, dtheta);
    constexpr double kTwoPiHigh = 2 * std::numbers::pi;
    constexpr double kTwoPiLow = static_cast<double>(2 * std::numbers::pi_v<long double> - kTwoPiHigh);
    if (theta_ + ct_ > std::numbers::pi) {
      add(theta_, ct_, -kTwoPiHigh);
      add(theta_, ct_, -kTwoPiLow);
    } else if (theta_ + ct_ <= -std::numbers::pi) {
      add(theta_, ct_, kTwoPiHigh);
      add(theta_, ct_, kTwoPiLow);
    }
    add(wheel_angle_[0], cwheel_[0], increment[0]);
    add(wheel_angle_[1], cwheel_[1], increment[1]);
    speed_ = {speed[0], speed[1]};
    angle_ = angle;
    v_ = v, omega_ = omega;
  }

  void update_encoder(Encoder& e, double angle, double voltage) const {
    if (voltage > 0) e.direction = 1;
    if (voltage < 0) e.direction = -1;
    const double edges = angle * edges_per_radian_;
    if (!(edges >= e.lower && edges < e.upper)) {
      const std::int64_t index = static_cast<std::int64_t>(std::floor(edges));
      const std::int64_t moved = index - e.index;
      if (moved != 0) {
        e.count += e.direction * (moved > 0 ? moved : -moved);
        e.index = index;
        e.lower = static_cast<double>(index);
        e.upper = e.lower + 1;
      }
    }
    if (--e.until_sample == 0) {
      e.until_sample = sample_ticks_;
      e.estimate = static_cast<double>(e.count - e.sampled) * counts_to_speed_;
      e.sampled = e.count;
    }
  }

  // Plant constants: the wheel's ZOH in increment form with its angle-increment row, the servo lag.
  double wa00_ = 0, wa01_ = 0, wa10_ = 0, wa11_ = 0, wb0_ = 0, wb1_ = 0, wc0_ = 0, wc1_ = 0, wg0_ = 0, wg1_ = 0,
         wh_ = 0;
  double la_ = 0, lb_ = 0, lc_ = 1;
  std::size_t delay_ = 1;
  double dt_ = 1e-4, radius_r_ = 1, radius_l_ = 1, half_track_ = 1;
  // Controller constants.
  double wheel_kc_ = 0, wheel_ig_ = 0, servo_kc_ = 0, servo_ig_ = 0, speed_limit_ = 0, u_max_ = 0;
  double k_rho_ = 0, k_alpha_ = 0, v_max_ = 0, omega_max_ = 0, accept_ = 0, accept_final_ = 0;
  int waypoints_ = 0, targets_ = 0, pushes_ = 0;
  std::array<double, control::kMaxWaypoints> wx_{}, wy_{};
  double still_ = 0, tolerance_ = 0;
  std::uint32_t settle_ticks_ = 0;
  std::array<std::array<double, 4>, robot::kMaxArmTargets> target_{};
  std::array<double, robot::kMaxArmTargets> target_elbow_{};
  std::array<double, 4> home_{};
  double home_elbow_ = 0;
  double l0_ = 0, l1_ = 0, l2_ = 0, l3_ = 0, l3i_ = 0, l3o_ = 0, l4_ = 0, d5_ = 0, h1_ = 0, l5_ = 0;
  std::array<double, 3> mount_{}, start_{};
  std::array<std::int64_t, robot::kMaxPushes> push_tick_{};
  std::array<double, robot::kMaxPushes> push_dx_{}, push_dy_{};
  std::int64_t sample_ticks_ = 1;
  double edges_per_radian_ = 0, counts_to_speed_ = 0;
  // State.
  std::int64_t tick_ = 0;
  int next_push_ = 0;
  std::array<std::array<double, 2>, 2> w_{};
  std::array<double, 4> lag_{}, applied_command_{}, servo_integral_{}, angle_{};
  std::array<std::array<double, robot::kServoDelayCapacity>, 4> ring_{};
  std::size_t head_ = 0;
  std::array<double, 2> applied_voltage_{}, wheel_integral_{}, speed_{};
  double x_ = 0, y_ = 0, theta_ = 0, heading_ = 0, cx_ = 0, cy_ = 0, ct_ = 0, ch_ = 0;
  std::array<double, 2> wheel_angle_{}, cwheel_{};
  double v_ = 0, omega_ = 0;
  bool frozen_ = false;
  control::Mode mode_ = control::Mode::kDriving;
  bool latched_ = false, arrived_ = false;
  int target_index_ = 0, waypoint_ = 1;
  std::uint32_t ticks_settled_ = 0;
  std::array<double, 4> reference_{};
  double reference_elbow_ = 0;
  std::array<double, 3> fk_angles_{}, tool_{};
  double elbow_ = 0;
  std::array<Encoder, 2> encoder_{};
  std::uint32_t faults_ = 0;
  Record record_{};
};

}  // namespace mobarm::bench
