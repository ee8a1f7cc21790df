// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// What the model description (fmu_variables.cpp) and the instance (fmu_model.cpp, fmu_state.cpp)
// both need: which signals the plant FMU outputs, numbers as text, and the hash of the token.

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>

#include "mobarm/robot/robot_plant.hpp"

namespace mobarm::fmu::detail {

// The plant FMU's outputs (the closed loop outputs every signal): the plant's own outputs
// (robot::plant_output_fields, as the signals that record them), and what the FMU works out from
// them, the tool point in the arm frame and the world, and the fault bits.
inline constexpr std::array<std::string_view, 3> kPlantDerivedSignals{"tool_arm", "tool_world", "faults"};

inline bool is_plant_signal(std::string_view name) {
  bool found = false;
  robot::for_each_plant_field(robot::plant_output_fields<double>(), [&](const auto& f) { found |= f.signal == name; });
  for (auto s : kPlantDerivedSignals) found |= s == name;
  return found;
}

/// A number as the FMI XML and the messages write it (NaN, INF, 17 digits).
inline std::string number_text(double x) {
  if (std::isnan(x)) return "NaN";
  if (std::isinf(x)) return x > 0 ? "INF" : "-INF";
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", x);
  return buffer;
}

/// FNV-1a of `text`: the instantiation token and the state check.
inline std::uint64_t fnv1a(std::string_view text, std::uint64_t h = 1469598103934665603ull) {
  for (unsigned char c : text) h = (h ^ c) * 1099511628211ull;
  return h;
}

}  // namespace mobarm::fmu::detail
