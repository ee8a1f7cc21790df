// SPDX-License-Identifier: BSD-3-Clause
// Arm IK and FK per call (the Table 3 targets and their angles, cycled).
#include <array>
#include <cstdio>
#include <vector>

#include "harness.hpp"
#include "mobarm/kinematics/arm.hpp"

int main() {
  const mobarm::kinematics::ArmKinematics<double> arm;
  const std::array<Eigen::Vector3d, 3> targets{
      Eigen::Vector3d(0.100, 0.050, 0.100), Eigen::Vector3d(0.080, 0.070, 0.020), Eigen::Vector3d(0.020, 0.100, 0.050)};
  std::array<mobarm::kinematics::ArmAngles<double>, 3> angles;
  for (int i = 0; i < 3; ++i) angles[i] = arm.inverse(targets[i]).value();
  constexpr int kCalls = 300'000;
  std::vector<double> ik, fk, fk_joint;
  for (int r = 0; r < 15; ++r) {
    ik.push_back(mobarm::bench::seconds([&] {
                   for (int k = 0; k < kCalls; ++k) mobarm::bench::keep(arm.inverse(targets[k % 3]));
                 }) /
                 kCalls * 1e9);
    fk.push_back(mobarm::bench::seconds([&] {
                   for (int k = 0; k < kCalls; ++k) {
                     const auto& q = angles[k % 3];
                     mobarm::bench::keep(arm.forward(q.theta1, q.theta2, q.theta3));
                   }
                 }) /
                 kCalls * 1e9);
    fk_joint.push_back(mobarm::bench::seconds([&] {
                         for (int k = 0; k < kCalls; ++k) {
                           const auto& q = angles[k % 3];
                           mobarm::bench::keep(arm.forward_joint(q.theta1, q.theta2, q.theta3_0));
                         }
                       }) /
                       kCalls * 1e9);
  }
  mobarm::bench::JsonLog log("kinematics");
  log.add("arm IK (10)-(12) per call (ns)", mobarm::bench::distribution(ik), "ns");
  log.add("arm FK from servo angles, (12F) + (7)-(9) (ns)", mobarm::bench::distribution(fk), "ns");
  log.add("arm FK from joint angles, (7)-(9) (ns)", mobarm::bench::distribution(fk_joint), "ns");
  return 0;
}
