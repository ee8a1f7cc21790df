// SPDX-License-Identifier: BSD-3-Clause
// Construction into the caller's storage (create_in, ArmPath::plan): the robot it builds is the
// one create() builds, bit for bit; a refusal is the same error and leaves the storage empty;
// and a slot or a path that held something before holds only the new one.
#include <catch2/catch.hpp>
#include <cstring>
#include <optional>

#include "mobarm/robot/mobile_manipulator.hpp"
#include "support/tolerances.hpp"

using namespace mobarm::robot;
using mobarm::control::ArmPath;
using mobarm::control::PathSegment;
using mobarm::control::PathSegmentKind;
using mobarm::test::message_of;

namespace {

/// The paper scenario cut short, with an arm path after its targets (a line and an arc, servo
/// limited: the time scaling's three passes run).
Scenario with_path() {
  Scenario s = paper_scenario();
  s.waypoints = {{0.0, 0.0}, {0.3, 0.0}};
  s.pushes.clear();
  s.arm_targets = {s.arm_targets[0]};
  PathSegment line, arc;
  line.kind = PathSegmentKind::kLine;
  line.values = {0.100, -0.050, 0.100};
  arc.kind = PathSegmentKind::kArc;
  arc.values = {0.120, -0.020, 0.110, 0.100, 0.040, 0.100};
  s.arm_path = {line, arc};
  s.robot.path.speed_m_s = 2.0;  // far above what the servos allow along the path
  s.duration_s = 30.0;
  return s;
}

/// Every signal of every tick, bit for bit (NaN equal to NaN: the commanded elbow at some levels).
template <class Robot>
bool same_records(Robot& a, Robot& b, long ticks) {
  using Scalar = typename Robot::Scalar;
  bool same = true;
  for (long k = 0; k < ticks && same; ++k) {
    const auto& ra = a.step();
    const auto& rb = b.step();
    for_each_signal<Scalar>([&](const auto& f) {
      for (std::size_t i = 0; i < signal_width_v<std::remove_cvref_t<decltype(f)>>; ++i) {
        const auto x = signal_component(f, ra, i), y = signal_component(f, rb, i);
        same = same && std::memcmp(&x, &y, sizeof x) == 0;
      }
    });
  }
  return same;
}

}  // namespace

TEST_CASE("create_in builds the robot create() builds, bit for bit, in float and in double", "[robot][in_place]") {
  for (const Scenario& s : {paper_scenario(), with_path()}) {
    std::optional<MobileManipulator<double>> in_place;
    REQUIRE_FALSE(MobileManipulator<double>::create_in(in_place, s));
    REQUIRE(in_place);
    auto created = MobileManipulator<double>::create(s);
    REQUIRE(created);
    CHECK(same_records(*in_place, created.value(), 200000));

    std::optional<MobileManipulator<float>> in_place_f;
    REQUIRE_FALSE(MobileManipulator<float>::create_in(in_place_f, s));
    auto created_f = MobileManipulator<float>::create(s);
    REQUIRE(created_f);
    CHECK(same_records(*in_place_f, created_f.value(), 200000));
  }
}

TEST_CASE("a refusal is create()'s error and leaves the slot empty, whatever it held", "[robot][in_place][errors]") {
  std::optional<MobileManipulator<double>> slot;
  REQUIRE_FALSE(MobileManipulator<double>::create_in(slot, paper_scenario()));
  REQUIRE(slot);

  Scenario unreachable = paper_scenario();
  unreachable.arm_targets[1] = {0.30, 0.0, 0.0};  // beyond the arm
  Scenario bad_plant = paper_scenario();
  bad_plant.robot.plant.servo.delay_s = 1.0;  // more ticks than the delay line holds
  Scenario bad_path = with_path();
  bad_path.arm_path[1].values = {0.40, 0.0, 0.1, 0.1, 0.04, 0.1};  // an arc through a point out of reach
  for (const Scenario* s : {&unreachable, &bad_plant, &bad_path}) {
    const auto error = MobileManipulator<double>::create_in(slot, *s);
    REQUIRE(error);
    CHECK_FALSE(slot);
    const auto expected = MobileManipulator<double>::create(*s);
    REQUIRE_FALSE(expected);
    CHECK(message_of(*error) == message_of(expected.error()));
    REQUIRE_FALSE(MobileManipulator<double>::create_in(slot, paper_scenario()));  // the slot is usable again
  }

  std::optional<RobotController<float>> controller;
  REQUIRE_FALSE(RobotController<float>::create_in(controller, paper_scenario()));
  REQUIRE(controller);
  REQUIRE(RobotController<float>::create_in(controller, unreachable));
  CHECK_FALSE(controller);
}

TEST_CASE("ArmPath::plan into a path that held another is create()'s path; a refused plan leaves it empty",
          "[control][path][in_place]") {
  const mobarm::kinematics::ArmKinematics<double> arm;
  const auto start = arm.inverse({0.100, 0.050, 0.100}).value();
  const Scenario s = with_path();
  auto created = ArmPath<double>::create(s.arm_path, s.robot.path, arm, start, 1.5, {});
  REQUIRE(created);

  ArmPath<double> path;
  mobarm::control::PathSegments other{s.arm_path[0]};
  other[0].values = {0.100, 0.060, 0.060};
  REQUIRE_FALSE(path.plan(other, s.robot.path, arm, start, 1.5, {}));
  REQUIRE_FALSE(path.plan(s.arm_path, s.robot.path, arm, start, 1.5, {}));
  CHECK(path.motion_count() == created.value().motion_count());
  CHECK(path.duration() == created.value().duration());
  for (double t = 0.0; t <= path.duration() + 0.01; t += 1e-3) {
    const auto a = path.at(t, arm), b = created.value().at(t, arm);
    CHECK((a.tool - b.tool).norm() == 0.0);
    CHECK(a.angles.theta2 == b.angles.theta2);
  }

  mobarm::control::PathSegments unreachable = s.arm_path;
  unreachable[0].values = {0.40, 0.0, 0.1};
  REQUIRE(path.plan(unreachable, s.robot.path, arm, start, 1.5, {}));
  CHECK(path.motion_count() == 0);
  CHECK(path.duration() == 0.0);
}
