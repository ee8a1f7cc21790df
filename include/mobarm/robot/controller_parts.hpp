// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// What a RobotController is built from that is checked before it is built: the kinematics, the
// base law, the supervisor and the tuned PI laws.  Small, unlike the path the controller then
// plans into itself, so that a board's start-up can check them on its stack.
#include "mobarm/control/base_controller.hpp"
#include "mobarm/control/pi_controller.hpp"
#include "mobarm/control/supervisor.hpp"
#include "mobarm/core/error.hpp"
#include "mobarm/kinematics/arm.hpp"
#include "mobarm/kinematics/diff_drive.hpp"
#include "mobarm/robot/scenario.hpp"

namespace mobarm::robot {

/// A controller's checked parts (see the file's header).
template <typename Scalar>
struct ControllerParts {
  kinematics::ArmKinematics<Scalar> arm;   ///< the arm's kinematics
  kinematics::DiffDrive<Scalar> drive;     ///< the drive's kinematics
  control::BaseController<Scalar> base;    ///< the waypoint law
  control::Supervisor<Scalar> supervisor;  ///< the modes
  control::PiController<Scalar> wheel_pi;  ///< both wheels' law
  control::PiController<Scalar> servo_pi;  ///< every joint's law

  /// The parts of the controller of `s`, a scenario that passed Scenario::validate(); the first
  /// error otherwise.
  [[nodiscard]] static Expected<ControllerParts> of(const Scenario& s) noexcept {
    auto arm = kinematics::ArmKinematics<Scalar>::create(s.robot.arm);
    if (!arm) return arm.error();
    auto drive = kinematics::DiffDrive<Scalar>::create(s.robot.plant.drive);
    if (!drive) return drive.error();
    auto base = control::BaseController<Scalar>::create(s.robot.base, s.waypoints);
    if (!base) return base.error();
    auto supervisor = control::Supervisor<Scalar>::create(s.robot.supervisor, s.robot.plant.dt,
                                                          s.arm_targets.size() + (s.arm_path.empty() ? 0 : 1));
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
    return ControllerParts{arm.value(),        drive.value(),    base.value(),
                           supervisor.value(), wheel_pi.value(), servo_pi.value()};
  }
};

}  // namespace mobarm::robot
