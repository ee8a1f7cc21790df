// SPDX-License-Identifier: BSD-3-Clause
// The jerk-limited profile against its own definition (continuity, limits, the distance covered),
// and the arm path's geometry, time scaling and refusals.  The comparisons with independent
// implementations (ruckig, toppra) and the closed loop on a path are in tests/python/test_arm_path.py.
#include "mobarm/control/arm_path.hpp"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <numbers>
#include <random>

#include "mobarm/control/motion_profile.hpp"
#include "mobarm/kinematics/world_frame.hpp"
#include "support/tolerances.hpp"

using Catch::Matchers::Contains;
using mobarm::control::ArmPath;
using mobarm::control::JerkLimitedProfile;
using mobarm::control::MotionLimits;
using mobarm::control::PathParameters;
using mobarm::control::PathSegment;
using mobarm::control::PathSegmentKind;
using mobarm::control::PathSegments;
using mobarm::test::message_of;

namespace {

using mobarm::test::kClosedFormRel;
using mobarm::test::kDozensOfRoundings;
using mobarm::test::kFewRoundings;
using Arm = mobarm::kinematics::ArmKinematics<double>;
using Point = Eigen::Vector3d;

/// The profile sampled finely: every limit kept, position and speed continuous, the distance covered.
void check_profile(const JerkLimitedProfile& p, const MotionLimits& l) {
  const double t_end = p.duration();
  const int n = 4000;
  const double h = t_end / n;
  auto previous = p.sample(0.0);
  for (int k = 1; k <= n; ++k) {
    const auto m = p.sample(k * h);
    CHECK(m.speed <= l.speed * (1 + 1e-9));
    CHECK(std::abs(m.acceleration) <= l.acceleration * (1 + 1e-9));
    CHECK(std::abs(m.jerk) <= l.jerk * (1 + 1e-9));
    // The trapezoid rule of the speed is the displacement up to O(h^3 j).
    CHECK(std::abs(m.position - previous.position - h * (m.speed + previous.speed) / 2) <=
          l.jerk * h * h * h + 1e-12 * p.distance());
    CHECK(std::abs(m.speed - previous.speed - h * (m.acceleration + previous.acceleration) / 2) <=
          l.jerk * h * h + 1e-12);
    previous = m;
  }
  CHECK(previous.position == p.distance());
  CHECK(previous.speed == 0.0);
}

PathSegment segment(PathSegmentKind kind, std::initializer_list<double> values) {
  PathSegment s;
  s.kind = kind;
  std::copy(values.begin(), values.end(), s.values.begin());
  return s;
}

/// The arm at the paper's first target, where the paths below start.
mobarm::kinematics::ArmAngles<double> start_at(const Arm& arm, const Point& p) { return arm.inverse(p).value(); }

}  // namespace

TEST_CASE("the double-S profile keeps every limit and covers the distance, in each of its cases", "[control][path]") {
  // Cruise with A reached; cruise without (V J < A^2); no cruise with A reached; neither.
  for (const auto& [distance, l] :
       {std::pair{0.1, MotionLimits{0.05, 0.5, 20.0}}, std::pair{0.1, MotionLimits{0.05, 0.5, 2.0}},
        std::pair{0.01, MotionLimits{1.0, 0.5, 50.0}}, std::pair{1e-4, MotionLimits{1.0, 0.5, 5.0}}}) {
    CAPTURE(distance, l.speed, l.acceleration, l.jerk);
    auto p = JerkLimitedProfile::create(distance, l);
    REQUIRE(p);
    check_profile(p.value(), l);
  }
  // The cruise case in closed form: T = L/V + V/A + A/J.
  auto p = JerkLimitedProfile::create(0.1, {0.05, 0.5, 20.0}).value();
  CHECK(p.duration() == Approx(0.1 / 0.05 + 0.05 / 0.5 + 0.5 / 20.0).epsilon(kClosedFormRel));
  CHECK(p.peak_speed() == Approx(0.05).epsilon(kClosedFormRel));
  CHECK(p.peak_acceleration() == Approx(0.5).epsilon(kClosedFormRel));
  // No distance: no time.
  CHECK(JerkLimitedProfile::create(0.0, {1, 1, 1}).value().duration() == 0.0);
}

