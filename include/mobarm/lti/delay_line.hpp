// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Exact transport delay of a whole number of samples, on a ring buffer.
//
//     y[k] = u[k - N]      (y[k] = 0 for k < N)
//
// N = round(delay / dt) is fixed at construction and must not exceed the compile-time `Capacity`.
// The buffer is never shifted: one read and one write at a moving index per step, O(1) whatever N.
// N = 0 is a pass-through.
//
// A ratio delay/dt that is not an integer (beyond 1e-9 relative) is rejected: silently rounding a
// delay changes the loop's phase margin.  round(), never a truncating cast: 0.0127 / 1e-4
// evaluates to 126.99999999999999.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>

#include "mobarm/core/error.hpp"

namespace mobarm::lti {

/// Whole samples in `delay_s` at `dt_s`.  Errors: "delay_s" negative or non-finite, "dt" <= 0,
/// "delay_s" not a whole number of samples (the message quotes delay, dt and the ratio).
[[nodiscard]] inline Expected<std::size_t> delay_samples(double delay_s, double dt_s) noexcept {
  Checks checks;
  checks.non_negative("delay_s", delay_s).positive("dt", dt_s);
  if (checks.failed()) return *checks.result();
  const double ratio = delay_s / dt_s;
  const double samples = std::round(ratio);
  constexpr double kRelativeTolerance = 1e-9;
  // A positive delay that rounds to no sample (dt = 1e8 s against 12.8 ms) would vanish silently.
  if (!std::isfinite(ratio) || std::abs(ratio - samples) > kRelativeTolerance * std::max(1.0, ratio) ||
      (delay_s > 0.0 && samples == 0.0))
    return Error{ErrorCode::kNotIntegerSamples, "delay_s", delay_s, dt_s, ratio};
  // Found by fuzz_scenario: a huge ratio would overflow the conversion (undefined behaviour).  No
  // buffer holds 2^32 samples, so that is the largest count worth representing.
  constexpr double kMaxSamples = 4294967296.0;
  if (samples > kMaxSamples) return Error{ErrorCode::kExceedsCapacity, "delay_s", samples, kMaxSamples};
  return static_cast<std::size_t>(samples);
}

/// Tags a constructor whose argument the caller has checked (DelayLine::fits).
struct Checked {
  explicit Checked() = default;
};

template <typename ScalarT, std::size_t Capacity>
/// Exact delay of a whole number of samples (at most `Capacity`) on a ring buffer (see the file's header).
class DelayLine {
 public:
  /// Arithmetic type of the samples.
  using Scalar = ScalarT;
  static constexpr std::size_t kCapacity = Capacity;  ///< the most samples it can delay

  /// A delay of `samples` samples (at most Capacity), initially holding zeros; an error otherwise.
  [[nodiscard]] static Expected<DelayLine> create(std::size_t samples) noexcept {
    if (samples > Capacity)
      return Error{ErrorCode::kExceedsCapacity, "delay samples", static_cast<double>(samples),
                   static_cast<double>(Capacity)};
    return DelayLine(samples, Unchecked{});
  }
  /// A delay of `delay_s` [s] at the sample period `dt_s` [s]: refused unless the ratio is a whole number (to
  /// 1e-9) within Capacity.
  [[nodiscard]] static Expected<DelayLine> create(double delay_s, double dt_s) noexcept {
    auto n = delay_samples(delay_s, dt_s);
    if (!n) return n.error();
    if (n.value() > Capacity)
      return Error{ErrorCode::kExceedsCapacity, "delay_s", static_cast<double>(n.value()),
                   static_cast<double>(Capacity)};
    return DelayLine(n.value(), Unchecked{});
  }

  /// A delay of `samples` samples that the caller checked against Capacity (fits()): built in
  /// place, where a member cannot take a returned copy.
  DelayLine(Checked, std::size_t samples) noexcept : DelayLine(samples, Unchecked{}) {
    MOBARM_ASSERT(fits(samples), "DelayLine: more samples than its capacity");
  }
  /// True when a delay of `samples` samples fits.
  [[nodiscard]] static constexpr bool fits(std::size_t samples) noexcept { return samples <= Capacity; }

#if MOBARM_HAS_EXCEPTIONS
  /// Host builds: as create(), throwing ParameterError (UnreachableError for an arm target) instead of
  /// returning the error.
  explicit DelayLine(std::size_t samples) : DelayLine(value_or_throw(create(samples))) {}
  /// Host builds: as create(), throwing ParameterError instead of returning the error.
  DelayLine(double delay_s, double dt_s) : DelayLine(value_or_throw(create(delay_s, dt_s))) {}
#endif

  /// One sample: returns u[k - N] and stores `u`.
  Scalar step(Scalar u) noexcept {
    if (samples_ == 0) return u;
    const Scalar y = buffer_[head_];
    buffer_[head_] = u;
    head_ = (head_ + 1 == samples_) ? 0 : head_ + 1;
    return y;
  }

  /// u[k - N]: the value the next step() returns, without advancing.
  [[nodiscard]] Scalar front() const noexcept { return samples_ == 0 ? Scalar(0) : buffer_[head_]; }
  /// N, the delay in samples.
  [[nodiscard]] std::size_t samples() const noexcept { return samples_; }
  /// Fills the buffer with `value` (the output of the next N steps).
  void reset(Scalar value = Scalar(0)) noexcept {
    buffer_.fill(value);
    head_ = 0;
  }
  /// Oldest-first contents, for inspection and for restarting from a recorded state.
  [[nodiscard]] Scalar at(std::size_t age_from_oldest) const noexcept {
    return buffer_[(head_ + age_from_oldest) % (samples_ == 0 ? 1 : samples_)];
  }

 private:
  struct Unchecked {};
  DelayLine(std::size_t samples, Unchecked) noexcept : samples_(samples) { buffer_.fill(Scalar(0)); }

  std::array<Scalar, (Capacity == 0 ? 1 : Capacity)> buffer_{};
  std::size_t samples_ = 0;
  std::size_t head_ = 0;
};

}  // namespace mobarm::lti
