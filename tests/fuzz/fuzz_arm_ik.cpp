// SPDX-License-Identifier: BSD-3-Clause
// Any three doubles as a tool point: IK gives angles or an error, never a NaN or a crash, and a
// reachable point comes back through FK.
#include <cmath>
#include <cstdint>
#include <cstring>

#include "mobarm/kinematics/arm.hpp"
#include "mobarm/kinematics/arm_parameter_sets.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 3 * sizeof(double) + 1) return 0;
  double p[3];
  std::memcpy(p, data, sizeof p);
  const auto set = static_cast<mobarm::kinematics::ArmParameterSet>(data[sizeof p] % 5);
  static const auto arms = [] {
    std::array<mobarm::kinematics::ArmKinematics<double>, 5> a{
        mobarm::kinematics::ArmKinematics<double>::create(
            mobarm::kinematics::arm_parameters(mobarm::kinematics::ArmParameterSet::kDefault))
            .value(),
        mobarm::kinematics::ArmKinematics<double>::create(
            mobarm::kinematics::arm_parameters(mobarm::kinematics::ArmParameterSet::kH60))
            .value(),
        mobarm::kinematics::ArmKinematics<double>::create(
            mobarm::kinematics::arm_parameters(mobarm::kinematics::ArmParameterSet::kFig30))
            .value(),
        mobarm::kinematics::ArmKinematics<double>::create(
            mobarm::kinematics::arm_parameters(mobarm::kinematics::ArmParameterSet::kArme))
            .value(),
        mobarm::kinematics::ArmKinematics<double>::create(
            mobarm::kinematics::arm_parameters(mobarm::kinematics::ArmParameterSet::kMearmLib))
            .value()};
    return a;
  }();
  const auto& arm = arms[static_cast<std::size_t>(set)];
  const auto q = arm.inverse({p[0], p[1], p[2]});
  if (!q) {
    if (q.error().code == mobarm::ErrorCode::kNonFinite) return 0;
    if (!std::isfinite(q.error().value) && q.error().code != mobarm::ErrorCode::kTriangle) __builtin_trap();
    return 0;
  }
  if (!std::isfinite(q->theta1) || !std::isfinite(q->theta2) || !std::isfinite(q->theta3) ||
      !std::isfinite(q->theta3_0))
    __builtin_trap();
  const auto back = arm.forward(q->theta1, q->theta2, q->theta3);
  if (!back) __builtin_trap();
  const double err = (back.value() - Eigen::Vector3d(p[0], p[1], p[2])).norm();
  if (!(err <= 1e-9)) __builtin_trap();
  return 0;
}