TEST_CASE("the profile refuses a bad distance or limit, naming it", "[control][path][errors]") {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  CHECK_THAT(message_of(JerkLimitedProfile::create(-1.0, {}).error()), Contains("distance = -1"));
  CHECK_THAT(message_of(JerkLimitedProfile::create(inf, {}).error()), Contains("distance = inf"));
  CHECK_THAT(message_of(JerkLimitedProfile::create(1.0, {nan, 1, 1}).error()), Contains("speed = nan"));
  CHECK_THAT(message_of(JerkLimitedProfile::create(1.0, {1, 0, 1}).error()), Contains("acceleration = 0"));
  CHECK_THAT(message_of(JerkLimitedProfile::create(1.0, {1, 1, inf}).error()), Contains("jerk = inf"));
  // No speed or acceleration limit: the jerk alone bounds the motion, T = 4 (L / 2J)^(1/3).
  auto p = JerkLimitedProfile::create(2.0, {inf, inf, 1.0});
  REQUIRE(p);
  CHECK(p.value().duration() == Approx(4 * std::cbrt(2.0 / 2.0)).epsilon(kClosedFormRel));
}

TEST_CASE("a line stays on the line, within the tool and servo speed limits", "[control][path]") {
  const Arm arm;
  const Point a(0.100, 0.050, 0.100), b(0.100, -0.050, 0.100);
  PathSegments path{segment(PathSegmentKind::kLine, {b.x(), b.y(), b.z()})};
  PathParameters limits;
  auto p = ArmPath<double>::create(path, limits, arm, start_at(arm, a), 1.5, {});
  REQUIRE(p);
  const auto& profile = p.value().motion_profile(0);
  CHECK(profile.distance() == Approx(0.1).epsilon(kClosedFormRel));
  CHECK(profile.peak_speed() <= limits.speed_m_s * (1 + kClosedFormRel));
  double peak_off_line = 0.0, peak_joint_speed = 0.0;
  auto previous = p.value().at(0.0, arm);
  const double h = 1e-3;
  for (double t = h; t <= p.value().duration() + h; t += h) {
    const auto r = p.value().at(t, arm);
    REQUIRE(r.reachable);
    const Point d = r.tool - a;
    peak_off_line = std::max(peak_off_line, (d - d.dot((b - a).normalized()) * (b - a).normalized()).norm());
    // The tool point from the IK angles is the path's point: the angles are the path's.
    CHECK((arm.forward_joint(r.angles.theta1, r.angles.theta2, r.angles.theta3_0) - r.tool).norm() < kClosedFormRel);
    peak_joint_speed = std::max({peak_joint_speed, std::abs(r.angles.theta1 - previous.angles.theta1) / h,
                                 std::abs(r.angles.theta2 - previous.angles.theta2) / h,
                                 std::abs(r.angles.theta3 - previous.angles.theta3) / h});
    CHECK(r.gripper == 1.5);
    previous = r;
  }
  CHECK(peak_off_line < kClosedFormRel);
  CHECK(peak_joint_speed <= limits.joint_speed_rad_s);
  CHECK((p.value().end().tool - b).norm() < kClosedFormRel);
}

