// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Angle helpers shared by the kinematics and the controllers.

#include <cmath>
#include <numbers>
#include <type_traits>

namespace mobarm::kinematics {

/// The angle equal to `a` modulo 2 pi in (-pi, pi].  Exact for |a| <= pi (returned unchanged).
template <typename Scalar>
[[nodiscard]] Scalar wrap_angle(Scalar a) noexcept {
  constexpr Scalar kPi = std::numbers::pi_v<Scalar>;
  constexpr Scalar kTwoPi = 2 * std::numbers::pi_v<Scalar>;
  if (a > -kPi && a <= kPi) return a;
  Scalar w = std::remainder(a, kTwoPi);  // in [-pi, pi]
  if (w <= -kPi) w += kTwoPi;
  return w;
}

/// sin(x)/x, with its Taylor series near 0 so that no small x is ever divided by.  The switch point
/// makes the first omitted term (x^6/5040) fall below the type's epsilon.
template <typename Scalar>
[[nodiscard]] Scalar sinc(Scalar x) noexcept {
  constexpr Scalar kSeriesBelow = std::is_same_v<Scalar, float> ? Scalar(3e-2) : Scalar(1e-3);
  if (std::abs(x) < kSeriesBelow) {
    const Scalar x2 = x * x;
    return Scalar(1) - x2 / Scalar(6) * (Scalar(1) - x2 / Scalar(20));
  }
  return std::sin(x) / x;
}

/// `radians` in degrees.
[[nodiscard]] constexpr double degrees(double radians) noexcept {
  return radians * (180.0 / std::numbers::pi);
}
/// `degrees` in radians.
[[nodiscard]] constexpr double radians(double degrees) noexcept {
  return degrees * (std::numbers::pi / 180.0);
}

}  // namespace mobarm::kinematics
