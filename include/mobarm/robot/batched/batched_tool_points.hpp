// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// N robots' tool points from their measured servo angles, one lane per robot: what
// MeasuredToolPoint (robot/tool_point.hpp) is for one robot.  Recomputed only where the servos
// moved since the point was last computed (the arm is still for most of a run); held where the
// four-bar cannot be assembled, with kFaultToolPointUnavailable raised for that robot; then placed
// in the world from each robot's pose and mount.
//
// The forward kinematics runs in lanes (ArmKinematics::elbow_angle and tool_point over vectors)
// when every robot has the same arm, else per robot as MobileManipulator runs it.  Every call is
// noexcept and allocates nothing.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <limits>
#include <optional>

#include "mobarm/core/lanes.hpp"
#include "mobarm/kinematics/arm.hpp"
#include "mobarm/kinematics/world_frame.hpp"
#include "mobarm/robot/signals.hpp"

namespace mobarm::robot {

/// N robots' measured tool points (see the file's header).
template <typename ScalarT, int N>
class BatchedToolPoints {
 public:
  /// Arithmetic type.
  using Scalar = ScalarT;
  /// One value per robot.
  using Lane = Eigen::Array<Scalar, N, 1>;
  /// One robot's arm.
  using Arm = kinematics::ArmKinematics<Scalar>;

  /// Robot `i`'s arm and where it is mounted on the chassis [m].
  void configure(int i, const Arm& arm, const std::array<double, 3>& mount) noexcept {
    arms_[i] = arm;
    for (int k = 0; k < 3; ++k) mount_[k][i] = Scalar(mount[k]);
  }
  /// Once every robot is configured: the lanes' forward kinematics where every arm has the same
  /// geometry (ArmParameters::geometry(): the same point for the same angles).
  void share_arm_if_same() noexcept {
    same_arm_ = true;
    for (int i = 1; i < N; ++i)
      same_arm_ = same_arm_ && arms_[i]->parameters().geometry() == arms_[0]->parameters().geometry();
  }

  /// Robot `i` with its servos at `theta1`..`theta3`: its fault cleared, its point computed now
  /// as the first update would (where the four-bar cannot close, the angles are marked unseen so
  /// that the next update raises the fault).
  void reset(int i, Scalar theta1, Scalar theta2, Scalar theta3) noexcept {
    faults_[i] = kFaultNone;
    for (int k = 0; k < 3; ++k) tool_[k][i] = 0, angles_[k][i] = std::numeric_limits<Scalar>::quiet_NaN();
    elbow_[i] = 0;
    measure(i, theta1, theta2, theta3, /*raise=*/false);
  }
  /// Robot `i` at the arm's pose `home`, its point from home's own theta3_0 (not re-solved from
  /// the servo angle: MobileManipulator::reset's point to the last bit).
  void reset_home(int i, const kinematics::ArmAngles<Scalar>& home) noexcept {
    const auto tool = arms_[i]->forward_joint(home.theta1, home.theta2, home.theta3_0);
    const Scalar angles[3] = {home.theta1, home.theta2, home.theta3};
    for (int k = 0; k < 3; ++k) tool_[k][i] = tool[k], angles_[k][i] = angles[k];
    elbow_[i] = home.theta3_0;
  }

  /// Robots i .. i + W - 1 from the plants' outputs `o` (BatchedRobotPlant::Outputs: the servo
  /// angles and the pose): their tool points where the servos moved, then, with `world`, their
  /// world points (the records' only: a step that writes no records leaves them).
  template <int W, class Outputs>
  [[gnu::always_inline]] void update(int i, const Outputs& o, bool world_points = true) noexcept {
    using L = lanes::Lanes<Scalar, W>;
    using V = typename L::Vector;
    const V q[3] = {L::load(o.joint_angle[0].data() + i), L::load(o.joint_angle[1].data() + i),
                    L::load(o.joint_angle[2].data() + i)};
    const V seen[3] = {L::load(angles_[0].data() + i), L::load(angles_[1].data() + i), L::load(angles_[2].data() + i)};
    const auto moved = L::either(L::either(q[0] != seen[0], q[1] != seen[1]), q[2] != seen[2]);
    if (L::any(moved)) [[unlikely]] {
      if (same_arm_) {
        const Arm& arm = *arms_[0];
        const auto elbow = arm.template elbow_angle<V>(q[1], q[2]);
        const auto p = arm.template tool_point<V>(q[0], q[1], elbow);
        const V point[3] = {p.x, p.y, p.z};
        const auto renewed = L::both(moved, elbow.ok);
        for (int c = 0; c < 3; ++c) {
          L::store(tool_[c].data() + i, L::select(renewed, point[c], L::load(tool_[c].data() + i)));
          L::store(angles_[c].data() + i, L::select(renewed, q[c], seen[c]));
        }
        L::store(elbow_.data() + i, L::select(renewed, elbow.theta3_0, L::load(elbow_.data() + i)));
        if (!L::all(L::either(renewed, L::negate(moved)))) [[unlikely]] {
          for (int k = 0; k < L::kWidth; ++k)
            if (moved[k] && !renewed[k]) faults_[i + k] |= kFaultToolPointUnavailable;
        }
      } else {
        for (int k = 0; k < L::kWidth; ++k)
          if (moved[k]) measure(i + k, q[0][k], q[1][k], q[2][k], /*raise=*/true);
      }
    }
    if (!world_points) return;
    // The world point: the pose plus the chassis point (mount + tool) turned by theta.
    const kinematics::Point3<V> mount{L::load(mount_[0].data() + i), L::load(mount_[1].data() + i),
                                      L::load(mount_[2].data() + i)};
    const kinematics::Point3<V> tool{L::load(tool_[0].data() + i), L::load(tool_[1].data() + i),
                                     L::load(tool_[2].data() + i)};
    const auto world = kinematics::tool_point_in_world(L::load(o.x.data() + i), L::load(o.y.data() + i),
                                                       L::load(o.theta.data() + i), mount, tool);
    for (int c = 0; c < 3; ++c) L::store(world_[c].data() + i, world[c]);
  }

