// SPDX-License-Identifier: BSD-3-Clause
// The controller apart from the plant: its pure law (evaluate) is the law its fixed-step tick
// (step) applies, and the PI law's integral rate is what step() integrates.
#include "mobarm/robot/robot_controller.hpp"

#include <catch2/catch.hpp>
#include <limits>
#include <random>
#include <string>

#include "mobarm/robot/mobile_manipulator.hpp"

using namespace mobarm::robot;

TEMPLATE_TEST_CASE("evaluate() gives the inputs step() applies, for any measurements", "[controller]", double, float) {
  using Controller = RobotController<TestType>;
  Scenario s = paper_scenario();
  s.robot.voltage_limit_v = 8.4;  // the clamp and the anti-windup branch are exercised too
  MobileManipulator<TestType> loop(s);
  std::mt19937 rng(20261214);
  std::uniform_real_distribution<double> speed(-30.0, 30.0), angle(0.5, 2.5), pos(-1.0, 12.0);
  for (int trial = 0; trial < 2000; ++trial) {
    // Drive the real loop a little so that the controller is in a realistic state, then compare.
    for (int k = 0; k < 50; ++k) loop.step();
    Controller c = loop.controller();
    typename Controller::Measurements m;
    m.wheel_speed_right = TestType(speed(rng));
    m.wheel_speed_left = TestType(speed(rng));
    for (auto& a : m.joint_angle) a = TestType(angle(rng));
    m.pose = mobarm::kinematics::Pose<TestType>::at(TestType(pos(rng)), TestType(pos(rng)), TestType(angle(rng)));
    Controller law = c;
    law.update(m);
    typename Controller::Integrals rates{};
    const auto expected = law.evaluate(m, law.integrals(), &rates);
    const auto before = law.integrals();
    const auto& applied = c.step(m);
    CHECK(applied.voltage_right == expected.voltage_right);
    CHECK(applied.voltage_left == expected.voltage_left);
    for (int j = 0; j < kServos; ++j) CHECK(applied.servo_command[j] == expected.servo_command[j]);
    // step() advanced each integrator by one forward-Euler sample of the rate evaluate() reports.
    const auto after = c.integrals();
    for (int i = 0; i < Controller::kIntegrals; ++i) {
      // The sum is rounded to the integral's magnitude: a few ulps of it.
      const double ulps = 4.0 * std::numeric_limits<TestType>::epsilon() * std::max(1.0, std::abs(double(before[i])));
      CHECK(double(after[i] - before[i]) == Approx(double(rates[i]) * s.robot.plant.dt).margin(ulps));
    }
  }
}

TEST_CASE("the loop is the plant and the controller composed", "[controller]") {
  // Stepping a RobotPlant with a RobotController by hand reproduces MobileManipulator bit for bit.
  const Scenario s = paper_scenario();
  MobileManipulator<double> loop(s);
  auto plant = RobotPlant<double>::create(MobileManipulator<double>::plant_parameters(s)).value();
  RobotController<double> controller(s);
  const auto home = controller.home_joints();
  plant.reset(mobarm::kinematics::Pose<double>::at(0, 0, 0), home);
  std::array<double, kServos> hold{};
  for (int j = 0; j < kServos; ++j) hold[j] = plant.servo_command_for(j, home[j]);
  controller.reset(hold);
  auto pushes = PushSchedule<double>::create(s.pushes, s.robot.plant.dt).value();
  for (std::int64_t k = 0; k < 1'000'000; ++k) {
    pushes.apply_due(k, [&](double dx, double dy) { plant.push(dx, dy); });
    const auto& r = loop.step();
    const auto& in = controller.step(plant.outputs());
    REQUIRE(r.wheel_voltage[0] == in.voltage_right);
    plant.step(in);
    if (k % 1000 == 0) {
      REQUIRE(plant.outputs().pose.x == loop.plant().outputs().pose.x);
      REQUIRE(plant.outputs().joint_angle == loop.plant().outputs().joint_angle);
    }
  }
}

TEST_CASE("times that overflow a tick count are refused, not wrapped", "[controller][errors]") {
  Scenario s = paper_scenario();
  s.robot.supervisor.settle_time_s = 4.3e5;  // 4.3e9 ticks: wrapped to ~0.1 s in 32 bits before
  auto r = MobileManipulator<double>::create(s);
  REQUIRE_FALSE(r);
  CHECK(std::string(r.error().parameter) == "supervisor.settle_time_s");
  s = paper_scenario();
  s.pushes = {{1e16, 1.0, 0.0}};  // 1e20 ticks
  r = MobileManipulator<double>::create(s);
  REQUIRE_FALSE(r);
  CHECK(std::string(r.error().parameter) == "pushes[].time_s");
  s = paper_scenario();
  s.duration_s = 1e-5;  // below one tick: an empty run that would look finished
  r = MobileManipulator<double>::create(s);
  REQUIRE_FALSE(r);
  CHECK(std::string(r.error().parameter) == "duration_s");
}

