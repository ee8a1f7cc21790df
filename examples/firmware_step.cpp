// SPDX-License-Identifier: BSD-3-Clause
// The float closed-loop step compiled alone: its object size is the step's code size on the target.
#include "mobarm/robot/mobile_manipulator.hpp"

using Robot = mobarm::robot::MobileManipulator<float>;
const mobarm::robot::Signals<float>& step_once(Robot& robot) noexcept { return robot.step(); }
