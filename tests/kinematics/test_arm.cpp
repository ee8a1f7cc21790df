// SPDX-License-Identifier: BSD-3-Clause
#include "mobarm/kinematics/arm.hpp"
#include "mobarm/kinematics/arm_parameter_sets.hpp"
#include "mobarm/kinematics/world_frame.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <numbers>
#include <random>

#include "support/tolerances.hpp"

using namespace mobarm::kinematics;
using Catch::Matchers::Contains;
using mobarm::ErrorCode;
using mobarm::test::kClosedFormRel;
using mobarm::test::kDozensOfRoundings;
using mobarm::test::kFewRoundings;
using mobarm::test::kFloatArmM;
using mobarm::test::kFloatArmRad;
using mobarm::test::kPrintedThreeDecimals;
using mobarm::test::kRoundTripAbs;
using mobarm::test::kThreeDecimalRounding;
using mobarm::test::message_of;

namespace {
constexpr double kPi = std::numbers::pi;
const Eigen::Vector3d kTargetsMm[3] = {{100, 50, 100}, {80, 70, 20}, {20, 100, 50}};

struct Row {
  ArmParameterSet set;
  double angles_deg[3][4];  // (theta1, theta2, theta3_0, theta3) per target
};
}  // namespace

TEST_CASE("Table 3 targets give the angles of docs/model.md section 8 (DEFAULT, H60)", "[kinematics][arm][ik]") {
  const Row rows[] = {
      {ArmParameterSet::kDefault,
       {{123.479, 100.531, 63.993, 116.474}, {139.012, 110.928, 112.231, 32.162}, {177.543, 97.894, 103.546, 59.748}}},
      {ArmParameterSet::kH60,
       {{123.479, 105.148, 102.578, 54.017}, {139.012, 151.441, 106.535, 1.397}, {177.543, 129.203, 114.944, 8.804}}},
  };
  for (const auto& row : rows) {
    const ArmKinematics<double> arm(arm_parameters(row.set));
    for (int t = 0; t < 3; ++t) {
      auto q = arm.inverse(kTargetsMm[t] * 1e-3);
      REQUIRE(q);
      // The table is rounded to 1e-3 degree.
      CHECK(std::abs(degrees(q->theta1) - row.angles_deg[t][0]) <= kThreeDecimalRounding);
      CHECK(std::abs(degrees(q->theta2) - row.angles_deg[t][1]) <= kThreeDecimalRounding);
      CHECK(std::abs(degrees(q->theta3_0) - row.angles_deg[t][2]) <= kThreeDecimalRounding);
      CHECK(std::abs(degrees(q->theta3) - row.angles_deg[t][3]) <= kThreeDecimalRounding);
    }
  }
}

TEST_CASE("FIG30, ARME and MEARM_LIB report the failing limit of docs/model.md section 8", "[kinematics][arm][ik]") {
  struct Expect {
    ArmParameterSet set;
    int target;
    double s_mm;
  };
  const Expect fails[] = {{ArmParameterSet::kFig30, 0, 62.5},    {ArmParameterSet::kFig30, 1, 65.0},
                          {ArmParameterSet::kFig30, 2, 47.9},    {ArmParameterSet::kArme, 0, 43.4},
                          {ArmParameterSet::kArme, 1, 41.7},     {ArmParameterSet::kArme, 2, 14.5},
                          {ArmParameterSet::kMearmLib, 1, 39.5}, {ArmParameterSet::kMearmLib, 2, 59.7}};
  for (const auto& f : fails) {
    const ArmKinematics<double> arm(arm_parameters(f.set));
    auto q = arm.inverse(kTargetsMm[f.target] * 1e-3);
    REQUIRE_FALSE(q);
    CHECK(q.error().code == ErrorCode::kFourBarClosure);
    // docs/model.md rounds to 0.1 mm (its 62.5 for FIG30 target 1 is 62.4496 mm, so the margin is 0.06).
    CHECK(q.error().value * 1e3 == Approx(f.s_mm).margin(0.06));
    CHECK(q.error().bound * 1e3 == Approx(74.524).margin(kPrintedThreeDecimals));
    CHECK(q.error().bound2 * 1e3 == Approx(151.773).margin(kPrintedThreeDecimals));
    CHECK_THAT(message_of(q.error()), Contains("four-bar closure") && Contains("s = "));
  }
  const ArmKinematics<double> lib(arm_parameters(ArmParameterSet::kMearmLib));
  auto first = lib.inverse(kTargetsMm[0] * 1e-3);
  REQUIRE(first);
  CHECK(degrees(first->theta2) == Approx(63.317).margin(kPrintedThreeDecimals));
  CHECK(degrees(first->theta3) == Approx(106.220).margin(kPrintedThreeDecimals));
}

