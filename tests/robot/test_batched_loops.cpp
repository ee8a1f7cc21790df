// SPDX-License-Identifier: BSD-3-Clause
// The batched inner loops and plants against N MobileManipulators driven at the setpoints level
// (the reference), each robot with its own scenario.
#include <catch2/catch.hpp>

#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "mobarm/robot/batched/batched_manipulator.hpp"
#include "support/tolerances.hpp"

namespace {

using mobarm::robot::BatchedManipulator;
using mobarm::robot::CommandLevel;
using mobarm::robot::MobileManipulator;
using mobarm::robot::Scenario;
using mobarm::test::kEnginesAgreeRel;

/// n >= 5 robots of the paper's scenario with spread parameters; robots 1 to 4 each exercise one path.
std::vector<Scenario> scenarios(int n, unsigned seed) {
  REQUIRE(n >= 5);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> f(0.9, 1.1);
  std::vector<Scenario> out(n, mobarm::robot::paper_scenario());
  for (auto& s : out) {
    s.robot.plant.wheel.b0 *= f(rng);
    s.robot.plant.servo.time_constant_s *= f(rng);
    s.robot.plant.drive.half_track_m *= f(rng);
  }
  out[1].robot.voltage_limit_v = 6.0;                                   // the wheel PI saturates: the anti-windup path
  out[2].robot.servo_reading = mobarm::robot::ServoReading::kUnitGain;  // references straight to the servos
  // Pushes on their own ticks (robot 3 twice in one tick, robot 4 at tick 0), the others none.
  for (auto& x : out) x.pushes = {};
  out[3].pushes = {{1.0, 0.2, -0.1}, {1.0, 0.0, 0.3}, {2.5, -0.4, 0.0}};
  out[4].pushes = {{0.0, 0.05, 0.05}, {1.7, 0.1, 0.0}};
  return out;
}

}  // namespace

