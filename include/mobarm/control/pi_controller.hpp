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
#include <cmath>
#include <limits>

#include "mobarm/core/error.hpp"
#include "mobarm/core/numeric.hpp"

namespace mobarm::control {

/// The PI gains.
struct PiGains {
  double kc = 0.0;    ///< proportional gain [u/e]
  double ti_s = 0.0;  ///< integral time [s]
};

/// A PI controller's gains, sample time and output limits.
struct PiParameters {
  PiGains gains;  ///< proportional gain and integral time
  double dt = 1e-4;                                          ///< [s]
  double output_min = -std::numeric_limits<double>::infinity();  ///< [u]
  double output_max = std::numeric_limits<double>::infinity();   ///< [u]

  /// The first invalid field (named `kc_name`, `ti_name`, `dt`, `output_limits`), or nothing.
  [[nodiscard]] std::optional<Error> validate(const char* kc_name = "kc",
                                              const char* ti_name = "ti_s") const noexcept {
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
  if (!std::isfinite(kc) || kc == 0.0 || !std::isfinite(horizon))
    return Error{ErrorCode::kOverflow, "kc (SIMC)", kc};
  return PiGains{kc, std::min(time_constant_s, 4.0 * horizon)};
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
    return std::clamp(kc_ * e + integral, output_min_, output_max_);
  }
  /// dI/dt [u/s] for the error `e`: Kc/Ti e, or 0 while the output is clamped and `e` would drive it
  /// deeper (conditional integration).  step() is the forward-Euler sample of this rate.
  [[nodiscard]] Scalar integral_rate(Scalar e, Scalar integral) const noexcept {
    return winding_up(e, integral) ? Scalar(0) : rate_gain_ * e;
  }

  /// One sample: the actuator command for the error `e`.
  Scalar step(Scalar e) noexcept {
    const Scalar u = output(e, integral_);
    saturated_ = kc_ * e + integral_ != u;
    if (!winding_up(e, integral_)) integral_ = flush_tiny(integral_ + integral_gain_ * e);  // core/numeric.hpp
    return u;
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
  [[nodiscard]] Scalar kc() const noexcept { return kc_; }
  /// The integral time Ti [s].
  [[nodiscard]] Scalar ti_s() const noexcept { return kc_ * dt_ / integral_gain_; }

 private:
  struct Unchecked {};
  [[nodiscard]] bool winding_up(Scalar e, Scalar integral) const noexcept {
    const Scalar raw = kc_ * e + integral;
    return (raw > output_max_ && e > 0) || (raw < output_min_ && e < 0);
  }
  PiController(const PiParameters& p, Unchecked) noexcept
      : kc_(static_cast<Scalar>(p.gains.kc)),
        integral_gain_(static_cast<Scalar>(p.gains.kc * p.dt / p.gains.ti_s)),
        rate_gain_(static_cast<Scalar>(p.gains.kc / p.gains.ti_s)),
        dt_(static_cast<Scalar>(p.dt)),
        // +-inf survives the cast to float; finite limits round to the nearest float.
        output_min_(static_cast<Scalar>(p.output_min)),
        output_max_(static_cast<Scalar>(p.output_max)) {}

  Scalar kc_;
  Scalar integral_gain_;  // Kc dt / Ti: the rate's gain times dt, folded once
  Scalar rate_gain_;      // Kc / Ti
  Scalar dt_;
  Scalar output_min_;
  Scalar output_max_;
  Scalar integral_ = 0;
  bool saturated_ = false;
};

}  // namespace mobarm::control
