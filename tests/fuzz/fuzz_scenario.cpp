// SPDX-License-Identifier: BSD-3-Clause
// Scenario loading on the C++ side: arbitrary waypoints, targets, pushes and a few parameters
// either build a robot or give an error; a built robot runs 2000 ticks without a NaN in its
// outputs unless a fault flag says so.
#include <cmath>
#include <cstdint>
#include <cstring>

#include "mobarm/robot/mobile_manipulator.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::size_t n = size / sizeof(double);
  if (n < 8) return 0;
  std::vector<double> v(n);
  std::memcpy(v.data(), data, n * sizeof(double));
  std::size_t i = 0;
  const auto next = [&] { return v[i++ % n]; };
  mobarm::robot::Scenario s = mobarm::robot::paper_scenario();
  s.waypoints.clear();
  const std::size_t waypoints = 1 + data[0] % 6;
  for (std::size_t k = 0; k < waypoints; ++k) s.waypoints.push_back({next(), next()});
  s.arm_targets.clear();
  const std::size_t targets = data[1] % 4;
  for (std::size_t k = 0; k < targets; ++k) s.arm_targets.push_back({next(), next(), next()});
  s.pushes = {{std::abs(next()), next(), next()}};
  s.robot.base.v_max = next();
  s.robot.voltage_limit_v = (data[2] & 1) ? std::abs(next()) : std::numeric_limits<double>::infinity();
  s.robot.plant.servo.delay_s = (data[2] & 2) ? next() : 0.0128;
  s.duration_s = 0.2;
  auto robot = mobarm::robot::MobileManipulator<double>::create(s);
  if (!robot) return 0;
  for (int k = 0; k < 2000; ++k) {
    const auto& r = robot->step();
    const bool finite = std::isfinite(r.pose[0]) && std::isfinite(r.pose[1]) && std::isfinite(r.wheel_speed[0]) &&
                        std::isfinite(r.joint_angle[0]) && std::isfinite(r.tool_arm[0]);
    if (!finite && r.faults == 0) __builtin_trap();
  }
  return 0;
}
