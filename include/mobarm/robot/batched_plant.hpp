// SPDX-License-Identifier: BSD-3-Clause
// N robots' plants stepped together, structure of arrays: each state, input and output is an
// Eigen array with one lane per robot, so one step is a few dozen SIMD instructions for the whole
// batch instead of N scalar steps.  What a reinforcement-learning batch, a Monte Carlo study or a
// sweep steps: many robots with the same structure and their own parameters.
//
// Per robot: the wheel plant's and the servo's coefficients (from the scalar RobotPlant's own
// discretisation, so there is one place that discretises), the drive geometry, the inputs, the
// outputs, the faults.  Shared by the batch: dt, the discretisation method, and the delays in
// samples (one ring index serves every lane); configure() refuses a batch whose delays differ.
//
// The scalar RobotPlant stays the reference: the same arithmetic per lane, except sin and cos,
// which are core/lanes.hpp's (2 ulp, and vectorisable) instead of libm's; tests/robot/test_batched_plant.cpp checks
// the batch against N RobotPlants within 1e-12 relative over the paper's inputs.
//
// Storage: the delay rings are fixed arrays (Capacity lanes per sample), about 1 MiB at N = 64 in
// double with the default capacities: construct the batch once, statically or on the heap, then
// configure() it.  step() is noexcept and allocates nothing.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <numbers>
#include <optional>
#include <span>

#include "mobarm/core/error.hpp"
#include "mobarm/core/lanes.hpp"
#include "mobarm/core/numeric.hpp"
#include "mobarm/robot/robot_plant.hpp"

namespace mobarm::robot {

/// N robots' plants (wheels, servos, pose) as structure of arrays, stepped together (see the
/// file's header).  `Scalar` double or float; the delay capacities as RobotPlant's.
template <typename ScalarT, int N, std::size_t ServoDelayCapacity = kServoDelayCapacity,
          std::size_t WheelDelayCapacity = kWheelDelayCapacity>
class BatchedRobotPlant {
  static_assert(N >= 1, "a batch holds at least one robot");

 public:
  /// Arithmetic type.
  using Scalar = ScalarT;
  /// One value per robot.
  using Lane = Eigen::Array<Scalar, N, 1>;
  /// The number of robots.
  static constexpr int kRobots = N;

  /// Every robot's plant inputs, as RobotPlant's (PlantInputs), one lane per robot.
  struct Inputs {
    Lane voltage_right = Lane::Zero();  ///< [V]
    Lane voltage_left = Lane::Zero();   ///< [V]
    /// Servo plant inputs, per servo.
    std::array<Lane, kServos> servo_command{Lane::Zero(), Lane::Zero(), Lane::Zero(), Lane::Zero()};
  };

  /// Every robot's outputs, as RobotPlant's (PlantOutputs), one lane per robot.
  struct Outputs {
    Lane wheel_speed_right = Lane::Zero();  ///< [rad/s]
    Lane wheel_speed_left = Lane::Zero();   ///< [rad/s]
    /// Wheel angles right, left [rad].
    std::array<Lane, 2> wheel_angle{Lane::Zero(), Lane::Zero()};
    /// Servo angles [rad].
    std::array<Lane, kServos> joint_angle{Lane::Zero(), Lane::Zero(), Lane::Zero(), Lane::Zero()};
    Lane x = Lane::Zero();        ///< [m]
    Lane y = Lane::Zero();        ///< [m]
    Lane theta = Lane::Zero();    ///< heading wrapped to (-pi, pi] [rad]
    Lane heading = Lane::Zero();  ///< heading, continuous [rad]
    Lane v = Lane::Zero();        ///< forward speed, mean over the last step [m/s]
    Lane omega = Lane::Zero();    ///< yaw rate, mean over the last step [rad/s]
  };

