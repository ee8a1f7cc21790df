// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Angle helpers shared by the kinematics and the controllers.

#include <cmath>
#include <numbers>
#include <type_traits>

#include "mobarm/core/lanes.hpp"

namespace mobarm::kinematics {

/// The angle equal to `a` modulo 2 pi in (-pi, pi], for one robot's Scalar or a vector of lanes
/// (core/lanes.hpp).  Exact: `a` itself inside, a - 2 pi or a + 2 pi where that lands inside (exact
/// there by Sterbenz's lemma, and remainder's result), std::remainder beyond (several turns), lane
/// by lane.
template <typename V>
[[nodiscard, gnu::always_inline]] inline V wrap_angle(const V& a) noexcept {
  using Scalar = lanes::ScalarOf<V>;
  constexpr Scalar kPi = std::numbers::pi_v<Scalar>;
  constexpr Scalar kTwoPi = 2 * std::numbers::pi_v<Scalar>;
  if (lanes::all(lanes::both(a > -kPi, a <= kPi))) [[likely]]
    return a;
  const V turned = lanes::select<V>(a > kPi, a - kTwoPi, lanes::select<V>(a <= -kPi, a + kTwoPi, a));
  const auto inside = lanes::both(turned > -kPi, turned <= kPi);
  if (lanes::all(inside)) return turned;
  const V several_turns = lanes::where(lanes::negate(inside), a, [](Scalar angle) MOBARM_INLINE_LAMBDA {
    Scalar w = std::remainder(angle, kTwoPi);  // in [-pi, pi]
    if (w <= -kPi) w += kTwoPi;
    return w;
  });
  return lanes::select<V>(inside, turned, several_turns);
}

/// sin(x)/x, with its Taylor series near 0 so that no small x is ever divided by.  The switch point
/// makes the first omitted term (x^6/5040) fall below the type's epsilon.  One robot's Scalar or a
/// vector of lanes.
template <typename V>
[[nodiscard, gnu::always_inline]] inline V sinc(const V& x) noexcept {
  using Scalar = lanes::ScalarOf<V>;
  constexpr Scalar kSeriesBelow = std::is_same_v<Scalar, float> ? Scalar(3e-2) : Scalar(1e-3);
  const auto series = lanes::abs(x) < kSeriesBelow;
  const V x2 = x * x;
  const V near_zero = Scalar(1) - x2 / Scalar(6) * (Scalar(1) - x2 / Scalar(20));
  if (lanes::all(series)) [[likely]]
    return near_zero;
  // The division is by 1 in the series lanes.
  return lanes::select<V>(series, near_zero, lanes::sin(x) / lanes::select<V>(series, lanes::splat<V>(1), x));
}

/// `radians` in degrees.
[[nodiscard]] constexpr double degrees(double radians) noexcept { return radians * (180.0 / std::numbers::pi); }
/// `degrees` in radians.
[[nodiscard]] constexpr double radians(double degrees) noexcept { return degrees * (std::numbers::pi / 180.0); }

}  // namespace mobarm::kinematics
