// SPDX-License-Identifier: BSD-3-Clause
// N robots' plants stepped together, structure of arrays: each state, input and output is an
// Eigen array with one lane per robot, so one step is a few dozen SIMD instructions for the whole
// batch instead of N scalar steps (a learning batch, a Monte Carlo study, a sweep).
//
// Per robot: the wheel plant's and the servo's coefficients (from the scalar RobotPlant's own
// discretisation, the one place that discretises), the drive geometry, the inputs, the outputs,
// the faults.  Shared by the batch: dt, the discretisation method, and the delays in samples (one
// ring index serves every lane); configure() refuses a batch whose delays differ.
//
// The same arithmetic per lane as RobotPlant, except sin and cos, core/lanes.hpp's (2 ulp,
// vectorisable) instead of libm's: tests/robot/test_batched_plant.cpp checks the batch against N
// RobotPlants within 1e-12 relative.  The delay rings are fixed arrays, about 1 MiB at N = 64 in
// double: construct the batch once, statically or on the heap.  step() is noexcept and allocates
// nothing.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <bit>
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
    alignas(lanes::kColumnBytes) Lane voltage_right = Lane::Zero();  ///< [V]
    alignas(lanes::kColumnBytes) Lane voltage_left = Lane::Zero();   ///< [V]
    /// Servo plant inputs, per servo.
    alignas(lanes::kColumnBytes) std::array<Lane, kServos> servo_command{Lane::Zero(), Lane::Zero(), Lane::Zero(),
                                                                         Lane::Zero()};
  };

  /// Every robot's outputs, as RobotPlant's (PlantOutputs), one lane per robot.
  struct Outputs {
    alignas(lanes::kColumnBytes) Lane wheel_speed_right = Lane::Zero();  ///< [rad/s]
    alignas(lanes::kColumnBytes) Lane wheel_speed_left = Lane::Zero();   ///< [rad/s]
    /// Wheel angles right, left [rad].
    alignas(lanes::kColumnBytes) std::array<Lane, 2> wheel_angle{Lane::Zero(), Lane::Zero()};
    /// Servo angles [rad].
    alignas(lanes::kColumnBytes) std::array<Lane, kServos> joint_angle{Lane::Zero(), Lane::Zero(), Lane::Zero(),
                                                                       Lane::Zero()};
    alignas(lanes::kColumnBytes) Lane x = Lane::Zero();        ///< [m]
    alignas(lanes::kColumnBytes) Lane y = Lane::Zero();        ///< [m]
    alignas(lanes::kColumnBytes) Lane theta = Lane::Zero();    ///< heading wrapped to (-pi, pi] [rad]
    alignas(lanes::kColumnBytes) Lane heading = Lane::Zero();  ///< heading, continuous [rad]
    alignas(lanes::kColumnBytes) Lane v = Lane::Zero();        ///< forward speed, mean over the last step [m/s]
    alignas(lanes::kColumnBytes) Lane omega = Lane::Zero();    ///< yaw rate, mean over the last step [rad/s]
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
          return Error{ErrorCode::kOutOfRange, "discretization (one for the whole batch)", double(p[i].discretization),
                       double(method_), double(method_)};
        if (servo_delay != servo_delay_)
          return Error{ErrorCode::kOutOfRange, "servo.delay_s [samples] (one for the whole batch)", double(servo_delay),
                       double(servo_delay_), double(servo_delay_)};
        if (wheel_delay != wheel_delay_)
          return Error{ErrorCode::kOutOfRange, "wheel.delay_s [samples] (one for the whole batch)", double(wheel_delay),
                       double(wheel_delay_), double(wheel_delay_)};
      }
      wheel_law_.set(i, wheel.law());
      lag_law_.set(i, servo.lag_law());
      drive_.set(i, plant->drive().geometry());
    }
    failed_robot_ = -1;
    configured_ = true;
    level_ = lanes::widest_supported();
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
    const auto lag = lag_law_.get(i);
    for (int j = 0; j < kServos; ++j) {
      const Scalar angle = joint_angles[j];
      lx_[j][i] = angle / lag.c;  // steady state of the lag
      for (auto& slot : servo_ring_[j]) slot[i] = angle;
      last_.servo_command[j][i] = servo_command_for(i, angle);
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
    frozen_[i] = finite ? Scalar(0) : Scalar(1);
    if (!finite) faults_[i] = kFaultNonFiniteState;
  }

  /// Applies every robot's inputs for one step.  A robot whose inputs are not finite holds its last
  /// finite ones (kFaultNonFiniteInput); one whose state leaves the finite range freezes its last
  /// finite outputs (kFaultNonFiniteState).  Returns true when any robot raised a fault this step.
  /// Precondition: configured().
  bool step(const Inputs& in) noexcept {
    std::uint32_t any = 0;
    lanes::dispatch(level_, [&]<int kBytes>() MOBARM_INLINE_LAMBDA { any = step_at<kBytes>(in); });
    // The rings advance for every robot (a frozen robot's outputs no longer read them).
    if (wheel_delay_ != 0) wheel_head_ = wheel_head_ + 1 == wheel_delay_ ? 0 : wheel_head_ + 1;
    if (servo_delay_ != 0) servo_head_ = servo_head_ + 1 == servo_delay_ ? 0 : servo_head_ + 1;
    return any != 0;
  }

  /// Runs step() with the vector code of `level` from now on (configure() picks the widest the CPU
  /// has); kUnsupported when this CPU or build lacks it.  The results agree to rounding (the
  /// x86-64-v3 and v4 versions fuse multiply-adds).
  [[nodiscard]] std::optional<Error> select_instruction_level(lanes::InstructionLevel level) noexcept {
    if (!lanes::runnable(level))
      return Error{ErrorCode::kUnsupported, "instruction_level", double(static_cast<int>(level))};
    level_ = level;
    return std::nullopt;
  }
  /// The vector code step() runs.
  [[nodiscard]] lanes::InstructionLevel instruction_level() const noexcept { return level_; }

  /// Displaces robot `i` by (dx, dy) [m] in the world frame (a push), as RobotPlant::push.
  void push(int i, Scalar dx, Scalar dy) noexcept {
    if (frozen_[i] != Scalar(0)) return;
    add(x_, cx_, i, dx);
    add(y_, cy_, i, dy);
    out_.x[i] = x_[i] + cx_[i];
    out_.y[i] = y_[i] + cy_[i];
  }

  /// Every robot's outputs at the current tick.
  [[nodiscard]] const Outputs& outputs() const noexcept { return out_; }
  /// The inputs the last step applied (after the non-finite hold).
  [[nodiscard]] const Inputs& applied_inputs() const noexcept { return last_; }
  /// Robot `i`'s outputs now, as RobotPlant::outputs gives them.
  [[nodiscard]] PlantOutputs<Scalar> measurement(int i) const noexcept {
    PlantOutputs<Scalar> m;
    m.wheel_speed_right = out_.wheel_speed_right[i];
    m.wheel_speed_left = out_.wheel_speed_left[i];
    m.wheel_angle = {out_.wheel_angle[0][i], out_.wheel_angle[1][i]};
    for (int j = 0; j < kServos; ++j) m.joint_angle[j] = out_.joint_angle[j][i];
    m.pose = {out_.x[i], out_.y[i], out_.theta[i], out_.heading[i]};
    m.twist = {out_.v[i], out_.omega[i]};
    return m;
  }
  /// Robot `i`'s inputs as the last step applied them, as RobotPlant::applied_inputs gives them.
  [[nodiscard]] PlantInputs<Scalar> applied_input(int i) const noexcept {
    PlantInputs<Scalar> u;
    u.voltage_right = last_.voltage_right[i];
    u.voltage_left = last_.voltage_left[i];
    for (int j = 0; j < kServos; ++j) u.servo_command[j] = last_.servo_command[j][i];
    return u;
  }
  /// Robot `i`'s fault bits since its reset (FAULT_*).
  [[nodiscard]] std::uint32_t faults(int i) const noexcept { return faults_[i]; }
  /// Adds `bits` to robot `i`'s faults (a fault its controller found, e.g. a non-finite command).
  void raise(int i, std::uint32_t bits) noexcept { faults_[i] |= bits; }
  /// The steady command that holds robot `i`'s servos at `angle` [rad].
  [[nodiscard]] Scalar servo_command_for(int i, Scalar angle) const noexcept {
    const auto lag = lag_law_.get(i);
    return angle * -lag.a / (lag.b * lag.c);
  }
  /// The tick [s].
  [[nodiscard]] Scalar dt() const noexcept { return dt_; }

 private:
  /// The delay rings' current slots (one lane per robot).
  struct Rings {
    Scalar* wheel[2] = {nullptr, nullptr};
    Scalar* servo_write[kServos] = {};
    const Scalar* servo_read[kServos] = {};
  };

  /// One step of every robot with vectors of `kBytes`, for the batch's combination of delays.
  /// Returns the union of the raised faults.
  template <int kBytes>
  [[gnu::always_inline]] std::uint32_t step_at(const Inputs& in) noexcept {
    Rings rings;
    if (wheel_delay_ != 0) {
      rings.wheel[0] = wheel_ring_[0][wheel_head_].data();
      rings.wheel[1] = wheel_ring_[1][wheel_head_].data();
    }
    if (servo_delay_ != 0) {
      const std::size_t servo_next = servo_head_ + 1 == servo_delay_ ? 0 : servo_head_ + 1;
      for (int j = 0; j < kServos; ++j) {
        rings.servo_write[j] = servo_ring_[j][servo_head_].data();
        rings.servo_read[j] = servo_ring_[j][servo_next].data();
      }
    }
    // The delays are tested per vector, not compiled into variants: a predictable branch costs
    // less than four copies of every kernel.
    std::uint32_t any = 0;
    lanes::for_chunks<lanes::batch_width<Scalar>(kBytes, N), N>(
        [&]<int W>(int i) MOBARM_INLINE_LAMBDA { any |= step_chunk<W>(i, in, rings); });
    return any;
  }

  /// Robots i .. i + W - 1, one vector of them.  Nearly every step of nearly every batch has all
  /// inputs finite and no robot frozen: that step runs without a select or a load of the values a
  /// fault would hold (the plain kernel).  A vector with a fault in it, or one the plain kernel
  /// finds turning non-finite, runs the holding kernel instead; the plain one stores nothing before
  /// it knows, so the holding one starts from the same state.
  template <int W>
  [[gnu::always_inline]] std::uint32_t step_chunk(int i, const Inputs& in, const Rings& rings) noexcept {
    using L = lanes::Lanes<Scalar, W>;
    Mask<L> finite_in =
        L::both(L::finite(L::load(in.voltage_right.data() + i)), L::finite(L::load(in.voltage_left.data() + i)));
    for (int j = 0; j < kServos; ++j)
      finite_in = L::both(finite_in, L::finite(L::load(in.servo_command[j].data() + i)));
    if (!L::any(L::either(L::negate(finite_in), L::load(frozen_.data() + i) != Scalar(0)))) [[likely]] {
      if (const auto done = step_kernel<W, false>(i, in, rings)) return *done;
    }
    return *step_kernel<W, true>(i, in, rings);
  }

  template <typename L>
  using Mask = typename L::Mask;

  /// RobotPlant's step for robots i .. i + W - 1: the same laws (wheel_step, lag_step, body_twist,
  /// arc, the compensated sums and heading wrap) on vectors of robots, every branch a select.
  /// `kHolding`: a robot with non-finite inputs holds its last ones, a frozen robot keeps every
  /// state and output, faults are recorded.  Without it (the plain kernel): every input is taken
  /// and every state advanced, and when any result is not finite nothing is stored and the result
  /// is empty, for the holding kernel to run.
  template <int W, bool kHolding>
  [[gnu::always_inline]] std::optional<std::uint32_t> step_kernel(int i, const Inputs& in,
                                                                  const Rings& rings) noexcept {
    using L = lanes::Lanes<Scalar, W>;
    using V = typename L::Vector;
    const V zero = L::splat(0), one = L::splat(1);

    // Inputs: the new ones if all six are finite, else the last (the holding kernel only).
    V voltage[2] = {L::load(in.voltage_right.data() + i), L::load(in.voltage_left.data() + i)};
    V command[kServos];
    for (int j = 0; j < kServos; ++j) command[j] = L::load(in.servo_command[j].data() + i);
    Mask<L> finite_in{};
    if constexpr (kHolding) {
      finite_in = L::both(L::finite(voltage[0]), L::finite(voltage[1]));
      for (int j = 0; j < kServos; ++j) finite_in = L::both(finite_in, L::finite(command[j]));
      voltage[0] = L::select(finite_in, voltage[0], L::load(last_.voltage_right.data() + i));
      voltage[1] = L::select(finite_in, voltage[1], L::load(last_.voltage_left.data() + i));
      for (int j = 0; j < kServos; ++j)
        command[j] = L::select(finite_in, command[j], L::load(last_.servo_command[j].data() + i));
    }
    // Wheels: the voltage after the dead time, the exact angle increment, the ZOH step.
    const auto wheel = wheel_law_.template load<V>(i);
    V increment[2], next0[2], next1[2], speed[2];
    for (int w = 0; w < 2; ++w) {
      // The ring's slot is read here and written at the end: a write would not survive a rerun.
      const V u = rings.wheel[w] != nullptr ? L::load(rings.wheel[w] + i) : voltage[w];
      next0[w] = L::load(wx0_[w].data() + i), next1[w] = L::load(wx1_[w].data() + i);
      increment[w] = wheel_step(wheel, next0[w], next1[w], u);
      speed[w] = wheel_speed(wheel, next0[w], next1[w]);
    }
    // Servos: the lag, then the delay line (its front is the measured angle).  The line's write
    // comes before its read (with a delay of one sample they are the same slot) and is the same
    // on a rerun: the lag's output from the state before the step.
    const auto lag_law = lag_law_.template load<V>(i);
    V lag[kServos], angle[kServos];
    for (int j = 0; j < kServos; ++j) {
      lag[j] = L::load(lx_[j].data() + i);
      const V lag_out = lag_step(lag_law, lag[j], command[j]);
      if (rings.servo_read[j] != nullptr) {
        L::store(rings.servo_write[j] + i, lag_out);
        angle[j] = L::load(rings.servo_read[j] + i);
      } else {
        angle[j] = lag_law.c * lag[j];
      }
    }
    // Pose: eq. 4 on the mean wheel speeds, the exact arc.
    const auto drive = drive_.template load<V>(i);
    const kinematics::WheelSpeeds<V> mean{increment[0] / dt_, increment[1] / dt_};
    const auto twist = kinematics::body_twist(mean, drive.radius_right, drive.radius_left, drive.half_track);
    const auto d = kinematics::arc<V>(L::load(out_.theta.data() + i), twist, dt_);
    Mask<L> healthy_now = L::both(L::both(L::finite(speed[0]), L::finite(speed[1])),
                                  L::both(L::both(L::finite(d.dx), L::finite(d.dy)), L::finite(d.dtheta)));
    for (int j = 0; j < kServos; ++j) healthy_now = L::both(healthy_now, L::finite(angle[j]));

    // From here on the step is committed.
    std::uint32_t any = 0;
    Mask<L> frozen{};
    if constexpr (kHolding) {
      frozen = L::either(L::load(frozen_.data() + i) != Scalar(0), L::negate(healthy_now));
      L::store(frozen_.data() + i, L::select(frozen, one, zero));
      for (int k = 0; k < W; ++k) {
        const std::uint32_t raised =
            (finite_in[k] ? 0u : kFaultNonFiniteInput) | (frozen[k] ? kFaultNonFiniteState : 0u);
        faults_[static_cast<std::size_t>(i + k)] |= raised;
        any |= raised;
      }
    } else if (!L::all(healthy_now)) [[unlikely]] {
      return std::nullopt;
    }
    // The value a frozen robot keeps (the holding kernel), else the step's.
    const auto next = [&](const Scalar* held, const V& value) MOBARM_INLINE_LAMBDA {
      if constexpr (kHolding)
        return L::select(frozen, L::load(held), value);
      else
        return value;
    };
    const auto moved = [&](const V& value) MOBARM_INLINE_LAMBDA {
      if constexpr (kHolding)
        return L::select(frozen, zero, value);
      else
        return value;
    };
    L::store(last_.voltage_right.data() + i, voltage[0]);
    L::store(last_.voltage_left.data() + i, voltage[1]);
    for (int j = 0; j < kServos; ++j) L::store(last_.servo_command[j].data() + i, command[j]);
    for (int w = 0; w < 2; ++w) {
      if (rings.wheel[w] != nullptr) L::store(rings.wheel[w] + i, voltage[w]);
      L::store(wx0_[w].data() + i, next(wx0_[w].data() + i, next0[w]));
      L::store(wx1_[w].data() + i, next(wx1_[w].data() + i, next1[w]));
    }
    for (int j = 0; j < kServos; ++j) {
      L::store(lx_[j].data() + i, next(lx_[j].data() + i, lag[j]));
      L::store(out_.joint_angle[j].data() + i, next(out_.joint_angle[j].data() + i, angle[j]));
    }
    L::store(out_.x.data() + i, accumulate<L>(i, x_, cx_, moved(d.dx)));
    L::store(out_.y.data() + i, accumulate<L>(i, y_, cy_, moved(d.dy)));
    L::store(out_.heading.data() + i, accumulate<L>(i, heading_, ch_, moved(d.dtheta)));
    {
      V theta = L::load(theta_.data() + i), compensation = L::load(ct_.data() + i);
      lanes::compensated_add(theta, compensation, moved(d.dtheta));
      kinematics::wrap_compensated_heading(theta, compensation);
      L::store(theta_.data() + i, theta);
      L::store(ct_.data() + i, compensation);
      L::store(out_.theta.data() + i, theta + compensation);
    }
    for (int w = 0; w < 2; ++w)
      L::store(out_.wheel_angle[w].data() + i, accumulate<L>(i, angle_[w], cangle_[w], moved(increment[w])));
    L::store(out_.wheel_speed_right.data() + i, next(out_.wheel_speed_right.data() + i, speed[0]));
    L::store(out_.wheel_speed_left.data() + i, next(out_.wheel_speed_left.data() + i, speed[1]));
    L::store(out_.v.data() + i, next(out_.v.data() + i, twist.v));
    L::store(out_.omega.data() + i, next(out_.omega.data() + i, twist.omega));
    return any;
  }

  /// Adds `value` to the compensated sums of robots i .. i + W - 1; returns their values.
  template <typename L>
  [[gnu::always_inline]] static typename L::Vector accumulate(int i, Lane& sum_lane, Lane& compensation_lane,
                                                              const typename L::Vector& value) noexcept {
    typename L::Vector sum = L::load(sum_lane.data() + i), compensation = L::load(compensation_lane.data() + i);
    lanes::compensated_add(sum, compensation, value);
    L::store(sum_lane.data() + i, sum);
    L::store(compensation_lane.data() + i, compensation);
    return sum + compensation;
  }

  /// The compensated sum of lane i alone (push(), outside the vector loop).
  static void add(Lane& sum, Lane& compensation, int i, Scalar v) noexcept {
    lanes::compensated_add(sum[i], compensation[i], v);
  }

  bool configured_ = false;
  int failed_robot_ = -1;
  Scalar dt_ = 0;
  lti::Discretization method_ = lti::Discretization::kZeroOrderHold;
  lanes::InstructionLevel level_ = lanes::InstructionLevel::kBuild;
  std::size_t wheel_delay_ = 0, servo_delay_ = 0, wheel_head_ = 0, servo_head_ = 0;
  // Per-robot coefficients: the wheel, the servo lag, the drive.
  lanes::Columns<WheelLaw, Scalar, N> wheel_law_;
  lanes::Columns<LagLaw, Scalar, N> lag_law_;
  lanes::Columns<kinematics::DriveGeometry, Scalar, N> drive_;
  // States.
  alignas(lanes::kColumnBytes) std::array<Lane, 2> wx0_{Lane::Zero(), Lane::Zero()}, wx1_{Lane::Zero(), Lane::Zero()};
  alignas(lanes::kColumnBytes) std::array<Lane, kServos> lx_{Lane::Zero(), Lane::Zero(), Lane::Zero(), Lane::Zero()};
  alignas(lanes::kColumnBytes) std::array<std::array<Lane, WheelDelayCapacity>, 2> wheel_ring_{};
  alignas(lanes::kColumnBytes) std::array<std::array<Lane, ServoDelayCapacity>, kServos> servo_ring_{};
  // Compensated sums: value = sum + compensation (x, y, wrapped and continuous heading, wheel angles).
  alignas(lanes::kColumnBytes) Lane x_ = Lane::Zero(), cx_ = Lane::Zero(), y_ = Lane::Zero(), cy_ = Lane::Zero();
  alignas(lanes::kColumnBytes) Lane theta_ = Lane::Zero(), ct_ = Lane::Zero(), heading_ = Lane::Zero(),
                                    ch_ = Lane::Zero();
  alignas(lanes::kColumnBytes) std::array<Lane, 2> angle_{Lane::Zero(), Lane::Zero()}, cangle_{Lane::Zero(),
                                                                                               Lane::Zero()};
  alignas(lanes::kColumnBytes) Lane frozen_ =
      Lane::Zero();  // 1 where the robot froze (a lane, so that the step loads it as a vector)
  std::array<std::uint32_t, N> faults_{};
  alignas(lanes::kColumnBytes) Inputs last_{};
  alignas(lanes::kColumnBytes) Outputs out_{};
};

}  // namespace mobarm::robot
