// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The robot's plants as one continuous ODE, integrated by SUNDIALS between samples with the inputs
// held: a drop-in replacement for RobotPlant inside MobileManipulator, so the controllers, the
// supervisor and the delay lines run at the samples exactly as in the fixed-step core.
//
// States (13): wheel R (2), wheel L (2), wheel angles phi_R, phi_L, pose x, y, heading, servo lags (4).
// Every right-hand side comes from the model headers (StateSpace::derivative of the wheel and servo
// models, kinematics::pose_derivative, DiffDrive::twist): the same equations the fixed-step core
// discretizes, written once.
//
// Pose, two choices (PoseModel):
//   kHeldMeanTwist      per sample, first the wheels, wheel angles and lags are integrated with the
//                       pose frozen; then the unicycle ODE is integrated with the twist held at its
//                       step mean (from the wheel-angle increments).  This is the core's model, so
//                       agreement proves the implementation (ZOH, increments, exact arc).
//   kInstantaneousTwist the pose follows the instantaneous twist of the continuous wheels; the
//                       difference is the core's odometry model error, second order in dt.
// The servo's transport delay stays a DelayLine fed with the lag output at the samples: the delay is
// exact in both, and ZOH of the lag is what is being checked.

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>

#include "mobarm/core/error.hpp"
#include "mobarm/kinematics/diff_drive.hpp"
#include "mobarm/lti/delay_line.hpp"
#include "mobarm/lti/state_space.hpp"
#include "mobarm/robot/robot_plant.hpp"
#include "mobarm/robot/servo_plant.hpp"
#include "mobarm/robot/wheel_plant.hpp"
#include "mobarm/verify/integrator.hpp"

namespace mobarm::verify {

/// The robot's plants as one continuous ODE integrated by SUNDIALS between samples with the inputs held (see
/// the file's header): a drop-in RobotPlant for MobileManipulator.
class SampledDataPlant {
 public:
  /// Arithmetic type (double only).
  using Scalar = double;
  /// The inputs, as RobotPlant's.
  using Inputs = robot::PlantInputs<double>;
  /// The outputs, as RobotPlant's.
  using Outputs = robot::PlantOutputs<double>;
  /// The base pose.
  using Pose = kinematics::Pose<double>;
  static constexpr std::size_t kStates = 13;  ///< the ODE's states (see the file's header)
  enum : std::size_t { kWheelR = 0, kWheelL = 2, kPhiR = 4, kPhiL = 5, kX = 6, kY = 7, kHeading = 8, kLag = 9 };

  /// How the pose is integrated: from the held step-mean twist (as the core) or from the continuous wheels.
  enum class PoseModel { kHeldMeanTwist, kInstantaneousTwist };
  /// The integrator's method and tolerances, and the pose model.
  struct Options {
    Method method = Method::kArkodeDormandPrince;  ///< the integrator
    Tolerances tolerances{1e-13, 1e-15};           ///< its tolerances
    PoseModel pose = PoseModel::kHeldMeanTwist;    ///< the pose model
  };

  /// Host only: allocates the integrator (throws std::runtime_error if SUNDIALS cannot be set up).
  /// Build it from MobileManipulator<...>::plant_parameters(s) and hand it to create(s, plant).
  [[nodiscard]] static Expected<SampledDataPlant> create(const robot::RobotPlantParameters& p, const Options& o) {
    if (auto e = p.validate()) return *e;
    auto wheel = robot::wheel_plant_model(p.wheel);
    auto lag = robot::servo_lag_model(p.servo);
    auto drive = kinematics::DiffDrive<double>::create(p.drive);
    auto samples = lti::delay_samples(p.servo.delay_s, p.dt);
    if (!wheel) return wheel.error();
    if (!lag) return lag.error();
    if (!drive) return drive.error();
    if (!samples) return samples.error();
    auto delay = lti::DelayLine<double, robot::kServoDelayCapacity>::create(samples.value());
    if (!delay) return delay.error();
    auto wheel_samples = lti::delay_samples(p.wheel.delay_s, p.dt);
    if (!wheel_samples) {
      Error e = wheel_samples.error();
      e.parameter = "wheel.delay_s";
      return e;
    }
    auto wheel_delay = WheelDelay::create(wheel_samples.value());
    if (!wheel_delay) return wheel_delay.error();
    return SampledDataPlant(p.dt, o, wheel.value(), lag.value(), drive.value(), delay.value(), wheel_delay.value());
  }

