// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The tool point from what the servos measure (eq. 12F, then the forward kinematics), kept between
// ticks: recomputed only when the measured angles moved (the arm is still for most of a run, and
// FK costs half a dozen transcendental calls), and held at its last value when the four-bar
// cannot be assembled at the measured angles (the caller raises kFaultToolPointUnavailable);
// and in the world frame, from the base pose.
// What the closed loop (MobileManipulator) and the simulator's end of the link (HilSimulator)
// record.  Firmware-safe: noexcept, no allocation.
#include <array>
#include <cstring>
#include <limits>

#include <Eigen/Core>

#include "mobarm/kinematics/arm.hpp"
#include "mobarm/kinematics/world_frame.hpp"

namespace mobarm::robot {

template <typename Scalar>
/// The tool point from the measured servo angles (see the file's header).
class MeasuredToolPoint {
 public:
  /// At the arm's pose `home`.
  void reset(const kinematics::ArmKinematics<Scalar>& arm, const kinematics::ArmAngles<Scalar>& home) noexcept {
    tool_ = arm.forward_joint(home.theta1, home.theta2, home.theta3_0);
    elbow_ = home.theta3_0;
    angles_ = {home.theta1, home.theta2, home.theta3};
  }
  /// From the servo angles theta1, theta2, theta3 measured now; false when the four-bar cannot be
  /// assembled there (the last point holds).
  bool update(const kinematics::ArmKinematics<Scalar>& arm, const std::array<Scalar, 3>& servo_angles) noexcept {
    return servo_angles == angles_ || recompute(arm, servo_angles);
  }
  /// The tool point in the world frame [m] for the base at `pose` and the arm's `mount` on it
  /// (kinematics::tool_point_in_world).  The heading's sine and cosine are kept while the heading
  /// holds: an arm working at a standing base turns no sincos for it.
  [[nodiscard]] Eigen::Matrix<Scalar, 3, 1> world(const kinematics::Pose<Scalar>& pose,
                                                  const Eigen::Matrix<Scalar, 3, 1>& mount) noexcept {
    // Compared bit for bit: -0 and +0 have sines of their own signs.
    if (std::memcmp(&pose.theta, &heading_, sizeof heading_) != 0) {
      lanes::sincos<Scalar>(pose.theta, sin_heading_, cos_heading_);
      heading_ = pose.theta;
    }
    const auto p =
        kinematics::tool_point_in_world<Scalar>(pose.x, pose.y, sin_heading_, cos_heading_,
                                                {mount.x(), mount.y(), mount.z()}, {tool_.x(), tool_.y(), tool_.z()});
    return {p[0], p[1], p[2]};
  }
  /// The tool point in the arm frame [m].
  [[nodiscard]] const Eigen::Matrix<Scalar, 3, 1>& tool() const noexcept { return tool_; }
  /// theta3_0 of the measured angles (12F) [rad].
  [[nodiscard]] Scalar elbow() const noexcept { return elbow_; }

 private:
  // Out of line: the step's common path (the arm still) stays small around it.
  [[gnu::noinline]] bool recompute(const kinematics::ArmKinematics<Scalar>& arm,
                                   const std::array<Scalar, 3>& servo_angles) noexcept {
    const auto elbow = arm.template elbow_angle<Scalar>(servo_angles[1], servo_angles[2]);
    if (!elbow.ok) return false;
    elbow_ = elbow.theta3_0;
    const auto p = arm.template tool_point<Scalar>(servo_angles[0], servo_angles[1], elbow);
    tool_ = {p.x, p.y, p.z};
    angles_ = servo_angles;
    return true;
  }

  Eigen::Matrix<Scalar, 3, 1> tool_ = Eigen::Matrix<Scalar, 3, 1>::Zero();
  Scalar elbow_ = 0;
  std::array<Scalar, 3> angles_{};  // the servo angles tool_ was computed from
  // The heading world() last turned by, and its sine and cosine (NaN: none yet, and the sine
  // and cosine of a NaN heading).
  Scalar heading_ = std::numeric_limits<Scalar>::quiet_NaN();
  Scalar sin_heading_ = heading_, cos_heading_ = heading_;
};

}  // namespace mobarm::robot
