// SPDX-License-Identifier: BSD-3-Clause
// A control loop as firmware writes it: a statically allocated float robot, no exceptions, no RTTI,
// no heap (built with -fno-exceptions -fno-rtti -DEIGEN_NO_MALLOC), a fixed-rate loop calling
// step(), and configuration errors reported as values.
#include <cstdio>
#include <optional>

#include "mobarm/robot/mobile_manipulator.hpp"

namespace {

using Robot = mobarm::robot::MobileManipulator<float>;

// Static storage, constructed once at start-up; nothing is allocated after that.
std::optional<Robot> g_robot;

void report(const mobarm::Error& e) {
  char message[192];
  mobarm::describe(e, message, sizeof message);
  std::printf("configuration rejected: %s\n", message);
}

}  // namespace

int main() {
  // A bad configuration comes back as an error value, never as an exception or an abort.
  mobarm::robot::Scenario bad = mobarm::robot::paper_scenario();
  bad.arm_targets = {{0.30, 0.0, 0.0}};
  if (auto rejected = Robot::create_in(g_robot, bad)) report(*rejected);

  const mobarm::robot::Scenario scenario = mobarm::robot::paper_scenario();
  // Built in place: the start-up stack holds the robot's parts, not a copy of the robot.
  if (auto rejected = Robot::create_in(g_robot, scenario)) {
    report(*rejected);
    return 1;
  }

  // The fixed-rate loop: on a target this body runs from a 10 kHz timer interrupt.
  const long ticks = static_cast<long>(scenario.duration_s / scenario.robot.plant.dt + 0.5);
  unsigned targets_reached = 0;
  for (long k = 0; k < ticks; ++k) {
    const auto& s = g_robot->step();
    if (s.mode == mobarm::control::Mode::kDone) targets_reached = s.target;
    if (k % 200000 == 0)
      std::printf("t=%7.2f s  pose (%7.3f, %7.3f, %+6.3f)  wheels %+7.2f %+7.2f rad/s  mode %s\n", s.time,
                  static_cast<double>(s.pose[0]), static_cast<double>(s.pose[1]), static_cast<double>(s.pose[2]),
                  static_cast<double>(s.wheel_speed[0]), static_cast<double>(s.wheel_speed[1]),
                  mobarm::control::mode_name(s.mode));
  }
  const auto& last = g_robot->last();
  std::printf("targets reached: %u, faults 0x%x, tool (%.2f, %.2f, %.2f) mm\n", targets_reached,
              static_cast<unsigned>(last.faults), static_cast<double>(last.tool_arm[0]) * 1e3,
              static_cast<double>(last.tool_arm[1]) * 1e3, static_cast<double>(last.tool_arm[2]) * 1e3);
  return last.faults == 0 && targets_reached == 3 ? 0 : 1;
}
