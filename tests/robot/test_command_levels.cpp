// SPDX-License-Identifier: BSD-3-Clause
// The three command levels: a user's controller drives the robot at plant inputs, at the inner
// loops' setpoints or at task level, and the rest of the loop is the core's.
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>

#include "mobarm/robot/command.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "support/tolerances.hpp"

using mobarm::test::kHeldAbs;
using mobarm::test::kSettledAbs;
using mobarm::test::kTargetReachedM;

using namespace mobarm::robot;

namespace {
Scenario parked() {
  Scenario s = paper_scenario();
  s.pushes.clear();
  return s;
}
}  // namespace

TEST_CASE("command level names round-trip", "[command]") {
  for (auto name : kCommandLevelNames) CHECK(command_level_name(*command_level_by_name(name)) == name);
  CHECK_FALSE(command_level_by_name("torque"));
}

TEST_CASE("plant_inputs: the loop applies the user's inputs as they are, like RobotPlant", "[command]") {
  MobileManipulator<double> robot(parked());
  RobotPlant<double> plant = robot.plant();  // the same plant, in the same reset state
  auto& c = robot.command();
  c.level = CommandLevel::kPlantInputs;
  c.wheel_voltage = {3.0, -1.5};
  for (int j = 0; j < kServos; ++j) c.servo_command[j] = plant.servo_command_for(j, 1.2);
  PlantInputs<double> in;
  in.voltage_right = 3.0;
  in.voltage_left = -1.5;
  in.servo_command = c.servo_command;
  for (int k = 0; k < 20000; ++k) {
    const auto& r = robot.step();
    CHECK(r.wheel_voltage[0] == 3.0);
    plant.step(in);
  }
  CHECK(robot.plant().outputs().pose.x == plant.outputs().pose.x);
  CHECK(robot.plant().outputs().wheel_speed_left == plant.outputs().wheel_speed_left);
  CHECK(robot.plant().outputs().joint_angle[1] == Approx(1.2).margin(kHeldAbs));
}

TEST_CASE("setpoints: the core's PI loops track the user's references with no steady error", "[command]") {
  MobileManipulator<double> robot(parked());
  auto& c = robot.command();
  c.level = CommandLevel::kSetpoints;
  c.wheel_reference = {8.0, 6.0};
  c.joint_reference = {1.4, 1.7, 1.5, 0.4};
  const auto& r = robot.step(std::int64_t{100000});  // 10 s
  CHECK(r.wheel_speed[0] == Approx(8.0).margin(kSettledAbs));
  CHECK(r.wheel_speed[1] == Approx(6.0).margin(kSettledAbs));
  for (int j = 0; j < kServos; ++j) CHECK(r.joint_angle[j] == Approx(c.joint_reference[j]).margin(kSettledAbs));
  CHECK(r.wheel_reference[0] == 8.0);
  CHECK(r.joint_reference[2] == 1.5);
  CHECK(std::isnan(r.elbow[0]));  // not set at this level
}