  /// Takes each robot's parameters (its scalar RobotPlant's); the first error, with the robot in
  /// failed_robot(), when one is invalid or the batch's dt, discretisation or delays (in samples)
  /// differ.  The robots then rest at the origin with their servos at 0.
  [[nodiscard]] std::optional<Error> configure(std::span<const RobotPlantParameters, N> p) noexcept {
    configured_ = false;
    for (int i = 0; i < N; ++i) {
      failed_robot_ = i;
      auto plant = RobotPlant<Scalar>::create(p[i]);
      if (!plant) return plant.error();
      const auto& wheel = plant->wheel(0);
      const auto& servo = plant->servo(0);
      const std::size_t wheel_delay = wheel.delay().samples(), servo_delay = servo.delay().samples();
      if (i == 0) {
        dt_ = static_cast<Scalar>(p[0].dt);
        method_ = p[0].discretization;
        wheel_delay_ = wheel_delay;
        servo_delay_ = servo_delay;
        if (servo_delay > ServoDelayCapacity)
          return Error{ErrorCode::kExceedsCapacity, "servo.delay_s [samples]", double(servo_delay),
                       double(ServoDelayCapacity)};
        if (wheel_delay > WheelDelayCapacity)
          return Error{ErrorCode::kExceedsCapacity, "wheel.delay_s [samples]", double(wheel_delay),
                       double(WheelDelayCapacity)};
      } else {
        if (p[i].dt != p[0].dt)
          return Error{ErrorCode::kOutOfRange, "dt (one for the whole batch)", p[i].dt, p[0].dt, p[0].dt};
        if (p[i].discretization != method_)
          return Error{ErrorCode::kOutOfRange, "discretization (one for the whole batch)",
                       double(p[i].discretization), double(method_), double(method_)};
        if (servo_delay != servo_delay_)
          return Error{ErrorCode::kOutOfRange, "servo.delay_s [samples] (one for the whole batch)", double(servo_delay),
                       double(servo_delay_), double(servo_delay_)};
        if (wheel_delay != wheel_delay_)
          return Error{ErrorCode::kOutOfRange, "wheel.delay_s [samples] (one for the whole batch)", double(wheel_delay),
                       double(wheel_delay_), double(wheel_delay_)};
      }
      const auto& w = wheel.plant();
      wa00_[i] = w.a_minus_identity()(0, 0), wa01_[i] = w.a_minus_identity()(0, 1);
      wa10_[i] = w.a_minus_identity()(1, 0), wa11_[i] = w.a_minus_identity()(1, 1);
      wb0_[i] = w.b()(0), wb1_[i] = w.b()(1), wc0_[i] = w.c()(0), wc1_[i] = w.c()(1), wd_[i] = w.d()(0, 0);
      wg0_[i] = wheel.increment_state()(0), wg1_[i] = wheel.increment_state()(1), wh_[i] = wheel.increment_input();
      const auto& lag = servo.lag();
      la_[i] = lag.a_minus_identity()(0, 0), lb_[i] = lag.b()(0, 0), lc_[i] = lag.c()(0, 0);
      radius_right_[i] = plant->drive().wheel_radius_right();
      radius_left_[i] = plant->drive().wheel_radius_left();
      half_track_[i] = plant->drive().half_track();
    }
    failed_robot_ = -1;
    configured_ = true;
    reset_all();
    return std::nullopt;
  }

  /// True once configure() succeeded.
  [[nodiscard]] bool configured() const noexcept { return configured_; }
  /// The robot whose parameters the last configure() refused (-1: none).
  [[nodiscard]] int failed_robot() const noexcept { return failed_robot_; }

  /// Puts every robot at rest at the origin, heading 0, servos at angle 0, faults cleared.
  void reset_all() noexcept {
    for (int i = 0; i < N; ++i) reset(i, kinematics::Pose<Scalar>{}, {});
  }

