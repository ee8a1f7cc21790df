// SPDX-License-Identifier: BSD-3-Clause
#include "mobarm/robot/mobile_manipulator.hpp"

#include <catch2/catch.hpp>
#include <limits>
#include <vector>

#include "mobarm/kinematics/arm_parameter_sets.hpp"
#include "mobarm/robot/recorder.hpp"
#include "support/tolerances.hpp"

using mobarm::test::kHeldAbs;
using mobarm::test::kTargetReachedM;

using namespace mobarm::robot;
using Catch::Matchers::Contains;
using mobarm::control::Mode;
using mobarm::test::kClosedFormRel;
using mobarm::test::message_of;

namespace {

/// What a run shows, gathered tick by tick without storing the whole run.
struct Summary {
  double switch_time = -1.0;  // first tick in arm mode
  double braking_time = -1.0;
  double peak_voltage = 0.0;
  std::size_t last_waypoint = 0;
  bool waypoints_in_order = true;
  double closest_waypoint[kMaxArmTargets + 16];
  double max_home_deviation = 0.0;  // joints vs home before the switch
  double closest_target[kMaxArmTargets];
  int target_order_violations = 0;
  bool reference_moved_while_recovering = false;
  bool saw_recovering = false;
  struct {
    double x = 0, y = 0;
    Mode mode = Mode::kDriving;
    std::uint32_t faults = 0;
  } last;
};

template <class Manipulator>
Summary run(Manipulator& m, const Scenario& s) {
  Summary out;
  for (double& d : out.closest_waypoint) d = 1e9;
  for (double& d : out.closest_target) d = 1e9;
  const auto& home = m.controller().home();
  std::array<double, 4> previous_reference{};
  Mode previous_mode = Mode::kDriving;
  const auto ticks = std::llround(s.duration_s / m.dt());
  for (long long k = 0; k < ticks; ++k) {
    const auto& r = m.step();
    out.peak_voltage =
        std::max({out.peak_voltage, std::abs(double(r.wheel_voltage[0])), std::abs(double(r.wheel_voltage[1]))});
    if (r.waypoint < out.last_waypoint) out.waypoints_in_order = false;
    out.last_waypoint = r.waypoint;
    for (std::size_t i = 1; i < s.waypoints.size(); ++i)
      out.closest_waypoint[i] = std::min(out.closest_waypoint[i], std::hypot(double(r.pose[0]) - s.waypoints[i].x,
                                                                             double(r.pose[1]) - s.waypoints[i].y));
    if (r.mode == Mode::kBraking && out.braking_time < 0) out.braking_time = r.time;
    if (r.mode == Mode::kArm && out.switch_time < 0) out.switch_time = r.time;
    if (out.switch_time < 0) {
      out.max_home_deviation = std::max({out.max_home_deviation, std::abs(double(r.joint_angle[0] - home.theta1)),
                                         std::abs(double(r.joint_angle[1] - home.theta2)),
                                         std::abs(double(r.joint_angle[2] - home.theta3))});
    }
    if (r.mode == Mode::kArm && r.target < s.arm_targets.size()) {
      const auto& t = s.arm_targets[r.target];
      const double d =
          std::hypot(double(r.tool_arm[0]) - t.x, double(r.tool_arm[1]) - t.y, double(r.tool_arm[2]) - t.z);
      out.closest_target[r.target] = std::min(out.closest_target[r.target], d);
      for (std::size_t later = r.target + 1; later < s.arm_targets.size(); ++later)
        if (out.closest_target[later] < 1e9) ++out.target_order_violations;
    }
    if (r.mode == Mode::kRecovering) {
      out.saw_recovering = true;
      if (previous_mode == Mode::kRecovering)
        for (int j = 0; j < 4; ++j)
          if (double(r.joint_reference[j]) != previous_reference[j]) out.reference_moved_while_recovering = true;
    }
    for (int j = 0; j < 4; ++j) previous_reference[j] = double(r.joint_reference[j]);
    previous_mode = r.mode;
  }
  out.last.x = double(m.last().pose[0]);
  out.last.y = double(m.last().pose[1]);
  out.last.mode = m.last().mode;
  out.last.faults = m.last().faults;
  return out;
}

}  // namespace