TEST_CASE("a fast line is capped by the servos' speed, which the path then keeps", "[control][path]") {
  const Arm arm;
  const Point a(0.100, 0.050, 0.100), b(0.100, -0.050, 0.100);
  PathParameters limits;
  limits.speed_m_s = 5.0;  // far above what the servos allow
  limits.acceleration_m_s2 = 50.0;
  limits.jerk_m_s3 = 5e4;
  auto p = ArmPath<double>::create({segment(PathSegmentKind::kLine, {b.x(), b.y(), b.z()})}, limits, arm,
                                   start_at(arm, a), 1.5, {});
  REQUIRE(p);
  double peak = 0.0, peak_acceleration = 0.0, peak_jerk = 0.0;
  auto previous = p.value().at(0.0, arm);
  const double h = 1e-4;
  // Arc length from the start (a line): its differences are speed, acceleration and jerk.
  std::array<double, 4> s{};
  for (double t = h; t <= p.value().duration() + 4 * h; t += h) {
    const auto r = p.value().at(t, arm);
    peak = std::max({peak, std::abs(r.angles.theta1 - previous.angles.theta1) / h,
                     std::abs(r.angles.theta2 - previous.angles.theta2) / h,
                     std::abs(r.angles.theta3 - previous.angles.theta3) / h});
    previous = r;
    s = {s[1], s[2], s[3], (r.tool - a).norm()};
    if (t > 4 * h) {
      peak_acceleration = std::max(peak_acceleration, std::abs(s[3] - 2 * s[2] + s[1]) / (h * h));
      peak_jerk = std::max(peak_jerk, std::abs(s[3] - 3 * s[2] + 3 * s[1] - s[0]) / (h * h * h));
    }
  }
  CHECK((p.value().end().tool - b).norm() < kClosedFormRel);
  CHECK(peak_acceleration <= limits.acceleration_m_s2 * 1.001);
  CHECK(peak_jerk <= limits.jerk_m_s3 * 1.01);
  // The limit is binding (within 10 %: the curve's knots take the lowest limit around them) and
  // kept (up to the samples' spacing).
  CHECK(peak <= limits.joint_speed_rad_s * 1.001);
  CHECK(peak >= limits.joint_speed_rad_s * 0.9);
}

TEST_CASE("an arc passes through its middle point; a via corner is rounded, continuous in position and direction",
          "[control][path]") {
  const Arm arm;
  const Point a(0.100, 0.050, 0.100), m(0.110, 0.0, 0.100), e(0.100, -0.050, 0.100);
  auto arc = ArmPath<double>::create({segment(PathSegmentKind::kArc, {m.x(), m.y(), m.z(), e.x(), e.y(), e.z()})}, {},
                                     arm, start_at(arm, a), 1.5, {});
  REQUIRE(arc);
  double closest = 1.0;
  for (double t = 0; t <= arc.value().duration(); t += 1e-4)
    closest = std::min(closest, (arc.value().at(t, arm).tool - m).norm());
  CHECK(closest < 1e-5);  // the 0.1 ms samples of a <= 50 mm/s motion are 5 um apart
  CHECK((arc.value().end().tool - e).norm() < kClosedFormRel);

  const Point corner(0.100, 0.0, 0.100), end(0.100, 0.0, 0.050);
  auto via = ArmPath<double>::create({segment(PathSegmentKind::kVia, {corner.x(), corner.y(), corner.z(), 0.01}),
                                      segment(PathSegmentKind::kLine, {end.x(), end.y(), end.z()})},
                                     {}, arm, start_at(arm, a), 1.5, {});
  REQUIRE(via);
  CHECK(via.value().motion_count() == 1);  // one motion: no stop at the corner
  const double h = 1e-4;
  double peak_step = 0.0, peak_turn = 0.0, closest_to_corner = 1.0;
  Point before = via.value().at(0, arm).tool, direction = Point::Zero();
  for (double t = h; t <= via.value().duration(); t += h) {
    const Point x = via.value().at(t, arm).tool;
    const Point step = x - before;
    peak_step = std::max(peak_step, step.norm());
    if (step.norm() > 1e-7 && direction.norm() > 0)
      peak_turn = std::max(peak_turn, std::acos(std::clamp(step.normalized().dot(direction), -1.0, 1.0)));
    if (step.norm() > 1e-7) direction = step.normalized();
    closest_to_corner = std::min(closest_to_corner, (x - corner).norm());
    before = x;
  }
  CHECK(peak_step <= 0.05 * h * 1.0001);  // never faster than the tool's limit
  CHECK(peak_turn < 0.01);                // no kink: the direction turns gradually
  // The blend (r = 10 mm, a right angle) passes r (sqrt 2 - 1) = 4.1 mm from the corner.
  CHECK(closest_to_corner == Approx(0.01 * (std::sqrt(2.0) - 1)).epsilon(1e-3));
}