  /// Puts robot `i` at rest (as RobotPlant::reset): `pose`, wheels stopped, each servo holding
  /// `joint_angles` with the steady command that keeps it there.  Precondition: 0 <= i < N.
  void reset(int i, const kinematics::Pose<Scalar>& pose, const std::array<Scalar, kServos>& joint_angles) noexcept {
    for (int s = 0; s < 2; ++s) {
      wx0_[s][i] = wx1_[s][i] = 0;
      for (auto& slot : wheel_ring_[s]) slot[i] = 0;
      last_.voltage_right[i] = last_.voltage_left[i] = 0;
    }
    for (int j = 0; j < kServos; ++j) {
      const Scalar angle = joint_angles[j];
      lx_[j][i] = angle / lc_[i];  // steady state of the lag
      for (auto& slot : servo_ring_[j]) slot[i] = angle;
      last_.servo_command[j][i] = angle * -la_[i] / (lb_[i] * lc_[i]);
      out_.joint_angle[j][i] = angle;
    }
    out_.wheel_speed_right[i] = out_.wheel_speed_left[i] = 0;
    out_.v[i] = out_.omega[i] = 0;
    const Scalar theta = kinematics::wrap_angle(pose.theta);
    x_[i] = pose.x, y_[i] = pose.y, theta_[i] = theta, heading_[i] = pose.heading;
    cx_[i] = cy_[i] = ct_[i] = ch_[i] = 0;
    angle_[0][i] = angle_[1][i] = cangle_[0][i] = cangle_[1][i] = 0;
    out_.wheel_angle[0][i] = out_.wheel_angle[1][i] = 0;
    out_.x[i] = pose.x, out_.y[i] = pose.y, out_.theta[i] = theta, out_.heading[i] = pose.heading;
    faults_[i] = kFaultNone;
    const bool finite = std::isfinite(pose.x) && std::isfinite(pose.y) && std::isfinite(pose.heading) &&
                        std::isfinite(joint_angles[0]) && std::isfinite(joint_angles[1]) &&
                        std::isfinite(joint_angles[2]) && std::isfinite(joint_angles[3]);
    frozen_[i] = !finite;
    if (!finite) faults_[i] = kFaultNonFiniteState;
  }

  /// Applies every robot's inputs for one step.  A robot whose inputs are not finite holds its last
  /// finite ones (kFaultNonFiniteInput); one whose state leaves the finite range freezes its last
  /// finite outputs (kFaultNonFiniteState).  Returns true when any robot raised a fault this step.
  /// Precondition: configured().
  bool step(const Inputs& in) noexcept {
    // The delays decide the loop's shape, so each combination is its own loop (a branch inside
    // would keep the compiler from vectorising it).
    std::uint32_t any;
    if (wheel_delay_ != 0) {
      any = servo_delay_ != 0 ? step_lanes<true, true>(in) : step_lanes<true, false>(in);
    } else {
      any = servo_delay_ != 0 ? step_lanes<false, true>(in) : step_lanes<false, false>(in);
    }
    // The rings advance for every robot (a frozen robot's outputs no longer read them).
    if (wheel_delay_ != 0) wheel_head_ = wheel_head_ + 1 == wheel_delay_ ? 0 : wheel_head_ + 1;
    if (servo_delay_ != 0) servo_head_ = servo_head_ + 1 == servo_delay_ ? 0 : servo_head_ + 1;
    return any != 0;
  }

  /// Displaces robot `i` by (dx, dy) [m] in the world frame (a push), as RobotPlant::push.
  void push(int i, Scalar dx, Scalar dy) noexcept {
    if (frozen_[i]) return;
    add(x_, cx_, i, dx);
    add(y_, cy_, i, dy);
    out_.x[i] = x_[i] + cx_[i];
    out_.y[i] = y_[i] + cy_[i];
  }