  /// Robot `i`'s tool point in the arm frame [m].
  [[nodiscard]] std::array<Scalar, 3> tool(int i) const noexcept { return {tool_[0][i], tool_[1][i], tool_[2][i]}; }
  /// Robot `i`'s tool point in the world [m], as the last update left it.
  [[nodiscard]] std::array<Scalar, 3> world(int i) const noexcept { return {world_[0][i], world_[1][i], world_[2][i]}; }
  /// theta3_0 of robot `i`'s tool point [rad].
  [[nodiscard]] Scalar elbow(int i) const noexcept { return elbow_[i]; }
  /// Robot `i`'s tool-point fault since its reset (kFaultToolPointUnavailable or none).
  [[nodiscard]] std::uint32_t faults(int i) const noexcept { return faults_[i]; }
  /// Coordinate `c` of the tool points in the arm frame, one lane per robot [m].
  [[nodiscard]] const Lane& tool_column(int c) const noexcept { return tool_[c]; }
  /// Coordinate `c` of the tool points in the world, one lane per robot [m].
  [[nodiscard]] const Lane& world_column(int c) const noexcept { return world_[c]; }
  /// theta3_0 of the tool points, one lane per robot [rad].
  [[nodiscard]] const Lane& elbow_column() const noexcept { return elbow_; }
  /// True when the points are computed in lanes (every robot has the same arm).
  [[nodiscard]] bool vectorised() const noexcept { return same_arm_; }

 private:
  /// Robot i's point from its servo angles, as MobileManipulator::step computes it; where the
  /// four-bar does not close the last point stays (and the fault is raised when `raise`).
  void measure(int i, Scalar theta1, Scalar theta2, Scalar theta3, bool raise) noexcept {
    const Arm& arm = *arms_[i];
    auto elbow = arm.elbow_from_servo(theta2, theta3);
    if (!elbow) {
      if (raise) faults_[i] |= kFaultToolPointUnavailable;
      return;
    }
    elbow_[i] = elbow.value();
    const auto tool = arm.forward_joint(theta1, theta2, elbow_[i]);
    const Scalar angles[3] = {theta1, theta2, theta3};
    for (int c = 0; c < 3; ++c) tool_[c][i] = tool[c], angles_[c][i] = angles[c];
  }

  std::array<std::optional<Arm>, N> arms_{};
  std::array<std::uint32_t, N> faults_{};
  bool same_arm_ = true;
  // In the arm frame and in the world, the mount, the servo angles the point was last computed
  // from and its theta3_0.
  alignas(lanes::kColumnBytes) std::array<Lane, 3> tool_{Lane::Zero(), Lane::Zero(), Lane::Zero()};
  alignas(lanes::kColumnBytes) std::array<Lane, 3> world_{Lane::Zero(), Lane::Zero(), Lane::Zero()};
  alignas(lanes::kColumnBytes) std::array<Lane, 3> mount_{Lane::Zero(), Lane::Zero(), Lane::Zero()};
  alignas(lanes::kColumnBytes) std::array<Lane, 3> angles_{Lane::Zero(), Lane::Zero(), Lane::Zero()};
  alignas(lanes::kColumnBytes) Lane elbow_ = Lane::Zero();
};

}  // namespace mobarm::robot