TEST_CASE("IK reports each workspace limit, never a NaN", "[kinematics][arm][ik][errors]") {
  const ArmKinematics<double> arm;
  SECTION("asin domain") {
    auto q = arm.inverse({0.005 + 0.001, 0.002, 0.05});
    REQUIRE_FALSE(q);
    CHECK(q.error().code == ErrorCode::kAsinDomain);
    CHECK_THAT(message_of(q.error()), Contains("asin domain") && Contains("d5 = 0.0107"));
  }
  SECTION("triangle") {
    auto q = arm.inverse({0.5, 0.0, 0.0});
    REQUIRE_FALSE(q);
    CHECK(q.error().code == ErrorCode::kTriangle);
    CHECK_THAT(message_of(q.error()), Contains("triangle") && Contains("0.16"));
  }
  SECTION("servo range") {
    // Straight ahead along -Y_a and up: reachable geometrically but theta1 < 0... pick a point
    // behind the arm frame so that theta1 leaves [0, pi].
    auto q = arm.inverse({-0.08, -0.03, 0.05});
    REQUIRE_FALSE(q);
    CHECK(q.error().code == ErrorCode::kServoRange);
    CHECK(std::string(q.error().parameter) == "theta1");
  }
  SECTION("non-finite target") {
    auto q = arm.inverse({std::nan(""), 0.05, 0.05});
    REQUIRE_FALSE(q);
    CHECK(q.error().code == ErrorCode::kNonFinite);
  }
  SECTION("on the yaw circle") {
    // rho_xy == d5 exactly: the tool would sit on the yaw axis' offset circle, no reach left.
    auto q = arm.inverse({0.005 + 0.0107, 0.0, 0.05});
    REQUIRE_FALSE(q);
    // Rounding of rho_xy decides which of the first two checks reports it; both say why.
    CHECK((q.error().code == ErrorCode::kAsinDomain || q.error().code == ErrorCode::kBehindYawAxis));
  }
  CHECK_THROWS_AS(mobarm::throw_error(arm.inverse({0.5, 0.0, 0.0}).error()), mobarm::UnreachableError);
}

TEST_CASE("FK(IK(p)) = p on a 10 mm grid of the reachable workspace, every named set", "[kinematics][arm]") {
  for (auto name : kArmParameterSetNames) {
    const ArmKinematics<double> arm(arm_parameters(*arm_parameter_set(name)));
    int reachable = 0;
    double worst_joint = 0.0, worst_servo = 0.0;
    for (int i = -200; i <= 200; i += 10)
      for (int j = -200; j <= 200; j += 10)
        for (int k = -200; k <= 200; k += 10) {
          const Eigen::Vector3d p(i * 1e-3, j * 1e-3, k * 1e-3);
          auto q = arm.inverse(p);
          if (!q) continue;
          ++reachable;
          worst_joint = std::max(worst_joint, (arm.forward_joint(q->theta1, q->theta2, q->theta3_0) - p).norm());
          auto through_servos = arm.forward(q->theta1, q->theta2, q->theta3);
          REQUIRE(through_servos);
          worst_servo = std::max(worst_servo, (through_servos.value() - p).norm());
        }
    INFO(name << ": " << reachable << " reachable points");
    CHECK(reachable > 500);
    CHECK(worst_joint <= kClosedFormRel);
    CHECK(worst_servo <= kClosedFormRel);
  }
}

TEST_CASE("IK(FK(q)) = q over 10,000 random admissible configurations", "[kinematics][arm]") {
  const ArmKinematics<double> arm;
  std::mt19937 rng(20261212u);
  std::uniform_real_distribution<double> servo(0.0, kPi);
  std::uniform_real_distribution<double> elbow(radians(36.91), radians(124.47));
  int tested = 0;
  double worst = 0.0;
  while (tested < 10'000) {
    ArmAngles<double> q{servo(rng), servo(rng), 0.0, elbow(rng)};
    auto theta3 = arm.servo_from_elbow(q.theta2, q.theta3_0);
    if (!theta3 || theta3.value() < 0.0 || theta3.value() > kPi) continue;
    q.theta3 = theta3.value();
    // Admissible: the tool in front of the yaw axis (r + l1 + l5 > 0), the branch IK takes.
    const double r = -0.08 * std::cos(q.theta2) - 0.08 * std::cos(q.theta2 + q.theta3_0);
    if (!(r + 0.0151 > 0.0)) continue;
    const Eigen::Vector3d p = arm.forward_joint(q.theta1, q.theta2, q.theta3_0);
    auto back = arm.inverse(p);
    REQUIRE(back);
    ++tested;
    worst = std::max({worst, std::abs(back->theta1 - q.theta1), std::abs(back->theta2 - q.theta2),
                      std::abs(back->theta3 - q.theta3), std::abs(back->theta3_0 - q.theta3_0)});
  }
  CHECK(worst <= kRoundTripAbs);
}

