// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// A motion's timing along a speed-limit curve (control/arm_path.hpp's scale_cartesian): the
// time-optimal speed through intervals of given length and speed cap under |a| <= A, as
// constant-acceleration pieces, and its evaluation: the arc length at a time, unsmoothed or as
// its moving average over T_s = 2A/J (acceleration steps of at most 2A become ramps of slope at
// most J; speed and acceleration stay within the unsmoothed ones').  Allocation-free.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <optional>
#include <span>

#include "mobarm/core/static_vector.hpp"

namespace mobarm::control {

/// A constant-acceleration piece of a timing: from time t [s], at arc length s [m] and speed v
/// [m/s], acceleration a [m/s^2]; area = the integral of s over time up to t [m s].
struct TimingPiece {
  double t = 0.0;     ///< [s]
  double s = 0.0;     ///< [m]
  double v = 0.0;     ///< [m/s]
  double a = 0.0;     ///< [m/s^2]
  double area = 0.0;  ///< [m s]
};

/// The shortest moving average worth taking [s] (a smoothing below it: the position is used).
inline constexpr double kShortestSmoothingS = 1e-7;

/// Appends to `pool` the time-optimal timing, from rest to rest, of K intervals of lengths `span`
/// [m] whose speeds are capped at `cap` [m/s], under |a| <= `a_max`: the speeds at the interval
/// ends from a forward and a backward pass, each interval accelerate-cruise-decelerate, then a
/// last piece at rest at `length` (the intervals' total).  The areas are not yet set
/// (integrate_timing_areas).  Returns the timing's duration [s], or nothing when the pool ran out
/// of room (what it appended is then the caller's to take back).
template <std::size_t K, std::size_t Capacity>
[[nodiscard]] std::optional<double> append_capped_timing(const std::array<double, K>& span,
                                                         const std::array<double, K>& cap, double a_max, double length,
                                                         StaticVector<TimingPiece, Capacity>& pool) noexcept {
  std::array<double, K + 1> v{};
  for (std::size_t i = 1; i < K; ++i)
    v[i] = std::min({cap[i - 1], cap[i], std::sqrt(v[i - 1] * v[i - 1] + 2 * a_max * span[i - 1])});
  for (std::size_t i = K - 1; i > 0; --i) v[i] = std::min(v[i], std::sqrt(v[i + 1] * v[i + 1] + 2 * a_max * span[i]));
  bool fits = true;
  double t = 0.0, s = 0.0;
  const auto push = [&](const TimingPiece& piece) {
    fits = fits && pool.size() < Capacity;
    if (fits) pool.push_back(piece);
  };
  auto add = [&](double duration, double v0, double a) {
    if (!(duration > 0.0)) return;
    push({t, s, v0, a, 0.0});
    s += v0 * duration + a * duration * duration / 2;
    t += duration;
  };
  for (std::size_t i = 0; i < K; ++i) {
    const double length_i = span[i], va = v[i], vb = v[i + 1];
    const double peak = std::min(cap[i], std::sqrt((2 * a_max * length_i + va * va + vb * vb) / 2));
    const double up = (peak - va) / a_max, down = (peak - vb) / a_max;
    const double cruise =
        (length_i - (peak * peak - va * va) / (2 * a_max) - (peak * peak - vb * vb) / (2 * a_max)) / peak;
    add(up, va, a_max);
    add(cruise, peak, 0.0);
    add(down, peak, -a_max);
  }
  push({t, length, 0.0, 0.0, 0.0});  // at rest at the end
  if (!fits) return std::nullopt;
  return t;
}

/// Sets each piece's area: the integral of the arc length from the first piece's start.
inline void integrate_timing_areas(std::span<TimingPiece> pieces) noexcept {
  double area = 0.0;
  for (std::size_t i = 0; i < pieces.size(); ++i) {
    pieces[i].area = area;
    if (i + 1 < pieces.size()) {
      const double d = pieces[i + 1].t - pieces[i].t;
      area += pieces[i].s * d + pieces[i].v * d * d / 2 + pieces[i].a * d * d * d / 6;
    }
    // The pieces' ends meet up to rounding; the exact end of the last is the motion's length.
  }
}

/// The piece of `pieces` in progress at time t, t > 0 and before the last piece's start.
[[nodiscard]] inline const TimingPiece& timing_piece_at(std::span<const TimingPiece> pieces, double t) noexcept {
  return *(
      std::upper_bound(pieces.begin(), pieces.end() - 1, t, [](double x, const TimingPiece& q) { return x < q.t; }) -
      1);
}

/// The integral of the unsmoothed arc length from 0 to t [m s] (0 before the start, the length
/// [m] times the time past the end after it).
[[nodiscard]] inline double timing_area(std::span<const TimingPiece> pieces, double length, double t) noexcept {
  if (!(t > 0.0)) return 0.0;
  const TimingPiece& last = pieces.back();
  if (t >= last.t) return last.area + length * (t - last.t);
  const TimingPiece& p = timing_piece_at(pieces, t);
  const double u = t - p.t;
  return p.area + p.s * u + p.v * u * u / 2 + p.a * u * u * u / 6;
}

/// The unsmoothed arc length at time t [m].
[[nodiscard]] inline double timing_position(std::span<const TimingPiece> pieces, double length, double t) noexcept {
  if (!(t > 0.0)) return 0.0;
  if (t >= pieces.back().t) return length;
  const TimingPiece& p = timing_piece_at(pieces, t);
  const double u = t - p.t;
  return p.s + p.v * u + p.a * u * u / 2;
}

/// The arc length at time t [m]: the unsmoothed one averaged over the last `smoothing` seconds.
[[nodiscard]] inline double smoothed_arc_length(std::span<const TimingPiece> pieces, double length, double smoothing,
                                                double t) noexcept {
  // Below a tenth of a microsecond the average is the position itself to far less than the
  // difference of the two areas can resolve (a jerk limit of 1e308 must not read as no motion).
  if (smoothing < kShortestSmoothingS) return std::clamp(timing_position(pieces, length, t), 0.0, length);
  const double s = (timing_area(pieces, length, t) - timing_area(pieces, length, t - smoothing)) / smoothing;
  return std::clamp(s, 0.0, length);
}

}  // namespace mobarm::control