  /// Moves the plant.
  SampledDataPlant(SampledDataPlant&&) noexcept = default;
  /// Moves the plant.
  SampledDataPlant& operator=(SampledDataPlant&&) noexcept = default;

  /// The outputs at the current sample.
  [[nodiscard]] const Outputs& outputs() const noexcept { return outputs_; }
  /// The inputs of the last step (taken as given: the reference integrates what it is handed).
  [[nodiscard]] const Inputs& applied_inputs() const noexcept { return applied_; }

  /// One sample.  A SUNDIALS failure freezes the outputs and returns kFaultIntegratorFailed
  /// (failure() says what failed); the caller decides to stop.
  std::uint32_t step(const Inputs& in) noexcept {
    if (failed_) return robot::kFaultIntegratorFailed;
    applied_ = in;
    model_->held = in;
    // A wheel dead time of whole samples delays the held voltage exactly, as WheelPlant does.
    model_->held.voltage_right = wheel_delays_[0].step(in.voltage_right);
    model_->held.voltage_left = wheel_delays_[1].step(in.voltage_left);
    // The lag output at the sample enters the delay line, as ServoPlant::step does.
    for (int j = 0; j < robot::kServos; ++j) delays_[j].step(model_->lag.c(0, 0) * y_[kLag + j]);
    const double phi_r = y_[kPhiR], phi_l = y_[kPhiL];
    const bool held_twist = model_->pose == PoseModel::kHeldMeanTwist;
    model_->stage = held_twist ? Stage::kPlantsOnly : Stage::kAll;
    if (!advance()) return robot::kFaultIntegratorFailed;
    const kinematics::WheelSpeeds<double> mean{(y_[kPhiR] - phi_r) / dt_, (y_[kPhiL] - phi_l) / dt_};
    outputs_.twist = model_->drive.twist(mean);
    if (held_twist) {
      model_->stage = Stage::kPoseOnly;
      model_->held_twist = outputs_.twist;
      if (!advance()) return robot::kFaultIntegratorFailed;
    }
    t_ += dt_;
    publish();
    return robot::kFaultNone;
  }

  /// Puts the plant at rest at `pose` with the servos at `joint_angles` [rad].
  void reset(const Pose& pose, const std::array<double, robot::kServos>& joint_angles) noexcept {
    failed_ = false;
    y_.fill(0.0);
    y_[kX] = pose.x;
    y_[kY] = pose.y;
    y_[kHeading] = pose.heading;
    for (int j = 0; j < robot::kServos; ++j) {
      y_[kLag + j] = joint_angles[j] / model_->lag.c(0, 0);
      delays_[j].reset(joint_angles[j]);
    }
    for (auto& d : wheel_delays_) d.reset();
    t_ = 0.0;
    outputs_.twist = {};
    publish();
  }

  /// Displaces the base by (dx, dy) [m] in the world frame (a push) and restarts the integrator.
  void push(double dx, double dy) noexcept {
    y_[kX] += dx;
    y_[kY] += dy;
    publish();
  }

  /// The steady command for `angle` [rad] (any joint: the servos share one model).
  [[nodiscard]] double servo_command_for(int /*joint*/, double angle) const noexcept {
    return angle / model_->lag.dc_gain()(0, 0);
  }
  /// The drive kinematics.
  [[nodiscard]] const kinematics::DiffDrive<double>& drive() const noexcept { return model_->drive; }
  /// kFaultIntegratorFailed once SUNDIALS has failed, else 0.
  [[nodiscard]] std::uint32_t faults() const noexcept { return failed_ ? robot::kFaultIntegratorFailed : 0u; }
  /// The integrator's last failure message ("" if none).
  [[nodiscard]] const char* failure() const noexcept { return integrator_->failure(); }
  /// The integrator's statistics.
  [[nodiscard]] IntegratorStats stats() const { return integrator_->stats(); }
  /// The sample period [s].
  [[nodiscard]] double dt() const noexcept { return dt_; }

 private:
  using WheelDelay = lti::DelayLine<double, robot::kWheelDelayCapacity>;
  enum class Stage { kAll, kPlantsOnly, kPoseOnly };

  /// The continuous models and the held inputs, at a stable address for the integrator's callback
  /// (the plant itself moves).
  struct Model {
    lti::StateSpace<2, 1, 1> wheel;
    lti::StateSpace<1, 1, 1> lag;
    kinematics::DiffDrive<double> drive;
    PoseModel pose;
    Inputs held{};
    Stage stage = Stage::kAll;
    kinematics::BodyTwist<double> held_twist{};

