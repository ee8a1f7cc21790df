// SPDX-License-Identifier: BSD-3-Clause
// Scenario files on the C++ side: any text either loads (and the robot it describes is built and
// stepped, or refused with an Error) or raises ScenarioError / ParameterError.  Nothing else may
// escape: no crash, no other exception, no NaN in the outputs without a fault flag.
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>

#include "mobarm/host/scenario_file.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  mobarm::host::NamedScenario named;
  try {
    named = mobarm::host::scenario_from_toml(text, "fuzz");
  } catch (const mobarm::host::ScenarioError&) {
    return 0;
  } catch (const mobarm::ParameterError&) {
    return 0;
  }
  auto robot = mobarm::robot::MobileManipulator<double>::create(named.scenario);
  if (!robot) return 0;
  for (int k = 0; k < 500; ++k) {
    const auto& r = robot->step();
    const bool finite = std::isfinite(r.pose[0]) && std::isfinite(r.pose[1]) && std::isfinite(r.wheel_voltage[0]);
    if (!finite && r.faults == 0) __builtin_trap();
  }
  return 0;
}
