// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Discrete PI controller with output limits and conditional-integration anti-windup, and the
// tuning rules that compute its gains from plant parameters (docs/model.md Q2, Q4, section 11).
//
//     u_raw[k] = Kc e[k] + I[k],   u[k] = clamp(u_raw[k], u_min, u_max)
//     I[k+1]   = I[k] + Kc dt / Ti e[k]      unless u_raw is beyond a limit and e pushes further
//
// (forward-Euler integral, so u[k] depends on e[k] only through the proportional term).
// Conditional integration freezes the integrator while the output is clamped and the error would
// drive it deeper, so a long saturation does not wind it up.
// Units: e in the measurement's unit, u in the actuator's, Kc [u/e], Ti [s], dt [s].
// Errors (construction): "kc", "ti_s", "dt" not finite or <= 0; "output_limits" NaN or not
// ordered (infinite limits mean "none").

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "mobarm/core/error.hpp"
#include "mobarm/core/lanes.hpp"
#include "mobarm/core/numeric.hpp"

namespace mobarm::control {

/// The PI gains.
struct PiGains {
  double kc = 0.0;    ///< proportional gain [u/e]
  double ti_s = 0.0;  ///< integral time [s]
};

/// A PI controller's gains, sample time and output limits.
struct PiParameters {
  PiGains gains;                                                 ///< proportional gain and integral time
  double dt = 1e-4;                                              ///< [s]
  double output_min = -std::numeric_limits<double>::infinity();  ///< [u]
  double output_max = std::numeric_limits<double>::infinity();   ///< [u]

  /// The first invalid field (named `kc_name`, `ti_name`, `dt`, `output_limits`), or nothing.
  [[nodiscard]] std::optional<Error> validate(const char* kc_name = "kc", const char* ti_name = "ti_s") const noexcept {
    Checks checks;
    checks.positive(kc_name, gains.kc).positive(ti_name, gains.ti_s).positive("dt", dt);
    if (std::isnan(output_min) || std::isnan(output_max) || !(output_min < output_max))
      checks.fail(Error{ErrorCode::kUnordered, "output_limits", output_min, output_max});
    return checks.result();
  }
};

/// Kessler's modulus optimum (Betragsoptimum) for K / ((1 + T1 s)(1 + Tsigma s)), T1 >> Tsigma:
/// Kc = T1 / (2 K Tsigma), Ti = T1; closed loop ~ 1 / (2 Tsigma^2 s^2 + 2 Tsigma s + 1).
[[nodiscard]] inline Expected<PiGains> modulus_optimum(double gain, double dominant_time_constant_s,
                                                       double small_time_constant_s) noexcept {
  Checks checks;
  checks.positive("gain", gain)
      .positive("dominant_time_constant_s", dominant_time_constant_s)
      .positive("small_time_constant_s", small_time_constant_s);
  if (checks.failed()) return *checks.result();
  const double kc = dominant_time_constant_s / (2.0 * gain * small_time_constant_s);
  if (!std::isfinite(kc) || kc == 0.0) return Error{ErrorCode::kOverflow, "kc (modulus optimum)", kc};
  return PiGains{kc, dominant_time_constant_s};
}

/// SIMC / lambda (IMC) tuning for first order plus dead time K e^{-theta s} / (1 + tau s) with the
/// closed-loop time constant tau_c (Skogestad 2003): Kc = tau / (K (tau_c + theta)),
/// Ti = min(tau, 4 (tau_c + theta)).  tau_c = theta is the "tight" choice of docs/model.md Q2.
[[nodiscard]] inline Expected<PiGains> simc_first_order_dead_time(double gain, double time_constant_s,
                                                                  double dead_time_s,
                                                                  double closed_loop_time_constant_s) noexcept {
  Checks checks;
  checks.positive("gain", gain)
      .positive("time_constant_s", time_constant_s)
      .non_negative("dead_time_s", dead_time_s)
      .positive("closed_loop_time_constant_s", closed_loop_time_constant_s);
  if (checks.failed()) return *checks.result();
  const double horizon = closed_loop_time_constant_s + dead_time_s;
  const double kc = time_constant_s / (gain * horizon);
  if (!std::isfinite(kc) || kc == 0.0 || !std::isfinite(horizon)) return Error{ErrorCode::kOverflow, "kc (SIMC)", kc};
  return PiGains{kc, std::min(time_constant_s, 4.0 * horizon)};
}

/// A PI law's gains and limits as one controller's Scalar or a vector of controllers' lanes
/// (core/lanes.hpp): what pi_step() reads.
template <typename V>
struct PiLaw {
  V kc{};             ///< Kc [u/e]
  V integral_gain{};  ///< Kc dt / Ti: the integral's rate gain times dt, folded once [u/e]
  V output_min{};     ///< [u] (-inf: none)
  V output_max{};     ///< [u] (+inf: none)

