// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The arm's named parameter sets (docs/model.md section 8): the drawings and builds the lengths
// come from, which differ in h1 and l5 only.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>

#include "mobarm/kinematics/arm.hpp"

namespace mobarm::kinematics {

/// The named parameter sets of docs/model.md section 8 (they differ in h1 and l5 only).
enum class ArmParameterSet : std::uint8_t { kDefault, kH60, kFig30, kArme, kMearmLib };

/// The named parameter set `set` (docs/model.md section 8).
[[nodiscard]] inline ArmParameters arm_parameters(ArmParameterSet set) noexcept {
  ArmParameters p;
  switch (set) {
    case ArmParameterSet::kDefault: break;
    case ArmParameterSet::kH60: p.h1 = 0.060; break;
    case ArmParameterSet::kFig30:
      p.h1 = 0.065;
      p.l5 = 0.040;
      break;
    case ArmParameterSet::kArme:
      p.h1 = 0.060;
      p.l5 = 0.075;
      break;
    case ArmParameterSet::kMearmLib: p.l5 = 0.0529; break;
  }
  return p;
}

/// The parameter sets' names, in ArmParameterSet's order.
inline constexpr std::array<std::string_view, 5> kArmParameterSetNames{"default", "h60", "fig30", "arme", "mearm_lib"};

/// The set named `name` (one of kArmParameterSetNames).
[[nodiscard]] inline std::optional<ArmParameterSet> arm_parameter_set(std::string_view name) noexcept {
  for (std::size_t i = 0; i < kArmParameterSetNames.size(); ++i)
    if (name == kArmParameterSetNames[i]) return static_cast<ArmParameterSet>(i);
  return std::nullopt;
}

}  // namespace mobarm::kinematics