TEST_CASE("batched loops: N robots at the setpoints level equal N MobileManipulators within 1e-12") {
  constexpr int N = 5;
  const auto s = scenarios(N, 3);
  auto batch = std::make_unique<BatchedManipulator<double, N>>();
  REQUIRE_FALSE(batch->configure(std::span<const Scenario, N>(s.data(), N)));
  std::vector<MobileManipulator<double>> robots;
  for (int i = 0; i < N; ++i) {
    robots.emplace_back(s[i]);
    const auto& q = robots[i].plant().outputs();
    std::array<double, 4> joints = q.joint_angle;
    batch->reset(i, q.pose, joints);
    robots[i].command().level = CommandLevel::kSetpoints;
  }
  typename BatchedManipulator<double, N>::Setpoints r;
  double worst = 0;
  for (long k = 0; k < 30'000; ++k) {
    const double t = double(k) * 1e-4;
    for (int i = 0; i < N; ++i) {
      auto& c = robots[i].command();
      c.wheel_reference = {40.0 * std::sin(t + i), 30.0 * std::cos(0.7 * t + i)};
      for (int j = 0; j < 4; ++j) c.joint_reference[j] = 1.5 + 0.3 * std::sin(2.0 * t + j + i);
      // One tick of non-finite references for two robots: held at their last finite ones, as the
      // single robot holds them.
      if (k == 10'000 && i == 2) c.wheel_reference[0] = std::numeric_limits<double>::quiet_NaN();
      if (k == 10'000 && i == 4) c.joint_reference[1] = std::numeric_limits<double>::infinity();
      r.wheel_reference_right[i] = c.wheel_reference[0];
      r.wheel_reference_left[i] = c.wheel_reference[1];
      for (int j = 0; j < 4; ++j) r.joint_reference[j][i] = c.joint_reference[j];
      robots[i].step();
    }
    batch->step(r);
    const auto& o = batch->plant().outputs();
    for (int i = 0; i < N; ++i) {
      const auto& m = robots[i].plant().outputs();
      const auto cmp = [&](double a, double b) {
        worst = std::max(worst, std::abs(a - b) / std::max(1.0, std::abs(b)));
      };
      cmp(o.wheel_speed_right[i], m.wheel_speed_right);
      cmp(o.wheel_speed_left[i], m.wheel_speed_left);
      for (int j = 0; j < 4; ++j) cmp(o.joint_angle[j][i], m.joint_angle[j]);
      cmp(o.x[i], m.pose.x);
      cmp(o.y[i], m.pose.y);
      cmp(o.heading[i], m.pose.heading);
      cmp(batch->inputs().voltage_right[i], robots[i].last().wheel_voltage[0]);
      for (int j = 0; j < 4; ++j) cmp(batch->inputs().servo_command[j][i], robots[i].last().servo_command[j]);
    }
  }
  CHECK(worst < kEnginesAgreeRel);
  for (int i = 0; i < N; ++i) {
    const bool bad = i == 2 || i == 4;
    CHECK(((batch->plant().faults(i) & mobarm::robot::kFaultNonFiniteCommand) != 0) == bad);
    CHECK(((robots[i].faults() & mobarm::robot::kFaultNonFiniteCommand) != 0) == bad);
  }
  CHECK(std::abs(batch->inputs().voltage_right[1]) <= 6.0);
  CHECK(std::abs(batch->plant().outputs().y[3] - robots[3].plant().outputs().pose.y) < kEnginesAgreeRel);
}

TEST_CASE("batched loops: a robot reset later starts its own pushes over at its tick 0") {
  constexpr int N = 5;
  auto s = scenarios(N, 9);
  s[0].pushes = {{0.01, 0.5, 0.0}};
  s[1].pushes = {{0.01, 0.5, 0.0}};
  auto batch = std::make_unique<BatchedManipulator<double, N>>();
  REQUIRE_FALSE(batch->configure(std::span<const Scenario, N>(s.data(), N)));
  typename BatchedManipulator<double, N>::Setpoints still;
  for (int k = 0; k < 50; ++k) batch->step(still);  // 5 ms: no push yet
  batch->reset(1, {}, {1.5, 1.5, 1.5, 1.5});
  for (int k = 0; k < 51; ++k) batch->step(still);  // robot 0 pushed at its tick 100, robot 1 not yet
  CHECK(batch->plant().outputs().x[0] == 0.5);
  CHECK(batch->plant().outputs().x[1] == 0.0);
  for (int k = 0; k < 50; ++k) batch->step(still);
  CHECK(batch->plant().outputs().x[1] == 0.5);
}

TEST_CASE("batched loops: encoder feedback at the setpoints level equals N MobileManipulators within 1e-12") {
  // Robots 1 and 3 read their encoders (counts per sample; edge timing with a finer disk), the
  // others the exact speeds: the laws, the encoders and their counts as the single robot's.
  constexpr int N = 5;
  auto s = scenarios(N, 7);
  s[1].robot.sensors.wheel_feedback = mobarm::robot::WheelFeedback::kEncoder;
  s[3].robot.sensors.wheel_feedback = mobarm::robot::WheelFeedback::kEncoder;
  s[3].robot.sensors.encoder.estimator = mobarm::robot::SpeedEstimator::kEdgeTiming;
  s[3].robot.sensors.encoder.slots = 64;
  auto batch = std::make_unique<BatchedManipulator<double, N>>();
  REQUIRE_FALSE(batch->configure(std::span<const Scenario, N>(s.data(), N), /*every_encoder=*/false));
  CHECK(batch->encoders().feedback(1));
  CHECK_FALSE(batch->encoders().feedback(0));
  CHECK(batch->encoders().updated(1));
  CHECK_FALSE(batch->encoders().updated(0));  // nothing reads robot 0's encoders: not updated
  // Every robot's encoders updated, to compare them all (the default: what a caller that records them needs).
  REQUIRE_FALSE(batch->configure(std::span<const Scenario, N>(s.data(), N)));
  CHECK(batch->encoders().updated(0));
  std::vector<MobileManipulator<double>> robots;
  for (int i = 0; i < N; ++i) {
    robots.emplace_back(s[i]);
    const auto& q = robots[i].plant().outputs();
    batch->reset(i, q.pose, q.joint_angle);
    robots[i].command().level = CommandLevel::kSetpoints;
  }
  typename BatchedManipulator<double, N>::Setpoints r;
  double worst = 0;
  std::int64_t edges = 0;
  for (long k = 0; k < 20'000; ++k) {
    const double t = double(k) * 1e-4;
    for (int i = 0; i < N; ++i) {
      auto& c = robots[i].command();
      c.wheel_reference = {20.0 + 10.0 * std::sin(t + i), 15.0 * std::cos(0.7 * t + i)};
      for (int j = 0; j < 4; ++j) c.joint_reference[j] = 1.5;
      r.wheel_reference_right[i] = c.wheel_reference[0];
      r.wheel_reference_left[i] = c.wheel_reference[1];
      for (int j = 0; j < 4; ++j) r.joint_reference[j][i] = c.joint_reference[j];
      robots[i].step();
    }
    batch->step(r);
    const auto& o = batch->plant().outputs();
    for (int i = 0; i < N; ++i) {
      const auto& m = robots[i].plant().outputs();
      const auto cmp = [&](double a, double b) {
        worst = std::max(worst, std::abs(a - b) / std::max(1.0, std::abs(b)));
      };
      cmp(o.wheel_speed_right[i], m.wheel_speed_right);
      cmp(o.wheel_speed_left[i], m.wheel_speed_left);
      cmp(batch->inputs().voltage_right[i], robots[i].plant().applied_inputs().voltage_right);
      cmp(o.x[i], m.pose.x);
      for (int side = 0; side < 2; ++side) {
        REQUIRE(batch->encoders().encoder(i, side).count() == robots[i].encoder(side).count());
        cmp(batch->encoders().encoder(i, side).speed(), robots[i].encoder(side).speed());
      }
    }
    edges += batch->encoders().encoder(1, 0).count() != 0;
  }
  INFO("worst " << worst);
  CHECK(worst <= kEnginesAgreeRel);
  CHECK(edges > 1000);  // the encoders counted
}

TEST_CASE("batched loops: configure names the robot whose scenario is invalid") {
  constexpr int N = 5;
  auto s = scenarios(N, 5);
  s[2].robot.supervisor.settle_time_s = -1.0;
  auto batch = std::make_unique<BatchedManipulator<double, N>>();
  auto e = batch->configure(std::span<const Scenario, N>(s.data(), N));
  REQUIRE(e);
  CHECK(batch->failed_robot() == 2);
  CHECK(std::string(e->parameter) == "supervisor.settle_time_s");
}
