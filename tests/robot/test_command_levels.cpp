// SPDX-License-Identifier: BSD-3-Clause
// The three command levels: a user's controller drives the robot at plant inputs, at the inner
// loops' setpoints or at task level, and the rest of the loop is the core's.
#include <catch2/catch.hpp>
#include <cmath>

#include "mobarm/robot/command.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"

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
  CHECK(robot.plant().outputs().joint_angle[1] == Approx(1.2).margin(1e-9));
}

TEST_CASE("setpoints: the core's PI loops track the user's references with no steady error", "[command]") {
  MobileManipulator<double> robot(parked());
  auto& c = robot.command();
  c.level = CommandLevel::kSetpoints;
  c.wheel_reference = {8.0, 6.0};
  c.joint_reference = {1.4, 1.7, 1.5, 0.4};
  const auto& r = robot.step(std::int64_t{100000});  // 10 s
  CHECK(r.wheel_speed[0] == Approx(8.0).margin(1e-6));
  CHECK(r.wheel_speed[1] == Approx(6.0).margin(1e-6));
  for (int j = 0; j < kServos; ++j) CHECK(r.joint_angle[j] == Approx(c.joint_reference[j]).margin(1e-6));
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
  CHECK(r.twist[0] == Approx(0.1).margin(1e-6));
  CHECK(r.twist[1] == Approx(0.2).margin(1e-6));
  for (int i = 0; i < 3; ++i) CHECK(r.tool_arm[i] == Approx(c.tool_point[i]).margin(1e-6));
  const auto q = arm.inverse(Eigen::Vector3d(0.10, 0.05, 0.10)).value();
  CHECK(r.elbow[0] == q.theta3_0);
  CHECK(r.joint_angle[3] == Approx(0.3).margin(1e-6));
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
  CHECK(r.tool_arm[0] == Approx(0.1).margin(1e-3));
}