    /// The plants' right-hand side with the inputs held.
    void rhs(const double* y, double* dy) const noexcept;
  };

  SampledDataPlant(double dt, const Options& o, const lti::StateSpace<2, 1, 1>& wheel,
                   const lti::StateSpace<1, 1, 1>& lag, const kinematics::DiffDrive<double>& drive,
                   const lti::DelayLine<double, robot::kServoDelayCapacity>& delay, const WheelDelay& wheel_delay)
      : dt_(dt),
        model_(std::make_unique<Model>(Model{wheel, lag, drive, o.pose})),
        delays_{delay, delay, delay, delay},
        wheel_delays_{wheel_delay, wheel_delay} {
    Model* model = model_.get();
    integrator_ = std::make_unique<Integrator>(
        o.method, kStates, [model](double, const double* y, double* dy) { model->rhs(y, dy); }, o.tolerances);
  }

  /// One sample of the integrator from (t_, y_), restarted: the held inputs changed.
  bool advance() noexcept {
    failed_ = !integrator_->reset(t_, y_.data()) || !integrator_->advance(t_ + dt_, y_.data()).ok;
    return !failed_;
  }

  void publish() noexcept {
    const auto& c = model_->wheel.c;
    outputs_.wheel_speed_right = c(0, 0) * y_[kWheelR] + c(0, 1) * y_[kWheelR + 1];
    outputs_.wheel_speed_left = c(0, 0) * y_[kWheelL] + c(0, 1) * y_[kWheelL + 1];
    for (int j = 0; j < robot::kServos; ++j) outputs_.joint_angle[j] = delays_[j].front();
    outputs_.pose = Pose::at(y_[kX], y_[kY], y_[kHeading]);
    outputs_.wheel_angle = {y_[kPhiR], y_[kPhiL]};
  }

  double dt_;
  std::unique_ptr<Model> model_;
  std::array<lti::DelayLine<double, robot::kServoDelayCapacity>, robot::kServos> delays_;
  std::array<WheelDelay, 2> wheel_delays_;
  std::unique_ptr<Integrator> integrator_;
  std::array<double, kStates> y_{};
  double t_ = 0.0;
  Outputs outputs_{};
  Inputs applied_{};
  bool failed_ = false;
};

inline void SampledDataPlant::Model::rhs(const double* y, double* dy) const noexcept {
  if (stage == Stage::kPoseOnly) {
    for (std::size_t i = 0; i < kStates; ++i) dy[i] = 0.0;
    const Eigen::Vector3d dq = kinematics::pose_derivative(Pose{y[kX], y[kY], y[kHeading], y[kHeading]}, held_twist);
    dy[kX] = dq(0);
    dy[kY] = dq(1);
    dy[kHeading] = dq(2);
    return;
  }
  const double voltage[2] = {held.voltage_right, held.voltage_left};
  double speed[2];
  for (int side = 0; side < 2; ++side) {
    const Eigen::Vector2d x(y[kWheelR + 2 * side], y[kWheelR + 2 * side + 1]);
    const Eigen::Vector2d dx = wheel.derivative(x, Eigen::Matrix<double, 1, 1>(voltage[side]));
    dy[kWheelR + 2 * side] = dx(0);
    dy[kWheelR + 2 * side + 1] = dx(1);
    speed[side] = wheel.output(x, Eigen::Matrix<double, 1, 1>(voltage[side]))(0);
  }
  dy[kPhiR] = speed[0];
  dy[kPhiL] = speed[1];
  const auto twist = drive.twist({speed[0], speed[1]});
  const Eigen::Vector3d dq = stage == Stage::kAll
                                 ? kinematics::pose_derivative(Pose{y[kX], y[kY], y[kHeading], y[kHeading]}, twist)
                                 : Eigen::Vector3d::Zero();
  dy[kX] = dq(0);
  dy[kY] = dq(1);
  dy[kHeading] = dq(2);
  for (int j = 0; j < robot::kServos; ++j)
    dy[kLag + j] =
        lag.derivative(Eigen::Matrix<double, 1, 1>(y[kLag + j]), Eigen::Matrix<double, 1, 1>(held.servo_command[j]))(0);
}
}  // namespace mobarm::verify
