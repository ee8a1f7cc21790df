// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Errors as values, for construction-time validation and for the few step-path functions that can
// fail on geometry (arm IK).  A firmware build (-fno-exceptions) uses `Expected<T>` returned by the
// `create()` factories; a host build may also use the throwing constructors, which wrap the same
// validation and throw `mobarm::ParameterError` / `mobarm::UnreachableError`.
//
// An `Error` is a trivially copyable value: a code, the parameter's name (a static string) and up to
// three numbers whose meaning the code fixes (see `ErrorCode`).  `describe()` turns it into the
// message text that both the exceptions and the Python bindings carry.

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <optional>
#include <string_view>
#include <utility>

#if defined(__cpp_exceptions)
#include <stdexcept>
#include <string>
#define MOBARM_HAS_EXCEPTIONS 1
#else
#define MOBARM_HAS_EXCEPTIONS 0
#endif

/// Internal invariants (tier b): checked in debug builds, type-checked but not evaluated with
/// NDEBUG.  Never used for user input, which gets an Error at construction.
#if defined(NDEBUG)
#define MOBARM_ASSERT(condition, what) ((void)sizeof(!(condition)))
#else
#define MOBARM_ASSERT(condition, what) \
  ((condition) ? (void)0 : ::mobarm::detail::assertion_failed(#condition, what, __FILE__, __LINE__))
#endif

namespace mobarm {

namespace detail {
[[noreturn]] inline void assertion_failed(const char* condition, const char* what, const char* file,
                                          int line) noexcept {
  std::fprintf(stderr, "%s:%d: mobarm internal check failed: %s (%s)\n", file, line, what, condition);
  std::abort();
}
}  // namespace detail

/// What went wrong.  The comment gives the meaning of (value, bound, bound2) for each code.
enum class ErrorCode : std::uint8_t {
  kNonFinite,               ///< value: the offending value (NaN or inf)
  kNotPositive,             ///< value must be > 0
  kNegative,                ///< value must be >= 0
  kOutOfRange,              ///< value must lie in [bound, bound2]
  kNotLess,                 ///< value must be < bound
  kNotIntegerSamples,       ///< value: delay [s]; bound: dt [s]; bound2: delay/dt
  kExceedsCapacity,         ///< value: required samples; bound: compile-time capacity
  kLeadingCoefficientZero,  ///< value: the coefficient (zero)
  kImproper,                ///< value: numerator degree; bound: denominator degree
  kWrongSize,               ///< value: given size; bound: expected size
  kTooFewPoints,            ///< value: given count; bound: minimum count
  kUnordered,               ///< value: lower end; bound: upper end
  kSingular,                ///< value: dt [s] at which the named matrix is singular
  kFourBarNeverCloses,      ///< value: l4 [m]; bound: smallest |l4 - l3I| reachable
  kOverflow,                ///< value: the input whose result (a coefficient, a gain) is not a finite double
  kNotWhole,                ///< value must be a whole number (a count)
  // Arm workspace limits (docs/model.md section 5), in the order arm_ik checks them.
  kAsinDomain,       ///< value: rho_xy [m]; bound: d5 [m]  (needs rho_xy >= d5)
  kBehindYawAxis,    ///< value: r + l1 + l5 [m]; bound: 0  (needs > 0)
  kTriangle,         ///< value: s [m]; bound, bound2: |l2 - l3|, l2 + l3
  kFourBarClosure,   ///< value: s [m]; bound, bound2: the s range over which the four-bar closes
  kFourBarAssembly,  ///< (servo angles) value: f [m]; bound, bound2: |l4 - l3O|, l4 + l3O
  kServoRange,       ///< value: the servo angle [rad]; bound, bound2: the servo's range
  // Added after the arm's codes, whose numbers the batched IK returns.
  kUnsupported,  ///< value: the choice this CPU or build cannot run (an instruction level)
  kNotBatched,  ///< value: the index of a scenario choice the batched robots do not model (none today: every command level and the encoders run batched; the code keeps its number)
  kCollinear,   ///< value: |b x c| [m^2] of the three points that should span a circle
  kOnAxis,      ///< value: the start's distance from an arc's axis [m] (0: no circle)
  kNoDirection,  ///< value: the largest component of a direction that is zero
};

/// A validation error as a value: what went wrong, with which parameter and value; `format_error` writes the
/// message.
struct Error {
  ErrorCode code{};  ///< what went wrong
  /// the parameter's name, as the user spells it (a scenario key where there is one)
  const char* parameter = "";
  double value = 0.0;   ///< the offending value
  double bound = 0.0;   ///< the bound it violates (meaning depends on `code`)
  double bound2 = 0.0;  ///< the second bound of a range (meaning depends on `code`)
  /// where along a path the limit is violated: the first unreachable point [m] (NaN: not a path's)
  double at[3] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN(),
                  std::numeric_limits<double>::quiet_NaN()};
  /// The struct the parameter belongs to ("arm" for "home[theta1]"), when `parameter` is not a
  /// dotted key of its own: describe() prints "scope.parameter".
  const char* scope = "";

  /// True for the workspace limits that arm IK reports (an unreachable target, not a bad parameter).
  [[nodiscard]] constexpr bool is_unreachable() const noexcept {
    return code >= ErrorCode::kAsinDomain && code <= ErrorCode::kServoRange;
  }
};

namespace detail {
/// The shortest of %.15g, %.16g, %.17g that reads back as `v`: -0.24 prints as -0.24, not as
/// -0.23999999999999999, and no value is ever shown rounded to something else.
struct Number {
  char text[32];
  explicit Number(double v) noexcept {
    for (int precision = 15; precision <= 17; ++precision) {
      std::snprintf(text, sizeof text, "%.*g", precision, v);
      if (!std::isfinite(v) || std::strtod(text, nullptr) == v) return;
    }
  }
};
}  // namespace detail

/// The message of the code and its numbers alone (describe() adds the place along a path).
inline int describe_limit(const Error& e, char* out, std::size_t size) noexcept {
  if (*e.scope != '\0') {
    // "scope." first, then the message of the unscoped error after it (no buffer of its own).
    const int n = std::snprintf(out, size, "%s.", e.scope);
    if (n < 0 || std::size_t(n) >= size) return n;
    Error unscoped = e;
    unscoped.scope = "";
    const int rest = describe_limit(unscoped, out + n, size - std::size_t(n));
    return rest < 0 ? rest : n + rest;
  }
  const char* p = e.parameter;
  const detail::Number value(e.value), bound(e.bound), bound2(e.bound2);
  const char* v = value.text;
  const char* b = bound.text;
  const char* b2 = bound2.text;
  switch (e.code) {
    case ErrorCode::kNonFinite: return std::snprintf(out, size, "%s = %s: must be finite", p, v);
    case ErrorCode::kNotPositive: return std::snprintf(out, size, "%s = %s: must be > 0", p, v);
    case ErrorCode::kNegative: return std::snprintf(out, size, "%s = %s: must be >= 0", p, v);
    case ErrorCode::kOutOfRange: return std::snprintf(out, size, "%s = %s: must lie in [%s, %s]", p, v, b, b2);
    case ErrorCode::kNotLess: return std::snprintf(out, size, "%s = %s: must be < %s", p, v, b);
    case ErrorCode::kNotIntegerSamples:
      return std::snprintf(out, size, "%s = %s s is not a whole number of samples of dt = %s s (delay/dt = %s)", p, v,
                           b, b2);
    case ErrorCode::kExceedsCapacity:
      return std::snprintf(out, size, "%s needs %.0f samples, more than the capacity %.0f", p, e.value, e.bound);
    case ErrorCode::kLeadingCoefficientZero:
      return std::snprintf(out, size, "%s = %g: the leading denominator coefficient must be non-zero", p, e.value);
    case ErrorCode::kImproper:
      return std::snprintf(out, size, "%s: numerator degree %.0f exceeds denominator degree %.0f (improper)", p,
                           e.value, e.bound);
    case ErrorCode::kWrongSize: return std::snprintf(out, size, "%s has size %.0f, expected %.0f", p, e.value, e.bound);
    case ErrorCode::kTooFewPoints:
      return std::snprintf(out, size, "%s has %.0f points, needs at least %.0f", p, e.value, e.bound);
    case ErrorCode::kUnordered:
      return std::snprintf(out, size, "%s = [%s, %s]: lower end must be below upper end", p, v, b);
    case ErrorCode::kSingular: return std::snprintf(out, size, "%s is singular at dt = %s s", p, v);
    case ErrorCode::kNotWhole: return std::snprintf(out, size, "%s = %s: must be a whole number", p, v);
    case ErrorCode::kUnsupported: return std::snprintf(out, size, "%s = %s: not supported by this CPU or build", p, v);
    case ErrorCode::kNotBatched:
      return std::snprintf(out, size,
                           "%s: choice %s (counting from 0) is not modelled by the batched robots (step a "
                           "MobileManipulator)",
                           p, v);
    case ErrorCode::kOverflow:
      return std::snprintf(out, size, "%s = %s: the result is not representable (overflows a double)", p, v);
    case ErrorCode::kFourBarNeverCloses:
      return std::snprintf(out, size, "%s: the four-bar can never close (l4 = %g m, gap %g m)", p, e.value, e.bound);
    case ErrorCode::kAsinDomain:
      return std::snprintf(out, size, "%s: unreachable, asin domain: rho_xy = %.6g m < d5 = %.6g m", p, e.value,
                           e.bound);
    case ErrorCode::kBehindYawAxis:
      return std::snprintf(out, size, "%s: unreachable, behind the yaw axis: r + l1 + l5 = %.6g m <= 0", p, e.value);
    case ErrorCode::kTriangle:
      return std::snprintf(out, size, "%s: unreachable, triangle: s = %.6g m outside [%.6g, %.6g] m", p, e.value,
                           e.bound, e.bound2);
    case ErrorCode::kFourBarClosure:
      return std::snprintf(out, size, "%s: unreachable, four-bar closure: s = %.6g m outside [%.6g, %.6g] m", p,
                           e.value, e.bound, e.bound2);
    case ErrorCode::kFourBarAssembly:
      return std::snprintf(out, size,
                           "%s: the four-bar cannot be assembled: f = %.6g m outside [%.6g, %.6g] m or "
                           "crank angle outside (0, pi)",
                           p, e.value, e.bound, e.bound2);
    case ErrorCode::kCollinear:
      return std::snprintf(out, size,
                           "%s: the arc's three points are collinear (|b x c| = %s m^2): no circle passes through them",
                           p, v);
    case ErrorCode::kOnAxis:
      return std::snprintf(out, size, "%s: the arc starts on its axis (%s m from it): no circle turns about it", p, v);
    case ErrorCode::kNoDirection:
      return std::snprintf(out, size, "%s: the axis is the zero vector (largest component %s): no direction", p, v);
    case ErrorCode::kServoRange:
      return std::snprintf(out, size, "%s: unreachable, servo range: %.6g rad (%.4g deg) outside [%.6g, %.6g] rad", p,
                           e.value, e.value * 57.29577951308232, e.bound, e.bound2);
  }
  return std::snprintf(out, size, "%s: unknown error", p);
}

/// Writes the message into `out` (always NUL-terminated) and returns its length: the limit, and
/// for a path the first point along it that violates the limit.  No allocation.
inline int describe(const Error& e, char* out, std::size_t size) noexcept {
  int n = describe_limit(e, out, size);
  if (n < 0 || std::isnan(e.at[0]) || static_cast<std::size_t>(n) >= size) return n;
  const detail::Number x(e.at[0]), y(e.at[1]), z(e.at[2]);
  return n + std::snprintf(out + n, size - static_cast<std::size_t>(n), ", first at (%s, %s, %s) m", x.text, y.text,
                           z.text);
}

/// A value or the first validation error.  Minimal stand-in for C++23 std::expected.
template <class T>
class Expected {
 public:
  /// A value.
  Expected(T value) : value_(std::move(value)) {}  // NOLINT(google-explicit-constructor)
  /// An error.
  Expected(const Error& error) : error_(error) {}  // NOLINT(google-explicit-constructor)

  /// True when this holds a value.
  [[nodiscard]] bool has_value() const noexcept { return value_.has_value(); }
  /// True when this holds a value.
  explicit operator bool() const noexcept { return has_value(); }
  /// Precondition: has_value() (asserted in debug builds).
  T& value() & noexcept {
    MOBARM_ASSERT(value_.has_value(), "Expected::value() of an error");
    return *value_;
  }
  /// The value. Precondition: has_value() (asserted in debug builds).
  const T& value() const& noexcept {
    MOBARM_ASSERT(value_.has_value(), "Expected::value() of an error");
    return *value_;
  }
  /// The value, moved out. Precondition: has_value().
  T&& value() && noexcept {
    MOBARM_ASSERT(value_.has_value(), "Expected::value() of an error");
    return std::move(*value_);
  }
  /// The value's members. Precondition: has_value().
  T* operator->() noexcept { return &value(); }
  /// The value's members. Precondition: has_value().
  const T* operator->() const noexcept { return &value(); }
  /// Precondition: !has_value().
  [[nodiscard]] const Error& error() const noexcept { return error_; }

 private:
  std::optional<T> value_;
  Error error_{};
};

/// Chains the checks of one validation routine and keeps the first failure.
class Checks {
 public:
  /// Fails with kNotFinite unless `v` is finite.
  constexpr Checks& finite(const char* name, double v) noexcept {
    if (!failed() && !std::isfinite(v)) first_ = Error{ErrorCode::kNonFinite, name, v};
    return *this;
  }
  /// Fails unless `v` is finite and > 0.
  constexpr Checks& positive(const char* name, double v) noexcept {
    finite(name, v);
    if (!failed() && !(v > 0.0)) first_ = Error{ErrorCode::kNotPositive, name, v};
    return *this;
  }
  /// Fails unless `v` is finite and >= 0.
  constexpr Checks& non_negative(const char* name, double v) noexcept {
    finite(name, v);
    if (!failed() && v < 0.0) first_ = Error{ErrorCode::kNegative, name, v};
    return *this;
  }
  /// Fails unless `v` is finite and in [lo, hi].
  constexpr Checks& in_range(const char* name, double v, double lo, double hi) noexcept {
    finite(name, v);
    if (!failed() && !(v >= lo && v <= hi)) first_ = Error{ErrorCode::kOutOfRange, name, v, lo, hi};
    return *this;
  }
  /// Fails unless lo < hi (both finite).
  constexpr Checks& ordered(const char* name, double lo, double hi) noexcept {
    finite(name, lo).finite(name, hi);
    if (!failed() && !(lo < hi)) first_ = Error{ErrorCode::kUnordered, name, lo, hi};
    return *this;
  }
  template <class Derived>
  /// Fails with kNotFinite unless every coefficient of `m` is finite.
  constexpr Checks& all_finite(const char* name, const Derived& m) noexcept {
    for (decltype(m.size()) i = 0; i < m.size() && !failed(); ++i) finite(name, static_cast<double>(m.data()[i]));
    return *this;
  }
  /// Records `e` unless an earlier check failed.
  constexpr Checks& fail(const Error& e) noexcept {
    if (!failed()) first_ = e;
    return *this;
  }
  /// Records `e` (another routine's result) unless an earlier check failed.
  constexpr Checks& merge(const std::optional<Error>& e) noexcept {
    if (e) fail(*e);
    return *this;
  }
  /// True once a check has failed.
  [[nodiscard]] constexpr bool failed() const noexcept { return first_.has_value(); }
  /// The first failure, or nothing.
  [[nodiscard]] constexpr const std::optional<Error>& result() const noexcept { return first_; }

 private:
  std::optional<Error> first_;
};

/// An error of a model derived from what the user typed (its matrices, their discretisation:
/// "A", "Ad", "I - A*dt/2", ...) under the name of the parameter that caused it, `culprit` with
/// its `value`: an overflow as kOverflow, a singular matrix as kSingular at the same dt.  Errors
/// of dt itself pass unchanged, since dt is what the user typed.
[[nodiscard]] constexpr Error blamed_on(Error e, const char* culprit, double value) noexcept {
  const std::string_view p = e.parameter;
  if (p == "dt" || p == "prewarp_frequency") return e;
  if (e.code == ErrorCode::kSingular) {
    e.parameter = culprit;
    return e;
  }
  return Error{ErrorCode::kOverflow, culprit, value};
}

#if MOBARM_HAS_EXCEPTIONS
/// The error's message as a string (format_error).
inline std::string describe(const Error& e) {
  char buffer[512];
  describe(e, buffer, sizeof buffer);
  return buffer;
}

/// A parameter or input failed validation.  Derives from std::invalid_argument (Python: ValueError).
class ParameterError : public std::invalid_argument {
 public:
  /// Wraps `e`, with its message as what().
  explicit ParameterError(const Error& e) : std::invalid_argument(describe(e)), error_(e) {}
  /// The error as a value.
  [[nodiscard]] const Error& error() const noexcept { return error_; }

 private:
  Error error_;
};

/// An arm target lies outside the workspace; the error names the limit, the quantity and its bound.
class UnreachableError : public ParameterError {
 public:
  using ParameterError::ParameterError;
};

/// Throws `e` as UnreachableError (a workspace limit) or ParameterError.
[[noreturn]] inline void throw_error(const Error& e) {
  if (e.is_unreachable()) throw UnreachableError(e);
  throw ParameterError(e);
}

/// Throws `*e` when it holds an error.
inline void throw_if(const std::optional<Error>& e) {
  if (e) throw_error(*e);
}

/// Host convenience: the value, or the error thrown as an exception.
template <class T>
T value_or_throw(Expected<T>&& r) {
  if (!r) throw_error(r.error());
  return std::move(r).value();
}
#endif

}  // namespace mobarm
