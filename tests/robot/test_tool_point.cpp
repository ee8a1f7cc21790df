// SPDX-License-Identifier: BSD-3-Clause
// MeasuredToolPoint keeps work between ticks (the four-bar's sine and cosine of theta2 reused by
// the forward kinematics, the heading's kept while it holds); what it returns is the plain
// formulas' result bit for bit, whatever the sequence of angles and headings.
#include "mobarm/kinematics/world_frame.hpp"
#include "mobarm/robot/tool_point.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

using mobarm::kinematics::ArmKinematics;
using mobarm::kinematics::Pose;
using mobarm::robot::MeasuredToolPoint;

namespace {
template <typename Scalar>
bool same_bits(const Eigen::Matrix<Scalar, 3, 1>& a, const Eigen::Matrix<Scalar, 3, 1>& b) {
  return std::memcmp(a.data(), b.data(), sizeof(Scalar) * 3) == 0;
}
}  // namespace

TEMPLATE_TEST_CASE("the measured tool point is elbow_from_servo then forward_joint, bit for bit", "[robot][tool_point]",
                   float, double) {
  using Scalar = TestType;
  const ArmKinematics<Scalar> arm;
  MeasuredToolPoint<Scalar> tool;
  tool.reset(arm, {Scalar(0.1), Scalar(1.2), Scalar(1.0), Scalar(1.5)});
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> theta1(-1.5, 1.5), theta2(0.3, 2.5), theta3(0.2, 2.8);
  int assembled = 0;
  for (int k = 0; k < 20000; ++k) {
    const std::array<Scalar, 3> q{Scalar(theta1(rng)), Scalar(theta2(rng)), Scalar(theta3(rng))};
    const auto before = tool.tool();
    const bool ok = tool.update(arm, q);
    const auto elbow = arm.elbow_from_servo(q[1], q[2]);
    REQUIRE(ok == elbow.has_value());
    if (!ok) {
      CHECK(same_bits<Scalar>(tool.tool(), before));  // the last point holds
      continue;
    }
    ++assembled;
    const Scalar measured = tool.elbow();
    CHECK(std::memcmp(&elbow.value(), &measured, sizeof(Scalar)) == 0);
    CHECK(same_bits<Scalar>(tool.tool(), arm.forward_joint(q[0], q[1], elbow.value())));
  }
  CHECK(assembled > 1000);
}

TEMPLATE_TEST_CASE("the world tool point is tool_in_world at every heading, kept or not, signed zeros and NaN",
                   "[robot][tool_point]", float, double) {
  using Scalar = TestType;
  const ArmKinematics<Scalar> arm;
  MeasuredToolPoint<Scalar> tool;
  tool.reset(arm, {Scalar(0.1), Scalar(1.2), Scalar(1.0), Scalar(1.5)});
  const Eigen::Matrix<Scalar, 3, 1> mount(Scalar(0.02), Scalar(-0.01), Scalar(0.05));
  constexpr Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  const std::vector<Scalar> headings{Scalar(0.0), Scalar(0.0), Scalar(-0.0), Scalar(-0.0), Scalar(0.0),  Scalar(1.3),
                                     Scalar(1.3), nan,         nan,          Scalar(-2.9), Scalar(-2.9), Scalar(0.0)};
  for (std::size_t k = 0; k < headings.size(); ++k) {
    // The base at the origin, so that a zero's sign reaches the result.
    const Pose<Scalar> pose = Pose<Scalar>::at(Scalar(0), Scalar(0), headings[k]);
    const auto expected = mobarm::kinematics::tool_in_world(pose, mount, tool.tool());
    const auto got = tool.world(pose, mount);
    INFO("heading " << k);
    if (std::isnan(headings[k]))
      CHECK(got.array().isNaN().count() == expected.array().isNaN().count());
    else
      CHECK(same_bits<Scalar>(got, expected));
  }
}
