// SPDX-License-Identifier: BSD-3-Clause
// Determinism, long runs and independent instances on several threads.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <numbers>
#include <thread>
#include <vector>

#include "mobarm/host/batch.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "support/tolerances.hpp"

using mobarm::test::kClosedFormRel;
using mobarm::test::kHeldAbs;

using namespace mobarm::robot;
namespace host = mobarm::host;

namespace {
/// The state-carrying fields of a record, for bitwise comparison.
std::vector<double> fingerprint(MobileManipulator<double>& m, long long ticks, long long every) {
  std::vector<double> out;
  for (long long k = 0; k < ticks; ++k) {
    const auto& r = m.step();
    if (k % every == 0)
      out.insert(out.end(), {r.pose[0], r.pose[1], r.pose[3], r.wheel_speed[0], r.wheel_speed[1], r.wheel_voltage[0],
                             r.joint_angle[0], r.joint_angle[1], r.joint_angle[2], r.tool_arm[0], r.tool_arm[2]});
  }
  return out;
}
bool bit_identical(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}
}  // namespace

TEST_CASE("two runs of the paper scenario are bit-identical, also after reset()", "[reliability][determinism]") {
  const Scenario s = paper_scenario();
  MobileManipulator<double> a(s), b(s);
  const auto ticks = std::llround(s.duration_s / s.robot.plant.dt);
  const auto fa = fingerprint(a, ticks, 97);
  CHECK(bit_identical(fa, fingerprint(b, ticks, 97)));
  a.reset();
  CHECK(bit_identical(fa, fingerprint(a, ticks, 97)));
}

TEST_CASE("independent instances stepped on two threads equal the serial runs", "[reliability][threads]") {
  Scenario fast = paper_scenario(), slow = paper_scenario();
  fast.duration_s = slow.duration_s = 30.0;
  slow.robot.base.v_max = 0.3;
  const long long ticks = 300'000;
  MobileManipulator<double> serial_fast(fast), serial_slow(slow);
  const auto expected_fast = fingerprint(serial_fast, ticks, 13), expected_slow = fingerprint(serial_slow, ticks, 13);
  std::vector<double> got_fast, got_slow;
  std::thread t1([&] {
    MobileManipulator<double> m(fast);
    got_fast = fingerprint(m, ticks, 13);
  });
  std::thread t2([&] {
    MobileManipulator<double> m(slow);
    got_slow = fingerprint(m, ticks, 13);
  });
  t1.join();
  t2.join();
  CHECK(bit_identical(got_fast, expected_fast));
  CHECK(bit_identical(got_slow, expected_slow));
}

TEST_CASE("1e7 steps parked: the settled states do not drift", "[reliability][long_run]") {
  Scenario s = paper_scenario();
  s.pushes.clear();
  MobileManipulator<double> m(s);
  for (long k = 0; k < 1'200'000; ++k) m.step();  // arrived, arm done
  REQUIRE(m.last().mode == mobarm::control::Mode::kDone);
  const auto settled = m.last();
  for (long k = 0; k < 10'000'000; ++k) m.step();  // 1000 s more
  const auto& r = m.last();
  CHECK(r.faults == 0);
  CHECK(std::abs(r.pose[0] - settled.pose[0]) < kHeldAbs);
  CHECK(std::abs(r.pose[1] - settled.pose[1]) < kHeldAbs);
  CHECK(std::abs(r.pose[3] - settled.pose[3]) < kHeldAbs);
  for (int j = 0; j < 4; ++j) CHECK(std::abs(r.joint_angle[j] - settled.joint_angle[j]) < kClosedFormRel);
  // The wheels have come to rest exactly (states flushed, no subnormal tail).
  CHECK(r.wheel_speed[0] == 0.0);
  CHECK(r.wheel_speed[1] == 0.0);
}

TEST_CASE("1e7 steps driving a circle: heading well defined, no drift off the circle", "[reliability][long_run]") {
  RobotPlant<double> plant;
  plant.reset(mobarm::kinematics::Pose<double>{}, {1.5, 1.5, 1.5, 1.5});
  PlantInputs<double> in;
  in.voltage_right = 2.0;
  in.voltage_left = 1.0;
  for (int j = 0; j < 4; ++j) in.servo_command[j] = plant.servo_command_for(j, 1.5);
  for (long k = 0; k < 200'000; ++k) plant.step(in);  // 20 s: the wheels have settled
  // Steady circle: centre from the current pose and the steady twist.
  const auto q0 = plant.outputs().pose;
  const auto t0 = plant.outputs().twist;
  const double radius = t0.v / t0.omega;
  const double cx = q0.x - radius * std::sin(q0.theta), cy = q0.y + radius * std::cos(q0.theta);
  double worst_off_circle = 0.0;
  for (long k = 0; k < 10'000'000; ++k) {
    plant.step(in);
    if (k % 100'000 == 0) {
      const auto& q = plant.outputs().pose;
      worst_off_circle = std::max(worst_off_circle, std::abs(std::hypot(q.x - cx, q.y - cy) - radius));
      REQUIRE(q.theta > -std::numbers::pi);
      REQUIRE(q.theta <= std::numbers::pi);
    }
  }
  const auto& q = plant.outputs().pose;
  INFO("radius " << radius << " m, worst distance off the circle " << worst_off_circle << " m");
  CHECK(worst_off_circle < 1e-9);
  // Continuous heading: the steady yaw rate times the time.
  CHECK(q.heading - q0.heading == Approx(t0.omega * 1000.0).epsilon(1e-9));
  CHECK(std::abs(std::remainder(q.heading - q.theta, 2 * std::numbers::pi)) < 1e-9);
  CHECK(plant.faults() == 0);
}

TEST_CASE("run_batch on threads returns each run as the serial run would", "[reliability][batch]") {
  std::vector<Scenario> sweep;
  for (double v : {0.3, 0.4, 0.5}) {
    Scenario s = paper_scenario();
    s.duration_s = 20.0;
    s.robot.base.v_max = v;
    sweep.push_back(s);
  }
  Scenario bad = paper_scenario();
  bad.robot.plant.dt = -1.0;
  sweep.push_back(bad);
  const auto runs = host::run_batch(sweep, 100, 2);
  REQUIRE(runs.size() == 4);
  CHECK_FALSE(runs[3].ok);
  CHECK(std::string(runs[3].error.parameter) == "dt");
  for (std::size_t i = 0; i < 3; ++i) {
    REQUIRE(runs[i].ok);
    MobileManipulator<double> m(sweep[i]);
    std::size_t k = 0, row = 0;
    bool same = runs[i].records.size() == 2000;
    m.run(sweep[i].duration_s, [&](const Signals<double>& r) noexcept {
      if (k++ % 100 == 0 && row < runs[i].records.size()) {
        same = same && r.pose[0] == runs[i].records[row].pose[0] && r.pose[3] == runs[i].records[row].pose[3];
        ++row;
      }
    });
    CHECK(same);
  }
}