  /// Every member, in order (lanes::Columns stores a batch's laws by them).
  static constexpr auto members() noexcept {
    return std::array{&PiLaw::kc, &PiLaw::integral_gain, &PiLaw::output_min, &PiLaw::output_max};
  }
};

/// True where the output `raw` = Kc e + I is beyond a limit and the error `e` drives it deeper:
/// conditional integration holds the integrator there.
template <typename V>
[[nodiscard, gnu::always_inline]] inline auto winding_up(const PiLaw<V>& g, const V& raw, const V& e) noexcept {
  const V zero = lanes::splat<V>(0);
  return lanes::either(lanes::both(raw > g.output_max, e > zero), lanes::both(raw < g.output_min, e < zero));
}

/// One sample of the PI law (see the file's header) for the error `e`: returns the output and
/// advances `integral`, flushed below kFlushBelow.  One controller's Scalar or a vector of them; a
/// NaN error gives a NaN output and integral.
template <typename V>
[[gnu::always_inline]] inline V pi_step(const PiLaw<V>& g, V& integral, const V& e) noexcept {
  const V raw = g.kc * e + integral;
  const V u = lanes::clamp<V>(raw, g.output_min, g.output_max);
  const auto hold = winding_up(g, raw, e);
  if (!lanes::all(hold)) [[likely]]
    integral = lanes::select<V>(hold, integral, lanes::flush_tiny(integral + g.integral_gain * e));
  return u;
}

template <typename ScalarT>
/// Discrete PI controller with output limits and conditional-integration anti-windup (see the file's header
/// for the law).
class PiController {
 public:
  /// Arithmetic type of the state and output.
  using Scalar = ScalarT;

  /// Validates `p` and builds the controller with a zero integrator; the first error otherwise.
  [[nodiscard]] static Expected<PiController> create(const PiParameters& p) noexcept {
    if (auto e = p.validate()) return *e;
    return PiController(p, Unchecked{});
  }
#if MOBARM_HAS_EXCEPTIONS
  /// Host builds: as create(), throwing ParameterError (UnreachableError for an arm target) instead of
  /// returning the error.
  explicit PiController(const PiParameters& p) : PiController(value_or_throw(create(p))) {}
#endif

  /// The law itself, with the integrator state given: the command for the error `e`.  Pure, so
  /// that a continuous-time right-hand side evaluates the same law as step().
  [[nodiscard]] Scalar output(Scalar e, Scalar integral) const noexcept {
    return lanes::clamp(law_.kc * e + integral, law_.output_min, law_.output_max);
  }
  /// dI/dt [u/s] for the error `e`: Kc/Ti e, or 0 while the output is clamped and `e` would drive it
  /// deeper (conditional integration).  step() is the forward-Euler sample of this rate.
  [[nodiscard]] Scalar integral_rate(Scalar e, Scalar integral) const noexcept {
    return winding_up(law_, law_.kc * e + integral, e) ? Scalar(0) : rate_gain_ * e;
  }

  /// One sample: the actuator command for the error `e`.
  Scalar step(Scalar e) noexcept {
    saturated_ = law_.kc * e + integral_ != output(e, integral_);
    return pi_step(law_, integral_, e);
  }

  /// Sets the integrator so that a zero error gives `u` (bumpless start at a steady state).
  void hold(Scalar u) noexcept {
    integral_ = u;
    saturated_ = false;
  }
  /// Zeroes the integrator.
  void reset() noexcept { hold(Scalar(0)); }
  /// The integrator state I [u].
  [[nodiscard]] Scalar integral() const noexcept { return integral_; }
  /// True when the last step's output was clamped to a limit.
  [[nodiscard]] bool saturated() const noexcept { return saturated_; }
  /// The proportional gain Kc [u/e].
  [[nodiscard]] Scalar kc() const noexcept { return law_.kc; }
  /// The integral time Ti [s].
  [[nodiscard]] Scalar ti_s() const noexcept { return law_.kc * dt_ / law_.integral_gain; }
  /// The law's gains and limits.
  [[nodiscard]] const PiLaw<Scalar>& law() const noexcept { return law_; }

 private:
  struct Unchecked {};
  PiController(const PiParameters& p, Unchecked) noexcept
      // +-inf survives the cast to float; finite limits round to the nearest float.
      : law_{static_cast<Scalar>(p.gains.kc), static_cast<Scalar>(p.gains.kc * p.dt / p.gains.ti_s),
             static_cast<Scalar>(p.output_min), static_cast<Scalar>(p.output_max)},
        rate_gain_(static_cast<Scalar>(p.gains.kc / p.gains.ti_s)),
        dt_(static_cast<Scalar>(p.dt)) {}

  PiLaw<Scalar> law_;
  Scalar rate_gain_;  // Kc / Ti
  Scalar dt_;
  Scalar integral_ = 0;
  bool saturated_ = false;
};

}  // namespace mobarm::control
