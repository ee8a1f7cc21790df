// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// (n, n) Padé approximant of the transport delay e^{-lambda s}, orders 1 to 10.
//
//     e^{-lambda s} ~ P_n(-lambda s) / P_n(lambda s),   P_n(x) = sum_k c_k x^k,
//     c_k = (2n - k)! n! / ((2n)! k! (n - k)!)
//
// `pade()` returns the coefficients highest power first with a monic denominator (the MATLAB
// `pade` and python-control `pade` convention).  `pade_state_space<N>()` realises it in
// controllable canonical form *in normalised time* sigma = lambda s and then rescales
// (A = A_n / lambda, B = B_n / lambda, C = C_n, D = D_n): the monic coefficients of order 10 span
// 30 decades at lambda = 12.8 ms, the normalised ones only 7.
// The model is for continuous-time and linear analysis; its step response starts at (-1)^n, so a
// time-domain simulation uses the exact DelayLine (docs/model.md Q8).
// Errors: "delay_s" not finite or <= 0; "order" outside [1, 10].

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>

#include "mobarm/core/error.hpp"
#include "mobarm/lti/state_space.hpp"

namespace mobarm::lti {

/// The highest Padé order offered.
inline constexpr int kMaxPadeOrder = 10;

/// The (n, n) Padé approximant's polynomials, highest power first, monic denominator.
struct PadeCoefficients {
  int order = 0;  ///< n, the approximant's order (1 .. 10)
  /// Highest power first; entries [0, order] are used.
  std::array<double, kMaxPadeOrder + 1> num{};
  /// denominator coefficients, highest power first; entries [0, order] are used
  std::array<double, kMaxPadeOrder + 1> den{};
  /// The numerator's order + 1 coefficients.
  [[nodiscard]] std::span<const double> numerator() const noexcept {
    return {num.data(), static_cast<std::size_t>(order) + 1};
  }
  /// The denominator's order + 1 coefficients.
  [[nodiscard]] std::span<const double> denominator() const noexcept {
    return {den.data(), static_cast<std::size_t>(order) + 1};
  }
};

namespace detail {
/// c_k of P_n, lowest power first; c_{k+1} = c_k (n - k) / ((2n - k)(k + 1)), with no factorials.
inline std::array<double, kMaxPadeOrder + 1> pade_series(int order) noexcept {
  std::array<double, kMaxPadeOrder + 1> c{};
  c[0] = 1.0;
  // The bound repeats the validated range so that no caller can index past the array.
  for (int k = 0; k < order && k < kMaxPadeOrder; ++k)
    c[static_cast<std::size_t>(k) + 1] =
        c[static_cast<std::size_t>(k)] * (order - k) / (double(2 * order - k) * (k + 1));
  return c;
}
inline std::optional<Error> validate_pade(double delay_s, int order) noexcept {
  Checks checks;
  checks.positive("delay_s", delay_s).in_range("order", order, 1, kMaxPadeOrder);
  return checks.result();
}
}  // namespace detail

/// The (order, order) Padé approximant of e^{-delay_s s}; an error for a negative or non-finite delay or an
/// order outside 1 .. 10.
[[nodiscard]] inline Expected<PadeCoefficients> pade(double delay_s, int order) noexcept {
  if (auto e = detail::validate_pade(delay_s, order)) return *e;
  const auto c = detail::pade_series(order);
  PadeCoefficients p;
  p.order = order;
  // Coefficient of s^k: c_k (-lambda)^k (num), c_k lambda^k (den); divide by c_n lambda^n.
  const auto n = static_cast<std::size_t>(std::min(order, kMaxPadeOrder));
  std::array<double, kMaxPadeOrder + 1> power{};  // lambda^k
  power[0] = 1.0;
  for (std::size_t k = 1; k <= n; ++k) power[k] = power[k - 1] * delay_s;
  const double lead = c[n] * power[n];
  for (std::size_t k = 0; k <= n; ++k) {
    const double sign = (k % 2 == 0) ? 1.0 : -1.0;
    p.den[n - k] = c[k] * power[k] / lead;
    p.num[n - k] = sign * c[k] * power[k] / lead;
  }
  // delay_s^n overflows (1e308) or underflows to zero (1e-308): the quotients are inf or NaN.
  for (std::size_t k = 0; k <= n; ++k)
    if (!std::isfinite(p.den[k]) || !std::isfinite(p.num[k])) return Error{ErrorCode::kOverflow, "delay_s", delay_s};
  return p;
}

/// The order-N Padé approximant of e^{-delay_s s} as a state space, realised in normalised time (see the
/// file's header).
template <int N>
[[nodiscard]] Expected<StateSpace<N, 1, 1>> pade_state_space(double delay_s) noexcept {
  static_assert(N >= 1 && N <= kMaxPadeOrder, "Padé order must lie in [1, 10]");
  if (auto e = detail::validate_pade(delay_s, N)) return *e;
  const auto c = detail::pade_series(N);
  std::array<double, N + 1> num{};
  std::array<double, N + 1> den{};
  for (std::size_t k = 0; k <= static_cast<std::size_t>(N); ++k) {
    den[N - k] = c[k];
    num[N - k] = (k % 2 == 0) ? c[k] : -c[k];
  }
  auto normalised = tf2ss<N>(num, den);
  if (!normalised) return normalised.error();
  StateSpace<N, 1, 1> sys = normalised.value();
  sys.a /= delay_s;
  sys.b /= delay_s;
  if (!sys.a.allFinite() || !sys.b.allFinite()) return Error{ErrorCode::kOverflow, "delay_s", delay_s};
  return sys;
}

}  // namespace mobarm::lti
