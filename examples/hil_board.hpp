// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// What a controller board runs, whatever carries its bytes: the scenario compiled into it, the
// float RobotController built from it, and the link's controller end (hil/controller_link.hpp)
// fed one byte at a time.  examples/hil_controller.cpp runs it on the host over a serial port or a
// pseudo-terminal, examples/firmware_hil.cpp on the emulated Cortex-M4F over its UART.
//
// The board's scenario is the paper's, or (`--short-drive`) a 10 s run through every mode: a drive
// to (0.3, 0.1) m, no pushes.  The simulator must run the same one (`mobarm hil paper`, or with
// `--set waypoints=[[0,0],[0.3,0.1]] --set duration_s=10 --set pushes=[]`): the parameters are the
// board's own, as on a real one.
#include <cstdint>
#include <optional>

#include "mobarm/hil/controller_link.hpp"
#include "mobarm/robot/robot_controller.hpp"
#include "mobarm/robot/scenario.hpp"

namespace board_link {

using Controller = mobarm::robot::RobotController<float>;

/// The scenario compiled into the board.
inline mobarm::robot::Scenario scenario(bool short_drive) {
  auto s = mobarm::robot::paper_scenario();
  if (short_drive) {
    s.waypoints = {{0.0, 0.0}, {0.3, 0.1}};
    s.pushes.clear();
    s.duration_s = 10.0;
  }
  return s;
}

/// The controller and the link's end around it, in static storage.
struct Board {
  std::optional<Controller> controller;
  std::optional<mobarm::hil::ControllerLink<Controller>> link;
};

/// Builds the board's controller; false (with the reason in `message`) when the scenario is refused.
[[gnu::noinline]] inline bool start(Board& b, bool short_drive, char* message, std::size_t size) {
  const auto s = scenario(short_drive);
  if (auto refused = Controller::create_in(b.controller, s)) {
    mobarm::describe(*refused, message, size);
    return false;
  }
  b.link.emplace(*b.controller, static_cast<std::uint32_t>(s.robot.plant.dt * 1e9 + 0.5));
  return true;
}

}  // namespace board_link
