// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// N robots' references at the setpoints level (wheel speeds, servo angles), one lane per robot,
// and the hold that takes only finite ones: what RobotController::step(m, c) does for one robot's
// command, for a batch (BatchedManipulator::step(setpoints)).
#include <Eigen/Core>
#include <array>

#include "mobarm/core/lanes.hpp"
#include "mobarm/robot/robot_plant.hpp"

namespace mobarm::robot {

/// N robots' setpoints-level references (see the file's header).
template <typename Scalar, int N>
struct BatchedSetpoints {
  /// One value per robot.
  using Lane = Eigen::Array<Scalar, N, 1>;
  alignas(lanes::kColumnBytes) Lane wheel_reference_right = Lane::Zero();  ///< [rad/s]
  alignas(lanes::kColumnBytes) Lane wheel_reference_left = Lane::Zero();   ///< [rad/s]
  /// Servo angle references [rad].
  alignas(lanes::kColumnBytes) std::array<Lane, kServos> joint_reference{Lane::Zero(), Lane::Zero(), Lane::Zero(),
                                                                         Lane::Zero()};

  /// Takes `r`'s references where they are finite for a robot (its wheel pair and its four
  /// servos each as a whole) and keeps this one's elsewhere, calling `refused(i)` for each robot
  /// with a non-finite one.
  template <class Refused>
  void take_finite(const BatchedSetpoints& r, Refused&& refused) noexcept {
    // The common case is one pass of (x - x) == 0 over each field: finite x only.
    using Mask = Eigen::Array<bool, N, 1>;
    const Mask wheels_finite = ((r.wheel_reference_right - r.wheel_reference_right) == Scalar(0)) &&
                               ((r.wheel_reference_left - r.wheel_reference_left) == Scalar(0));
    Mask joints_finite = (r.joint_reference[0] - r.joint_reference[0]) == Scalar(0);
    for (int j = 1; j < kServos; ++j)
      joints_finite = joints_finite && ((r.joint_reference[j] - r.joint_reference[j]) == Scalar(0));
    if (wheels_finite.all() && joints_finite.all()) {
      *this = r;
      return;
    }
    for (int i = 0; i < N; ++i) {
      if (wheels_finite[i]) {
        wheel_reference_right[i] = r.wheel_reference_right[i];
        wheel_reference_left[i] = r.wheel_reference_left[i];
      }
      if (joints_finite[i])
        for (int j = 0; j < kServos; ++j) joint_reference[j][i] = r.joint_reference[j][i];
      if (!wheels_finite[i] || !joints_finite[i]) refused(i);
    }
  }
};

}  // namespace mobarm::robot