TEST_CASE("a path unreachable between reachable ends is refused with its segment, the point and the limit",
          "[control][path][errors]") {
  const Arm arm;
  // Both ends are in reach; the straight line between them passes too close to the base.
  const Point a(0.040, 0.090, 0.050), b(0.040, -0.090, 0.050), near(0.040, 0.0, 0.050);
  REQUIRE(arm.inverse(a));
  REQUIRE(arm.inverse(b));
  REQUIRE_FALSE(arm.inverse(near));
  PathSegments path{segment(PathSegmentKind::kDwell, {0.1}), segment(PathSegmentKind::kLine, {b.x(), b.y(), b.z()})};
  auto p = ArmPath<double>::create(path, {}, arm, start_at(arm, a), 1.5, {});
  REQUIRE_FALSE(p);
  const auto& e = p.error();
  CHECK(e.is_unreachable());
  CHECK_THAT(message_of(e), Contains("arm_path[1]") && Contains("unreachable") && Contains("first at ("));
  // The point named is on the segment, before its middle, and the IK refuses it.
  const Point at(e.at[0], e.at[1], e.at[2]);
  const Point d = at - a;
  CHECK((d - d.dot((b - a).normalized()) * (b - a).normalized()).norm() < kClosedFormRel);
  CHECK(at.y() > 0.0);
  CHECK_FALSE(arm.inverse(at));

  // A reachable end, an arc through an unreachable middle.
  const Point inner(0.035, 0.0, 0.050);
  REQUIRE_FALSE(arm.inverse(inner));
  PathSegments arc{segment(PathSegmentKind::kArc, {inner.x(), inner.y(), inner.z(), b.x(), b.y(), b.z()})};
  CHECK_THAT(message_of(ArmPath<double>::create(arc, {}, arm, start_at(arm, a), 1.5, {}).error()),
             Contains("arm_path[0]") && Contains("unreachable"));
  // Collinear arc points; a blend radius that does not fit; a NaN.
  const Point step(0.01, -0.02, 0.0);
  PathSegments flat{segment(PathSegmentKind::kArc, {a.x() + step.x(), a.y() + step.y(), a.z(), a.x() + 2 * step.x(),
                                                    a.y() + 2 * step.y(), a.z()})};
  CHECK_THAT(message_of(ArmPath<double>::create(flat, {}, arm, start_at(arm, a), 1.5, {}).error()),
             Contains("arm_path[0]") && Contains("collinear"));
  PathSegments wide{segment(PathSegmentKind::kVia, {0.1, 0.0, 0.1, 0.2}),
                    segment(PathSegmentKind::kLine, {0.1, 0.0, 0.05})};
  CHECK_THAT(message_of(ArmPath<double>::create(wide, {}, arm, start_at(arm, a), 1.5, {}).error()),
             Contains("arm_path[0] = 0.2"));
  PathSegments bad{segment(PathSegmentKind::kLine, {0.1, std::numeric_limits<double>::quiet_NaN(), 0.1})};
  CHECK_THAT(message_of(ArmPath<double>::create(bad, {}, arm, start_at(arm, a), 1.5, {}).error()),
             Contains("arm_path[0] = nan"));
}

TEST_CASE("moves, dwells and grips: the servos interpolated, the gripper at its own speed", "[control][path]") {
  const Arm arm;
  const Point a(0.100, 0.050, 0.100), b(0.080, 0.070, 0.020);
  PathParameters limits;
  PathSegments path{segment(PathSegmentKind::kMove, {b.x(), b.y(), b.z()}), segment(PathSegmentKind::kDwell, {0.5}),
                    segment(PathSegmentKind::kGrip, {0.3})};
  auto p = ArmPath<double>::create(path, limits, arm, start_at(arm, a), 1.5, {});
  REQUIRE(p);
  REQUIRE(p.value().motion_count() == 3);
  const double move_end = p.value().motion_start(1), grip_start = p.value().motion_start(2);
  CHECK(grip_start - move_end == Approx(0.5).epsilon(kClosedFormRel));
  const auto mid = p.value().at(move_end / 2, arm);
  // Halfway in time is halfway in every servo (the profile is symmetric).
  const auto qa = arm.inverse(a).value(), qb = arm.inverse(b).value();
  CHECK(mid.angles.theta1 == Approx((qa.theta1 + qb.theta1) / 2).epsilon(1e-9));
  CHECK(mid.angles.theta3 == Approx((qa.theta3 + qb.theta3) / 2).epsilon(1e-9));
  CHECK((p.value().at(move_end + 0.25, arm).tool - b).norm() < 1e-9);
  CHECK(p.value().at(grip_start, arm).gripper == Approx(1.5));
  CHECK(p.value().end().gripper == 0.3);
  // The grip: |1.5 - 0.3| at the gripper's limits.
  auto grip = JerkLimitedProfile::create(
      1.2, {limits.gripper_speed_rad_s, limits.joint_acceleration_rad_s2, limits.joint_jerk_rad_s3});
  CHECK(p.value().duration() - grip_start == Approx(grip.value().duration()).epsilon(kClosedFormRel));
}