TEST_CASE("task: a base twist through eq. 5 and the limiter, a tool point through the IK", "[command]") {
  MobileManipulator<double> robot(parked());
  const auto& arm = robot.controller().arm();
  auto& c = robot.command();
  c.level = CommandLevel::kTask;
  c.twist = {0.1, 0.2};
  c.tool_point = {0.10, 0.05, 0.10};
  c.gripper = {0.3};
  const auto& r = robot.step(std::int64_t{100000});
  CHECK(r.twist[0] == Approx(0.1).margin(kSettledAbs));
  CHECK(r.twist[1] == Approx(0.2).margin(kSettledAbs));
  for (int i = 0; i < 3; ++i) CHECK(r.tool_arm[i] == Approx(c.tool_point[i]).margin(kSettledAbs));
  const auto q = arm.inverse(Eigen::Vector3d(0.10, 0.05, 0.10)).value();
  CHECK(r.elbow[0] == q.theta3_0);
  CHECK(r.joint_angle[3] == Approx(0.3).margin(kSettledAbs));
  CHECK((r.faults & kFaultCommandUnreachable) == 0);

  SECTION("a twist beyond the wheel-speed limit keeps its curvature") {
    Scenario s = parked();
    s.robot.voltage_limit_v = 5.0;  // a finite wheel-speed limit
    MobileManipulator<double> limited(s);
    limited.command().level = CommandLevel::kTask;
    limited.command().twist = {5.0, 2.5};  // far beyond what 5 V allow
    limited.command().tool_point = c.tool_point;
    const auto& l = limited.step(std::int64_t{100000});
    CHECK(l.twist[1] / l.twist[0] == Approx(0.5).epsilon(1e-6));
    CHECK(std::max(std::abs(l.wheel_reference[0]), std::abs(l.wheel_reference[1])) ==
          Approx(limited.controller().wheel_speed_limit()));
  }
  SECTION("an unreachable point holds the last reachable one and raises a fault") {
    const auto before = r.joint_reference;
    c.tool_point = {2.0, 0.0, 0.0};
    const auto& u = robot.step(std::int64_t{10});
    CHECK((u.faults & kFaultCommandUnreachable) != 0);
    for (int j = 0; j < 3; ++j) CHECK(u.joint_reference[j] == before[j]);
  }
}

TEST_CASE("the scenario level is the paper's loop, and the command survives reset()", "[command]") {
  MobileManipulator<double> a(paper_scenario()), b(paper_scenario());
  b.command().level = CommandLevel::kScenario;
  b.command().wheel_voltage = {100.0, 100.0};  // ignored at this level
  for (int k = 0; k < 200000; ++k) CHECK(a.step().pose[0] == b.step().pose[0]);
  b.command().level = CommandLevel::kSetpoints;
  b.reset();
  CHECK(b.command().level == CommandLevel::kSetpoints);
}

TEMPLATE_TEST_CASE("command levels step in float too, noexcept", "[command]", float, double) {
  MobileManipulator<TestType> robot(parked());
  static_assert(noexcept(robot.step()));
  robot.command().level = CommandLevel::kTask;
  robot.command().tool_point = {TestType(0.1), TestType(0.05), TestType(0.1)};
  const auto& r = robot.step(std::int64_t{20000});
  CHECK(r.tool_arm[0] == Approx(0.1).margin(kTargetReachedM));
}

namespace {
// One tick of `bad` at `level` between finite commands: the NaN must reach no integrator, latch or
// plant input, and every recorded input must be what the plant received.
template <class SetBad, class SetGood>
void check_non_finite_command_is_held(CommandLevel level, SetGood set_good, SetBad set_bad) {
  MobileManipulator<double> robot(parked());
  MobileManipulator<double> reference(parked());  // the same commands without the bad tick
  for (auto* r : {&robot, &reference}) {
    r->command().level = level;
    set_good(r->command());
    r->step(std::int64_t{5000});
  }
  const auto integrals_before = robot.controller().integrals();
  set_bad(robot.command());
  const auto& bad = robot.step();
  CHECK((bad.faults & kFaultNonFiniteCommand) != 0);
  CHECK((robot.plant().faults() & kFaultNonFiniteInput) == 0);  // the plant never saw it
  for (double v : bad.wheel_voltage) CHECK(std::isfinite(v));
  for (double v : bad.servo_command) CHECK(std::isfinite(v));
  for (double v : robot.controller().integrals()) CHECK(std::isfinite(v));
  (void)integrals_before;
  CHECK(bad.wheel_voltage[0] == robot.plant().applied_inputs().voltage_right);
  CHECK(bad.servo_command[2] == robot.plant().applied_inputs().servo_command[2]);
  reference.step();  // the tick held at the last finite command: identical
  CHECK(robot.last().pose[0] == reference.last().pose[0]);
  CHECK(robot.last().wheel_voltage[1] == reference.last().wheel_voltage[1]);
  // Finite again: the loops carry on exactly as if the bad tick had repeated the last command.
  set_good(robot.command());
  for (int k = 0; k < 20000; ++k) {
    robot.step();
    reference.step();
  }
  CHECK(robot.last().pose[0] == reference.last().pose[0]);
  CHECK(robot.last().joint_angle[1] == reference.last().joint_angle[1]);
  CHECK(robot.last().wheel_speed[0] == reference.last().wheel_speed[0]);
}
}  // namespace

