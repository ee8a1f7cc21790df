// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Times given in seconds become tick counts once, at construction.  A count must be exactly
// representable (below 2^53) and fit the integer that holds it, or it is refused: a settle time of
// 5e5 s must not wrap to 0.1 s in 32 bits, and a push at 1e16 s must not land at t = 0.

#include <cmath>
#include <cstdint>
#include <limits>

#include "mobarm/core/error.hpp"

namespace mobarm {

/// round(seconds / dt) as an integer of type Int, or an error naming `name`: kNonFinite, kNegative,
/// or kOutOfRange with the admissible [0, max] seconds.
template <class Int = std::int64_t>
[[nodiscard]] inline Expected<Int> ticks_for(const char* name, double seconds, double dt) noexcept {
  Checks checks;
  checks.non_negative(name, seconds).positive("dt", dt);
  if (checks.failed()) return *checks.result();
  constexpr double kExact = 9007199254740992.0;  // 2^53
  const double limit = std::min(kExact, static_cast<double>(std::numeric_limits<Int>::max()));
  const double ticks = std::round(seconds / dt);
  if (!(ticks <= limit)) return Error{ErrorCode::kOutOfRange, name, seconds, 0.0, limit * dt};
  return static_cast<Int>(ticks);
}

}  // namespace mobarm