TEST_CASE("an arc about a centre and an axis: a circle of the start's distance from the axis, by the angle",
          "[control][path]") {
  const Arm arm;
  const Point a(0.100, 0.050, 0.100), on_axis(0.100, 0.0, 0.200), axis(0.0, 0.0, 3.0);  // any length of axis
  for (const double angle : {std::numbers::pi / 2, -std::numbers::pi / 6}) {
    auto p = ArmPath<double>::create({segment(PathSegmentKind::kArcCentre, {on_axis.x(), on_axis.y(), on_axis.z(),
                                                                            axis.x(), axis.y(), axis.z(), angle})},
                                     {}, arm, start_at(arm, a), 1.5, {});
    REQUIRE(p);
    // The centre is the start's projection on the axis, (0.1, 0, 0.1); the radius 50 mm.
    const Point centre(0.100, 0.0, 0.100);
    double worst = 0.0;
    for (double t = 0; t <= p.value().duration(); t += 1e-3) {
      const Point x = p.value().at(t, arm).tool;
      worst = std::max({worst, std::abs((x - centre).norm() - 0.05), std::abs(x.z() - 0.100)});
    }
    CHECK(worst < kClosedFormRel);
    // Right-handed about +z: from +y, a positive angle turns toward -x.
    const Point end = p.value().end().tool;
    const Point expected = centre + 0.05 * Point(-std::sin(angle), std::cos(angle), 0.0);
    CHECK((end - expected).norm() < kClosedFormRel);
    CHECK(p.value().motion_profile(0).distance() == Approx(0.05 * std::abs(angle)).epsilon(kClosedFormRel));
  }
  // A start on the axis, no axis, more than a turn.
  const auto refused = [&](std::initializer_list<double> v) {
    return message_of(
        ArmPath<double>::create({segment(PathSegmentKind::kArcCentre, v)}, {}, arm, start_at(arm, a), 1.5, {}).error());
  };
  CHECK_THAT(refused({0.1, 0.05, 0.0, 0.0, 0.0, 1.0, 1.0}), Contains("arm_path[0]") && Contains("starts on its axis"));
  CHECK_THAT(refused({0.1, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0}), Contains("arm_path[0]") && Contains("zero vector"));
  CHECK_THAT(refused({0.1, 0.0, 0.1, 0.0, 0.0, 1.0, 7.0}), Contains("arm_path[0] = 7"));
  CHECK_THAT(refused({0.1, 0.0, 0.1, 0.0, 0.0, 1e300, 1.0}), !Contains("nan"));
}

