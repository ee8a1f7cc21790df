// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Named tolerances shared by the tests, each derived from epsilon or from a stated error bound.
#include <cmath>
#include <limits>
#include <string>

#include <catch2/catch.hpp>

#include "mobarm/core/error.hpp"

namespace mobarm::test {

inline constexpr double kMachineEps = std::numeric_limits<double>::epsilon();
/// docs/model.md section 12 item 2: ZOH matrices "to about 1e-15 absolute".
inline constexpr double kMatrixTol = 1e-15;

/// |a - b| <= rel * max(|a|, |b|).
inline bool close_relative(double a, double b, double rel) {
  return std::abs(a - b) <= rel * std::max(std::abs(a), std::abs(b));
}

/// The message an Error produces, to check that it names the parameter and quotes the value.
inline std::string message_of(const Error& e) { return describe(e); }

}  // namespace mobarm::test