  /// Every robot's outputs at the current tick.
  [[nodiscard]] const Outputs& outputs() const noexcept { return out_; }
  /// The inputs the last step applied (after the non-finite hold).
  [[nodiscard]] const Inputs& applied_inputs() const noexcept { return last_; }
  /// Robot `i`'s fault bits since its reset (FAULT_*).
  [[nodiscard]] std::uint32_t faults(int i) const noexcept { return faults_[i]; }
  /// The steady command that holds robot `i`'s servos at `angle` [rad].
  [[nodiscard]] Scalar servo_command_for(int i, Scalar angle) const noexcept {
    return angle * -la_[i] / (lb_[i] * lc_[i]);
  }
  /// The tick [s].
  [[nodiscard]] Scalar dt() const noexcept { return dt_; }

 private:
  /// One step of every lane (step()), for one combination of delays: one loop over the robots,
  /// every branch a select, so that the compiler vectorises it across lanes (Eigen 3.4's array
  /// expressions vectorise neither select nor floor at the baseline instruction level).  The
  /// arithmetic is RobotPlant's, in the same order.  Returns the union of the raised faults.
  template <bool kWheelDelay, bool kServoDelay>
  std::uint32_t step_lanes(const Inputs& in) noexcept {
    Scalar* const wheel_in[2] = {wheel_delay_ ? wheel_ring_[0][wheel_head_].data() : nullptr,
                                 wheel_delay_ ? wheel_ring_[1][wheel_head_].data() : nullptr};
    Scalar* servo_write[kServos];
    const Scalar* servo_read[kServos];
    const std::size_t servo_next = servo_head_ + 1 == servo_delay_ ? 0 : servo_head_ + 1;
    #pragma GCC unroll 4
    for (int j = 0; j < kServos; ++j) {
      servo_write[j] = servo_delay_ ? servo_ring_[j][servo_head_].data() : nullptr;
      servo_read[j] = servo_delay_ ? servo_ring_[j][servo_next].data() : nullptr;
    }
    std::uint32_t any = 0;
    constexpr Scalar kPi = std::numbers::pi_v<Scalar>;
    constexpr Scalar kTwoPiHigh = static_cast<Scalar>(2 * std::numbers::pi_v<long double>);
    constexpr Scalar kTwoPiLow = static_cast<Scalar>(2 * std::numbers::pi_v<long double> -
                                                     static_cast<long double>(kTwoPiHigh));
    constexpr Scalar kSeriesBelow = std::is_same_v<Scalar, float> ? Scalar(3e-2) : Scalar(1e-3);
    const Scalar dt = dt_;
#pragma GCC ivdep
    for (int i = 0; i < N; ++i) {
      // Inputs: the new ones if all six are finite, else the last.
      const bool finite_in = finite(in.voltage_right[i]) & finite(in.voltage_left[i]) &
                             finite(in.servo_command[0][i]) & finite(in.servo_command[1][i]) &
                             finite(in.servo_command[2][i]) & finite(in.servo_command[3][i]);
      const Scalar voltage[2] = {finite_in ? in.voltage_right[i] : last_.voltage_right[i],
                                 finite_in ? in.voltage_left[i] : last_.voltage_left[i]};
      last_.voltage_right[i] = voltage[0];
      last_.voltage_left[i] = voltage[1];
      Scalar command[kServos];
      #pragma GCC unroll 4
      for (int j = 0; j < kServos; ++j) {
        command[j] = finite_in ? in.servo_command[j][i] : last_.servo_command[j][i];
        last_.servo_command[j][i] = command[j];
      }
      // Wheels: the voltage after the dead time, the exact angle increment, the ZOH step.
      Scalar increment[2], x0[2], x1[2], speed[2];
      #pragma GCC unroll 4
      for (int w = 0; w < 2; ++w) {
        Scalar u = voltage[w];
        if constexpr (kWheelDelay) {
          u = wheel_in[w][i];
          wheel_in[w][i] = voltage[w];
        }
        const Scalar a = wx0_[w][i], b = wx1_[w][i];
        increment[w] = wg0_[i] * a + wg1_[i] * b + wh_[i] * u;
        x0[w] = flush(a + (wa00_[i] * a + wa01_[i] * b + wb0_[i] * u));
        x1[w] = flush(b + (wa10_[i] * a + wa11_[i] * b + wb1_[i] * u));
        speed[w] = wc0_[i] * x0[w] + wc1_[i] * x1[w];
      }
      // Servos: the lag, then the delay line (its front is the measured angle).
      Scalar lag[kServos], angle[kServos];
      #pragma GCC unroll 4
      for (int j = 0; j < kServos; ++j) {
        const Scalar x = lx_[j][i];
        const Scalar lag_out = lc_[i] * x;
        lag[j] = flush(x + (la_[i] * x + lb_[i] * command[j]));
        if constexpr (kServoDelay) {
          servo_write[j][i] = lag_out;
          angle[j] = servo_read[j][i];
        } else {
          angle[j] = lc_[i] * lag[j];
        }
      }
      // Pose: eq. 4 on the mean wheel speeds, the exact arc.
      const Scalar rim_right = radius_right_[i] * (increment[0] / dt), rim_left = radius_left_[i] * (increment[1] / dt);
      const Scalar v = (rim_right + rim_left) / Scalar(2), omega = (rim_right - rim_left) / (Scalar(2) * half_track_[i]);
      const Scalar half_turn = omega * dt / Scalar(2);
      const Scalar h2 = half_turn * half_turn;
      Scalar sin_half, cos_half, sin_mid, cos_mid;
      mobarm::sincos(half_turn, sin_half, cos_half);
      const bool series = (half_turn < kSeriesBelow) & (half_turn > -kSeriesBelow);
      // Both arms computed, then selected: a division inside one arm would be a branch.
      const Scalar ratio = sin_half / (series ? Scalar(1) : half_turn);
      const Scalar series_value = Scalar(1) - h2 / Scalar(6) * (Scalar(1) - h2 / Scalar(20));
      const Scalar sinc = series ? series_value : ratio;
      mobarm::sincos(out_.theta[i] + half_turn, sin_mid, cos_mid);
      const Scalar chord = v * dt * sinc;
      const Scalar dx = chord * cos_mid, dy = chord * sin_mid, dtheta = omega * dt;
      const bool healthy_now = finite(speed[0]) & finite(speed[1]) & finite(dx) & finite(dy) & finite(dtheta) &
                               finite(angle[0]) & finite(angle[1]) & finite(angle[2]) & finite(angle[3]);
      const bool was_frozen = frozen_[i];
      const bool frozen = was_frozen | !healthy_now;
      frozen_[i] = frozen;
      const std::uint32_t raised = (finite_in ? 0u : kFaultNonFiniteInput) | (frozen ? kFaultNonFiniteState : 0u);
      faults_[i] |= raised;
      any |= raised;
      // A frozen robot keeps every state and output.
      #pragma GCC unroll 4
      for (int w = 0; w < 2; ++w) {
        wx0_[w][i] = frozen ? wx0_[w][i] : x0[w];
        wx1_[w][i] = frozen ? wx1_[w][i] : x1[w];
      }
      #pragma GCC unroll 4
      for (int j = 0; j < kServos; ++j) {
        lx_[j][i] = frozen ? lx_[j][i] : lag[j];
        out_.joint_angle[j][i] = frozen ? out_.joint_angle[j][i] : angle[j];
      }
      const Scalar go = frozen ? Scalar(0) : Scalar(1);
      add(x_, cx_, i, go * dx);
      add(y_, cy_, i, go * dy);
      add(heading_, ch_, i, go * dtheta);
      add(theta_, ct_, i, go * dtheta);
      const Scalar wrapped = theta_[i] + ct_[i];
      const Scalar turn = wrapped > kPi ? Scalar(-1) : (wrapped <= -kPi ? Scalar(1) : Scalar(0));
      add(theta_, ct_, i, turn * kTwoPiHigh);
      add(theta_, ct_, i, turn * kTwoPiLow);
      add(angle_[0], cangle_[0], i, go * increment[0]);
      add(angle_[1], cangle_[1], i, go * increment[1]);
      out_.wheel_speed_right[i] = frozen ? out_.wheel_speed_right[i] : speed[0];
      out_.wheel_speed_left[i] = frozen ? out_.wheel_speed_left[i] : speed[1];
      out_.v[i] = frozen ? out_.v[i] : v;
      out_.omega[i] = frozen ? out_.omega[i] : omega;
      out_.wheel_angle[0][i] = angle_[0][i] + cangle_[0][i];
      out_.wheel_angle[1][i] = angle_[1][i] + cangle_[1][i];
      out_.x[i] = x_[i] + cx_[i];
      out_.y[i] = y_[i] + cy_[i];
      out_.theta[i] = theta_[i] + ct_[i];
      out_.heading[i] = heading_[i] + ch_[i];
    }
    return any;
  }


