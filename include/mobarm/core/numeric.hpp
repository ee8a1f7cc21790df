// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Keeping the step path out of the subnormal range.
//
// A stable loop at rest decays toward zero; some 400 s after the wheels stop its states reach the
// subnormal range, where x86 arithmetic is ~100 times slower (the parked step cost grew 9x).  Flush-
// to-zero hardware would help, but a library must not change the process-wide floating-point mode.
// Instead, state variables whose magnitude falls below sqrt(min_normal) are set to zero: products of
// two such quantities (a tiny yaw rate squared in the series sinc, a tiny state times a small
// coefficient) then stay normal.  A threshold of min_normal / epsilon was tried first and was not
// enough: the PI integrator settled at 2e-291 and the yaw rate derived from it underflowed when
// squared.  The values flushed are below 1.5e-154 in double and 1.1e-19 in float, far under any
// physical resolution of the robot's signals.

#include <cmath>
#include <limits>
#include <type_traits>

namespace mobarm {

/// sqrt(numeric_limits<Scalar>::min()), spelled out so that it is a compile-time constant.
template <typename Scalar>
inline constexpr Scalar kFlushBelow = std::is_same_v<Scalar, float> ? Scalar(1.0842021724855044e-19)
                                                                    : Scalar(1.4916681462400413e-154);
static_assert(kFlushBelow<double> * kFlushBelow<double> >= std::numeric_limits<double>::min());
static_assert(kFlushBelow<float> * kFlushBelow<float> >= std::numeric_limits<float>::min());

/// `v`, or 0 when |v| < kFlushBelow: keeps integrator states out of the subnormal range, where some FPUs trap
/// or slow down.
template <typename Scalar>
[[nodiscard]] inline Scalar flush_tiny(Scalar v) noexcept {
  return std::abs(v) < kFlushBelow<Scalar> ? Scalar(0) : v;
}

/// The Euclidean norm of (a, b, ...) as std::hypot gives it, to an ulp: the plain square root of
/// the sum of squares where that sum is a normal number, hypot's scaling only where it would
/// overflow or underflow.  glibc's hypot is far slower (docs/performance.md), paid every tick by a summary.
template <typename Scalar, typename... Rest>
[[nodiscard]] inline Scalar norm_of(Scalar a, Rest... rest) noexcept {
  const Scalar sum = ((a * a) + ... + (Scalar(rest) * Scalar(rest)));
  if (sum < std::numeric_limits<Scalar>::max() && sum >= std::numeric_limits<Scalar>::min()) [[likely]]
    return std::sqrt(sum);
  return std::hypot(a, Scalar(rest)...);
}

}  // namespace mobarm