TEST_CASE("the claw: jaw width from the servo angle and back, grips by width, the servo's range",
          "[control][path][gripper]") {
  const mobarm::kinematics::GripperParameters g;
  const double L = g.finger_length_m, d = g.jaw_offset_m;
  CHECK(g.width(g.parallel_angle_rad) == Approx(2 * d));
  CHECK(g.width(g.open_angle()) == Approx(g.max_width()));
  CHECK(g.width(g.closed_angle()) == 0.0);
  CHECK(g.width(g.closed_angle() - 0.2) == 0.0);  // pressed shut
  // Closed where the faces meet: d + L sin(phi) = 0.
  CHECK(d + L * std::sin(g.closed_angle() - g.parallel_angle_rad) == Approx(0.0).margin(kFewRoundings));
  for (double w = 0.0; w <= g.max_width(); w += g.max_width() / 37) {
    auto q = g.angle_for_width(w, "w");
    REQUIRE(q);
    CHECK(g.width(q.value()) == Approx(w).margin(kClosedFormRel));
  }
  CHECK_THAT(message_of(g.angle_for_width(g.max_width() * 1.01, "arm_path[2]").error()), Contains("arm_path[2]"));
  CHECK_THAT(message_of(g.angle_for_width(std::numeric_limits<double>::quiet_NaN(), "w").error()), Contains("w = nan"));
  CHECK(mobarm::kinematics::GripperParameters{0.02, 0.03}.validate());  // faces that cannot meet

  const Arm arm;
  const Point a(0.100, 0.050, 0.100);
  auto p = ArmPath<double>::create({segment(PathSegmentKind::kGripWidth, {0.02})}, {}, arm, start_at(arm, a), 1.5, {});
  REQUIRE(p);
  CHECK(g.width(double(p.value().end().gripper)) == Approx(0.02).epsilon(kClosedFormRel));
  CHECK_THAT(
      message_of(ArmPath<double>::create({segment(PathSegmentKind::kGrip, {3.5})}, {}, arm, start_at(arm, a), 1.5, {})
                     .error()),
      Contains("arm_path[0] = 3.5"));
}

TEST_CASE("a world-frame path is the arm-frame path of the stand pose", "[control][path]") {
  // p_world = (x, y, 0) + Rz(theta) (mount + p_arm): the conversion inverts it for every kind.
  const double x = 1.5, y = -0.7, heading = 2.2;
  const std::array<double, 3> mount{0.03, -0.01, 0.05};
  const auto world = [&](const Point& p) {
    const auto w = mobarm::kinematics::tool_point_in_world<double>(x, y, heading, mount, {p.x(), p.y(), p.z()});
    return Point(w[0], w[1], w[2]);
  };
  const Point p(0.1, 0.05, 0.1), q(0.11, 0.0, 0.1), axis(0.0, 0.6, 0.8);
  const double c = std::cos(heading), s = std::sin(heading);
  const Point axis_world(c * axis.x() - s * axis.y(), s * axis.x() + c * axis.y(), axis.z());
  PathSegments in_world{segment(PathSegmentKind::kLine, {world(p).x(), world(p).y(), world(p).z()}),
                        segment(PathSegmentKind::kArc,
                                {world(q).x(), world(q).y(), world(q).z(), world(p).x(), world(p).y(), world(p).z()}),
                        segment(PathSegmentKind::kArcCentre, {world(q).x(), world(q).y(), world(q).z(), axis_world.x(),
                                                              axis_world.y(), axis_world.z(), 0.5}),
                        segment(PathSegmentKind::kVia, {world(q).x(), world(q).y(), world(q).z(), 0.01}),
                        segment(PathSegmentKind::kDwell, {0.3}),
                        segment(PathSegmentKind::kGripWidth, {0.01})};
  const auto arm_frame = mobarm::control::path_in_arm_frame(in_world, x, y, heading, mount);
  const auto near = [](const PathSegment& a, std::initializer_list<double> b) {
    double worst = 0.0;
    std::size_t j = 0;
    for (double v : b) worst = std::max(worst, std::abs(a.values[j++] - v));
    return worst < kDozensOfRoundings;
  };
  CHECK(near(arm_frame[0], {p.x(), p.y(), p.z()}));
  CHECK(near(arm_frame[1], {q.x(), q.y(), q.z(), p.x(), p.y(), p.z()}));
  CHECK(near(arm_frame[2], {q.x(), q.y(), q.z(), axis.x(), axis.y(), axis.z(), 0.5}));
  CHECK(near(arm_frame[3], {q.x(), q.y(), q.z(), 0.01}));
  CHECK(near(arm_frame[4], {0.3}));
  CHECK(near(arm_frame[5], {0.01}));
}