TEST_CASE("a non-finite command at any level is held for its tick, flagged, and never latches", "[command]") {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  SECTION("task: a NaN twist (the base must stop when the twist is 0 again)") {
    check_non_finite_command_is_held(
        CommandLevel::kTask,
        [](Command<double>& c) {
          c.twist = {0.2, 0.0};
        },
        [&](Command<double>& c) {
          c.twist = {nan, 0.0};
        });
    MobileManipulator<double> robot(parked());
    auto& c = robot.command();
    c.level = CommandLevel::kTask;
    c.twist = {nan, 0.0};
    robot.step();
    c.twist = {0.0, 0.0};
    const auto& r = robot.step(std::int64_t{30000});
    CHECK(std::abs(r.twist[0]) < kSettledAbs);
    CHECK(std::isfinite(r.wheel_voltage[0]));
  }
  SECTION("task: an infinite tool point or gripper") {
    check_non_finite_command_is_held(
        CommandLevel::kTask,
        [](Command<double>& c) {
          c.tool_point = {0.10, 0.05, 0.10};
        },
        [&](Command<double>& c) {
          c.tool_point = {0.10, inf, 0.10};
        });
    check_non_finite_command_is_held(
        CommandLevel::kTask, [](Command<double>& c) { c.gripper = {0.3}; },
        [&](Command<double>& c) { c.gripper = {-inf}; });
  }
  SECTION("setpoints: a NaN wheel or joint reference") {
    check_non_finite_command_is_held(
        CommandLevel::kSetpoints,
        [](Command<double>& c) {
          c.wheel_reference = {5.0, 4.0};
          c.joint_reference = {1.4, 1.6, 1.5, 0.2};
        },
        [&](Command<double>& c) {
          c.wheel_reference = {nan, 4.0};
        });
    check_non_finite_command_is_held(
        CommandLevel::kSetpoints,
        [](Command<double>& c) {
          c.joint_reference = {1.4, 1.6, 1.5, 0.2};
        },
        [&](Command<double>& c) {
          c.joint_reference = {1.4, 1.6, nan, 0.2};
        });
  }
  SECTION("plant inputs: a NaN voltage or servo command") {
    check_non_finite_command_is_held(
        CommandLevel::kPlantInputs,
        [](Command<double>& c) {
          c.wheel_voltage = {2.0, 1.0};
        },
        [&](Command<double>& c) {
          c.wheel_voltage = {2.0, nan};
        });
  }
}

TEST_CASE("the command starts as the rest command: every level holds the robot at rest at home", "[command]") {
  for (auto level : {CommandLevel::kPlantInputs, CommandLevel::kSetpoints, CommandLevel::kTask}) {
    MobileManipulator<double> robot(parked());
    const auto start = robot.step();  // tick 0 at the scenario's own level records the rest state
    MobileManipulator<double> held(parked());
    held.command().level = level;
    const auto& r = held.step(std::int64_t{20000});
    INFO(command_level_name(level));
    CHECK(r.pose[0] == Approx(start.pose[0]).margin(kHeldAbs));
    CHECK(r.pose[1] == Approx(start.pose[1]).margin(kHeldAbs));
    for (int j = 0; j < kServos; ++j) CHECK(r.joint_angle[j] == Approx(start.joint_angle[j]).margin(kHeldAbs));
    CHECK(r.faults == 0);
  }
}