TEST_CASE("the four-bar and the tool point on lanes equal forward() to rounding, and fail where it fails",
          "[kinematics][arm][lanes]") {
  // Servo angles over two turns: the four-bar closes on part of that, on either branch or none.
  const ArmKinematics<double> arm;
  std::mt19937 rng(7u);
  std::uniform_real_distribution<double> angle(-2 * kPi, 2 * kPi);
  using L = mobarm::lanes::Lanes<double, 4>;
  int closed = 0, open = 0;
  double worst = 0.0;
  for (int rep = 0; rep < 20'000; ++rep) {
    L::Vector q1, q2, q3;
    for (int k = 0; k < 4; ++k) q1[k] = angle(rng), q2[k] = angle(rng), q3[k] = angle(rng);
    const auto elbow = arm.elbow_angle<L::Vector>(q2, q3);
    const auto ok = elbow.ok;
    const auto point = arm.tool_point<L::Vector>(q1, q2, elbow.theta3_0);
    const L::Vector x = point.x, y = point.y, z = point.z;
    for (int k = 0; k < 4; ++k) {
      const auto p = arm.forward(q1[k], q2[k], q3[k]);
      INFO("theta = " << q1[k] << ", " << q2[k] << ", " << q3[k]);
      REQUIRE(bool(p) == (ok[k] != 0));
      if (!p) {
        ++open;
        continue;
      }
      ++closed;
      worst = std::max({worst, std::abs(x[k] - p->x()), std::abs(y[k] - p->y()), std::abs(z[k] - p->z())});
    }
  }
  CHECK(closed > 10'000);
  CHECK(open > 10'000);
  CHECK(worst < kFewRoundings);  // metres: a few ulps of the 0.2 m the tool reaches
}

TEST_CASE("one robot's four-bar and tool point are the laws the lanes run, bit for bit", "[kinematics][arm][lanes]") {
  // The scalar instantiation of the same law: forward() is elbow_angle<double> then
  // tool_point<double>, so the one-lane vector (the lanes' sincos and atan2) differs only by their
  // polynomials, within a few ulp.
  const ArmKinematics<double> arm;
  std::mt19937 rng(11u);
  std::uniform_real_distribution<double> angle(0.2, 2.9);
  using One = mobarm::lanes::Lanes<double, 1>;
  double worst = 0.0;
  for (int rep = 0; rep < 5'000; ++rep) {
    const double q1 = angle(rng), q2 = angle(rng), q3 = angle(rng);
    const auto elbow = arm.elbow_angle<double>(q2, q3);
    const auto want = arm.forward(q1, q2, q3);
    REQUIRE(bool(want) == elbow.ok);
    if (!want) continue;
    const auto p = arm.tool_point<double>(q1, q2, elbow.theta3_0);
    REQUIRE(p.x == want->x());
    REQUIRE(p.y == want->y());
    REQUIRE(p.z == want->z());
    const auto lane = arm.elbow_angle<One::Vector>(One::splat(q2), One::splat(q3));
    worst = std::max(worst, std::abs(lane.theta3_0[0] - elbow.theta3_0));
  }
  CHECK(worst < kDozensOfRoundings);
}

TEST_CASE("(12F) inverts (12)", "[kinematics][arm][four_bar]") {
  const ArmKinematics<double> arm;
  double worst = 0.0;
  for (double theta2 = 0.2; theta2 < 3.0; theta2 += 0.1)
    for (double theta3_0 = radians(37.0); theta3_0 < radians(124.4); theta3_0 += 0.05) {
      auto theta3 = arm.servo_from_elbow(theta2, theta3_0);
      REQUIRE(theta3);
      auto back = arm.elbow_from_servo(theta2, theta3.value());
      REQUIRE(back);
      worst = std::max(worst, std::abs(back.value() - theta3_0));
    }
  CHECK(worst < kClosedFormRel);
}

TEST_CASE("parallelogram four-bar: theta3 = 3pi/2 - theta2 - theta3_0", "[kinematics][arm][four_bar]") {
  ArmParameters p;
  p.l3_inner = p.l3_outer = 0.035;
  p.l4 = p.l2;
  const ArmKinematics<double> arm(p);
  for (double theta2 = 0.3; theta2 < 2.9; theta2 += 0.2)
    for (double theta3_0 = 0.2; theta3_0 < 2.9; theta3_0 += 0.2) {
      auto theta3 = arm.servo_from_elbow(theta2, theta3_0);
      REQUIRE(theta3);
      CHECK(theta3.value() == Approx(1.5 * kPi - theta2 - theta3_0).margin(kClosedFormRel));
    }
}

TEST_CASE("the home pose matches docs/model.md section 8", "[kinematics][arm]") {
  const ArmKinematics<double> arm;
  const auto& home = arm.parameters().home;
  auto theta3 = arm.servo_from_elbow(home[1], home[2]);
  REQUIRE(theta3);
  CHECK(degrees(theta3.value()) == Approx(88.140).margin(kPrintedThreeDecimals));
  const Eigen::Vector3d p = arm.forward_joint(home[0], home[1], home[2]) * 1e3;
  CHECK(p.x() == Approx(100.1).margin(0.05));
  CHECK(p.y() == Approx(-10.7).margin(0.05));
  CHECK(p.z() == Approx(80.0).margin(0.05));
  // The wrist point lies on u at distance r + l1 (docs/model.md (W)).
  const Eigen::Vector3d tool = arm.forward_joint(home[0], home[1], home[2]);
  const Eigen::Vector3d wrist = arm.wrist_point(home[0], tool);
  const Eigen::Vector3d u = ArmKinematics<double>::arm_direction(home[0]);
  CHECK((wrist.head<2>() - wrist.head<2>().dot(u.head<2>()) * u.head<2>()).norm() < kFewRoundings);
}

TEST_CASE("float kinematics match double within 2e-5 rad and 2e-6 m", "[kinematics][arm][float]") {
  // Float carries ~7 digits; acos near +-1 amplifies rounding by 1/sqrt(1 - c^2), so the bound is
  // stated for Table 3's targets, which stay away from the limits.
  const ArmKinematics<double> arm_d;
  const ArmKinematics<float> arm_f;
  for (const auto& t : kTargetsMm) {
    auto qd = arm_d.inverse(t * 1e-3);
    auto qf = arm_f.inverse((t * 1e-3).cast<float>());
    REQUIRE(qd);
    REQUIRE(qf);
    CHECK(std::abs(qd->theta1 - qf->theta1) < kFloatArmRad);
    CHECK(std::abs(qd->theta2 - qf->theta2) < kFloatArmRad);
    CHECK(std::abs(qd->theta3 - qf->theta3) < kFloatArmRad);
    auto pf = arm_f.forward(qf->theta1, qf->theta2, qf->theta3);
    REQUIRE(pf);
    CHECK((pf.value().cast<double>() - t * 1e-3).norm() < kFloatArmM);
  }
}

TEST_CASE("arm parameters are validated, naming the field", "[kinematics][arm][errors]") {
  ArmParameters p;
  p.l2 = -0.08;
  CHECK_THAT(message_of(ArmKinematics<double>::create(p).error()), Contains("arm.l2 = -0.08"));
  p = {};
  p.l4 = 0.5;
  CHECK_THAT(message_of(ArmKinematics<double>::create(p).error()), Contains("four-bar can never close"));
  p = {};
  p.servo_min[1] = 2.0;
  p.servo_max[1] = 1.0;
  CHECK_THAT(message_of(ArmKinematics<double>::create(p).error()), Contains("arm.servo_range[theta2]"));
  p = {};
  p.home[2] = 0.1;  // theta3_0 = 5.7 deg: the four-bar cannot close
  CHECK_THAT(message_of(ArmKinematics<double>::create(p).error()), Contains("arm.home[theta3_0]"));
  p = {};
  p.h1 = std::numeric_limits<double>::infinity();
  CHECK_THAT(message_of(ArmKinematics<float>::create(p).error()), Contains("arm.h1 = inf"));
  CHECK_FALSE(arm_parameter_set("nonsense"));
}

TEST_CASE("tool point in the world from the base pose and mount offset", "[kinematics][arm]") {
  const auto base = Pose<double>::at(2.0, 1.0, kPi / 2);
  const Eigen::Vector3d mount(0.1, 0.0, 0.05);
  const Eigen::Vector3d tool(0.1, -0.01, 0.08);
  const Eigen::Vector3d w = tool_in_world(base, mount, tool);
  CHECK(w.x() == Approx(2.0 + 0.01));
  CHECK(w.y() == Approx(1.0 + 0.2));
  CHECK(w.z() == Approx(0.13));
}