namespace {

/// The controller's discrete state as its accessors show it: what update() may change.
template <typename Scalar>
void require_same_discrete_state(const RobotController<Scalar>& a, const RobotController<Scalar>& b) {
  REQUIRE(a.mode() == b.mode());
  REQUIRE(a.supervisor().latched() == b.supervisor().latched());
  REQUIRE(a.supervisor().target_index() == b.supervisor().target_index());
  REQUIRE(a.base().waypoint_index() == b.base().waypoint_index());
  REQUIRE(a.base().arrived() == b.base().arrived());
  REQUIRE(a.joint_reference() == b.joint_reference());
  REQUIRE(a.path_time() == b.path_time());
  const auto wa = a.quiet_watch(), wb = b.quiet_watch();
  for (auto m : QuietWatch<Scalar>::members()) {
    const bool both_nan = std::isnan(wa.*m) && std::isnan(wb.*m);
    REQUIRE((both_nan || wa.*m == wb.*m));
  }
}

}  // namespace

TEMPLATE_TEST_CASE("a tick quiet_tick() calls quiet is one on which update() changes nothing", "[controller]", double,
                   float) {
  // A shadow controller skips update() on every tick its watch calls quiet and must stay in the
  // state of the loop's controller, which runs update() on every tick, through every mode: driving
  // past intermediate waypoints, braking, the arm's targets, done, and a push at rest that a robust
  // supervisor recovers from.
  using Scalar = TestType;
  std::vector<Scenario> scenarios(5, paper_scenario());
  for (auto& s : scenarios) {
    s.waypoints = {{0, 0}, {0.3, 0.1}, {0.5, 0.4}};
    s.robot.base.k_rho = 2.0, s.robot.base.k_alpha = 4.0;  // at rest within 6 s
    s.pushes = {};
    s.duration_s = 14.0;
  }
  scenarios[1].robot.supervisor.robust = true;  // the base settles outside the final radius, and is pushed when done
  scenarios[1].pushes = {{12.5, 0.08, 0.0}};
  scenarios[2].robot.base.law = mobarm::control::BaseControlLaw::kPolarPose;
  scenarios[3].robot.supervisor.advance = mobarm::control::AdvanceRule::kFixedDwell;
  scenarios[3].robot.supervisor.dwell_s = 0.3;
  scenarios[4].arm_targets = {};
  scenarios[4].robot.supervisor.robust = true;
  scenarios[4].pushes = {{7.0, 0.0, 0.004}, {9.0, 0.0, 0.05}};  // inside the final radius, then out of it
  for (std::size_t k = 0; k < scenarios.size(); ++k) {
    INFO("scenario " << k);
    MobileManipulator<Scalar> loop(scenarios[k]);
    RobotController<Scalar> shadow = loop.controller();
    const auto ticks = MobileManipulator<Scalar>::run_ticks(scenarios[k]).value();
    std::int64_t quiet = 0;
    std::array<bool, 5> modes{};
    for (std::int64_t t = 0; t < ticks; ++t) {
      const auto& r = loop.step();  // its pose, speeds and joints are what the loop's update() read
      typename RobotController<Scalar>::Measurements m;
      m.pose = {r.pose[0], r.pose[1], r.pose[2], r.pose[3]};
      m.wheel_speed_right = r.wheel_speed[0], m.wheel_speed_left = r.wheel_speed[1];
      m.joint_angle = r.joint_angle;
      const auto goal = shadow.base().waypoint(shadow.base().waypoint_index());
      if (quiet_tick<Scalar>(shadow.quiet_watch(), goal[0] - m.pose.x, goal[1] - m.pose.y, m.wheel_speed_right,
                             m.wheel_speed_left))
        ++quiet;
      else
        shadow.update(m);
      require_same_discrete_state(shadow, loop.controller());
      modes[std::size_t(r.mode)] = true;
    }
    CHECK(modes[std::size_t(mobarm::control::Mode::kDriving)]);
    if (k != 2) CHECK(modes[std::size_t(mobarm::control::Mode::kDone)]);  // the polar law is still on its way
    if (k == 1 || k == 4) CHECK(modes[std::size_t(mobarm::control::Mode::kRecovering)]);
    // Most ticks are quiet (the arm's are not: their timers count).
    CHECK(double(quiet) > 0.5 * double(ticks));
  }
}