TEST_CASE("paper scenario: waypoints in order, rest at 95 +- 5 s, arm at home, then the three targets",
          "[robot][closed_loop][paper]") {
  static_assert(noexcept(std::declval<MobileManipulator<double>&>().step()));
  const Scenario s = paper_scenario();
  MobileManipulator<double> m(s);
  const Summary r = run(m, s);
  INFO("switch at " << r.switch_time << " s");
  CHECK(r.waypoints_in_order);
  CHECK(r.last_waypoint == s.waypoints.size() - 1);
  for (std::size_t i = 1; i + 1 < s.waypoints.size(); ++i) CHECK(r.closest_waypoint[i] < 0.05);
  CHECK(r.closest_waypoint[s.waypoints.size() - 1] < 0.01);
  CHECK(r.switch_time > 90.0);
  CHECK(r.switch_time < 100.0);
  CHECK(r.max_home_deviation <= kHeldAbs);
  for (int t = 0; t < 3; ++t) CHECK(r.closest_target[t] < kTargetReachedM);
  CHECK(r.target_order_violations == 0);
  CHECK(r.last.mode == Mode::kDone);
  // The push at 100 s (base at rest) is not recovered: the paper's reported failure.
  CHECK(r.last.x == Approx(s.waypoints.back().x + 1.0).margin(0.02));
  CHECK(r.last.y == Approx(s.waypoints.back().y).margin(0.02));
  CHECK(r.last.faults == kFaultNone);
  // No voltage limit in this preset: the paper's timeline needs far more than 8.4 V (T19).
  CHECK(r.peak_voltage > 8.4);
}

TEST_CASE("robust mode: a push at rest re-engages the base; the arm pauses and resumes",
          "[robot][closed_loop][robust]") {
  Scenario s = paper_scenario();
  s.robot.supervisor.robust = true;
  SECTION("the paper's push at 100 s") {
    MobileManipulator<double> m(s);
    const Summary r = run(m, s);
    CHECK(r.saw_recovering);
    CHECK(std::hypot(r.last.x - s.waypoints.back().x, r.last.y - s.waypoints.back().y) < 0.01);
    CHECK(r.last.mode == Mode::kDone);
  }
  SECTION("a push while the arm works") {
    // Switch time of the unpushed run, then a push 0.15 s into the arm phase.
    MobileManipulator<double> probe(s);
    const double switch_time = run(probe, s).switch_time;
    s.pushes = {{10.0, 1.0, 0.0}, {switch_time + 0.15, 0.3, -0.2}};
    MobileManipulator<double> m(s);
    const Summary r = run(m, s);
    CHECK(r.saw_recovering);
    CHECK_FALSE(r.reference_moved_while_recovering);
    for (int t = 0; t < 3; ++t) CHECK(r.closest_target[t] < kTargetReachedM);
    CHECK(r.target_order_violations == 0);
    CHECK(std::hypot(r.last.x - s.waypoints.back().x, r.last.y - s.waypoints.back().y) < 0.01);
    CHECK(r.last.mode == Mode::kDone);
  }
}

TEST_CASE("battery preset: |u| <= 8.4 V, no wind-up, and the arrival docs/model.md Q1 quotes",
          "[robot][closed_loop][battery]") {
  const Scenario s = battery_scenario();
  MobileManipulator<double> m(s);
  const Summary r = run(m, s);
  INFO("battery arrival (switch) at " << r.switch_time << " s");
  CHECK(r.peak_voltage <= 8.4);
  CHECK(r.switch_time > 100.0);
  CHECK(r.last.mode == Mode::kDone);
  for (int t = 0; t < 3; ++t) CHECK(r.closest_target[t] < kTargetReachedM);
  // Without pushes docs/model.md Q1 quotes the switch at 153.279 s, stopping at (0.0074, 1.9963) m.
  Scenario quiet = s;
  quiet.pushes.clear();
  MobileManipulator<double> q(quiet);
  const Summary rq = run(q, quiet);
  CHECK(rq.switch_time == Approx(153.279).margin(0.05));
  const auto at_switch = rq.last;  // the base does not move after the switch
  CHECK(at_switch.x == Approx(0.0074).margin(2e-4));
  CHECK(at_switch.y == Approx(1.9963).margin(2e-4));
}

TEST_CASE("v_max = 0.3 m/s without a voltage limit switches at 109.005 s with a 30 V peak (Q1)",
          "[robot][closed_loop]") {
  Scenario s = paper_scenario();
  s.pushes.clear();
  s.robot.base.v_max = 0.3;
  s.duration_s = 112.0;
  MobileManipulator<double> m(s);
  const Summary r = run(m, s);
  CHECK(r.switch_time == Approx(109.005).margin(0.05));
  CHECK(r.peak_voltage == Approx(30.0).margin(0.1));
}

TEST_CASE("servo variants: reading (a) and the Padé delay also reach the targets", "[robot][closed_loop][servo]") {
  Scenario s = paper_scenario();
  s.pushes.clear();
  SECTION("reading (a): unit-gain servo, no outer loop") {
    s.robot.servo_reading = ServoReading::kUnitGain;
    MobileManipulator<double> m(s);
    const Summary r = run(m, s);
    for (int t = 0; t < 3; ++t) CHECK(r.closest_target[t] < kTargetReachedM);
  }
  SECTION("Padé(3) delay") {
    MobileManipulator<double, ServoPlantPade<double, 3>> m(s);
    const Summary r = run(m, s);
    for (int t = 0; t < 3; ++t) CHECK(r.closest_target[t] < kTargetReachedM);
    CHECK(r.max_home_deviation <= kHeldAbs);
  }
}