  /// Neumaier's compensated sum (kinematics::CompensatedSum) of lane i: sum and compensation.
  static void add(Lane& sum, Lane& compensation, int i, Scalar v) noexcept {
    const Scalar s = sum[i], t = s + v;
    compensation[i] += (s < 0 ? -s : s) >= (v < 0 ? -v : v) ? (s - t) + v : (v - t) + s;
    sum[i] = t;
  }
  /// x - x is 0 exactly when x is finite (NaN otherwise); branch-free, so it vectorises.
  static bool finite(Scalar x) noexcept { return x - x == Scalar(0); }
  static Scalar flush(Scalar v) noexcept { return (v < 0 ? -v : v) < kFlushBelow<Scalar> ? Scalar(0) : v; }

  bool configured_ = false;
  int failed_robot_ = -1;
  Scalar dt_ = 0;
  lti::Discretization method_ = lti::Discretization::kZeroOrderHold;
  std::size_t wheel_delay_ = 0, servo_delay_ = 0, wheel_head_ = 0, servo_head_ = 0;
  // Per-robot coefficients: wheel (Ad - I, Bd, Cd, Dd, increment row), servo lag, drive.
  Lane wa00_ = Lane::Zero(), wa01_ = Lane::Zero(), wa10_ = Lane::Zero(), wa11_ = Lane::Zero();
  Lane wb0_ = Lane::Zero(), wb1_ = Lane::Zero(), wc0_ = Lane::Zero(), wc1_ = Lane::Zero(), wd_ = Lane::Zero();
  Lane wg0_ = Lane::Zero(), wg1_ = Lane::Zero(), wh_ = Lane::Zero();
  Lane la_ = Lane::Zero(), lb_ = Lane::Zero(), lc_ = Lane::Ones();
  Lane radius_right_ = Lane::Ones(), radius_left_ = Lane::Ones(), half_track_ = Lane::Ones();
  // States.
  std::array<Lane, 2> wx0_{Lane::Zero(), Lane::Zero()}, wx1_{Lane::Zero(), Lane::Zero()};
  std::array<Lane, kServos> lx_{Lane::Zero(), Lane::Zero(), Lane::Zero(), Lane::Zero()};
  std::array<std::array<Lane, WheelDelayCapacity>, 2> wheel_ring_{};
  std::array<std::array<Lane, ServoDelayCapacity>, kServos> servo_ring_{};
  // Compensated sums: value = sum + compensation (x, y, wrapped and continuous heading, wheel angles).
  Lane x_ = Lane::Zero(), cx_ = Lane::Zero(), y_ = Lane::Zero(), cy_ = Lane::Zero();
  Lane theta_ = Lane::Zero(), ct_ = Lane::Zero(), heading_ = Lane::Zero(), ch_ = Lane::Zero();
  std::array<Lane, 2> angle_{Lane::Zero(), Lane::Zero()}, cangle_{Lane::Zero(), Lane::Zero()};
  std::array<bool, N> frozen_{};
  std::array<std::uint32_t, N> faults_{};
  Inputs last_{};
  Outputs out_{};
};

}  // namespace mobarm::robot