TEST_CASE("float closed loop matches double within 5 ms of switch time and 1 mm of position",
          "[robot][closed_loop][float]") {
  Scenario s = paper_scenario();
  s.pushes.clear();
  MobileManipulator<double> md(s);
  MobileManipulator<float> mf(s);
  const Summary rd = run(md, s);
  const Summary rf = run(mf, s);
  INFO("double " << rd.switch_time << " float " << rf.switch_time);
  CHECK(std::abs(rd.switch_time - rf.switch_time) < 5e-3);
  CHECK(std::hypot(rd.last.x - rf.last.x, rd.last.y - rf.last.y) < 1e-3);
}

TEST_CASE("an unreachable target is refused at construction, naming it and the limit", "[robot][errors]") {
  Scenario s = paper_scenario();
  s.arm_targets = {{0.100, 0.050, 0.100}, {0.5, 0.0, 0.0}};
  auto m = MobileManipulator<double>::create(s);
  REQUIRE_FALSE(m);
  CHECK_THAT(message_of(m.error()), Contains("arm_targets[1]") && Contains("triangle"));
  CHECK_THROWS_AS(MobileManipulator<double>(s), mobarm::UnreachableError);
  s = paper_scenario();
  s.robot.arm = mobarm::kinematics::arm_parameters(mobarm::kinematics::ArmParameterSet::kFig30);
  CHECK_THAT(message_of(MobileManipulator<double>::create(s).error()),
             Contains("arm_targets[0]") && Contains("four-bar"));
  s = paper_scenario();
  s.waypoints = {{0, 0}};
  CHECK_THAT(message_of(MobileManipulator<double>::create(s).error()), Contains("waypoints has 1 points"));
  s = paper_scenario();
  s.robot.plant.dt = -1e-4;
  CHECK_THAT(message_of(MobileManipulator<double>::create(s).error()), Contains("dt = -0.0001"));
  s = paper_scenario();
  s.pushes = {{std::nan(""), 1.0, 0.0}};
  CHECK_THAT(message_of(MobileManipulator<double>::create(s).error()), Contains("pushes[].time_s = nan"));
  s = paper_scenario();
  s.robot.voltage_limit_v = 0.0;
  CHECK_THAT(message_of(MobileManipulator<double>::create(s).error()), Contains("voltage_limit_v = 0"));
}

TEST_CASE("RobotPlant: a non-finite input raises a fault and holds the last valid input", "[robot][plant][faults]") {
  RobotPlant<double> plant;
  plant.reset(mobarm::kinematics::Pose<double>::at(0, 0, 0), {1.5, 1.5, 1.5, 1.5});
  PlantInputs<double> in;
  in.voltage_right = in.voltage_left = 2.0;
  in.servo_command = {1500, 1500, 1500, 1500};
  for (int k = 0; k < 100; ++k) CHECK(plant.step(in) == kFaultNone);
  const double speed_before = plant.outputs().wheel_speed_right;
  in.voltage_left = std::numeric_limits<double>::quiet_NaN();
  CHECK(plant.step(in) == kFaultNonFiniteInput);
  CHECK(plant.faults() & kFaultNonFiniteInput);
  CHECK(plant.applied_inputs().voltage_left == 2.0);
  CHECK(std::isfinite(plant.outputs().wheel_speed_left));
  CHECK(plant.outputs().wheel_speed_right > speed_before);
  // Servos hold 1.5 rad at the steady command 1.5 / K.
  CHECK(plant.outputs().joint_angle[0] == Approx(1.5).epsilon(kClosedFormRel));
}

TEST_CASE("Recorder keeps every n-th tick in caller storage and counts what does not fit", "[robot][recorder]") {
  Scenario s = paper_scenario();
  MobileManipulator<double> m(s);
  std::vector<Signals<double>> storage(Recorder<Signals<double>>::capacity_for(1000, 100));
  REQUIRE(storage.size() == 10);
  Recorder<Signals<double>> rec(storage, 100);
  m.run(0.1, rec);
  CHECK(rec.size() == 10);
  CHECK_FALSE(rec.overflowed());
  CHECK(rec.records()[3].time == Approx(0.03));
  m.run(0.01, rec);
  CHECK(rec.overflowed());
  CHECK(rec.dropped() == 1);
}

TEST_CASE("a push given at run time acts at the next tick exactly as the scenario's push at that tick",
          "[robot][closed_loop]") {
  Scenario scheduled = paper_scenario();
  scheduled.pushes = {{0.5, 0.25, -0.1}};
  Scenario live = paper_scenario();
  live.pushes.clear();
  MobileManipulator<double> a(scheduled), b(live);
  for (int k = 0; k < 20'000; ++k) {
    if (k == 5000) {
      CHECK(b.push(0.2, -0.1));
      CHECK(b.push(0.05, 0.0));  // pushes before the same tick add up
      CHECK_FALSE(b.push(std::numeric_limits<double>::quiet_NaN(), 0.0));
    }
    const auto& ra = a.step();
    const auto& rb = b.step();
    REQUIRE(ra.pose == rb.pose);
    REQUIRE(ra.wheel_voltage == rb.wheel_voltage);
  }
}
