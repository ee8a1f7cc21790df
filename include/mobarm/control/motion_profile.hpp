// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The time-optimal rest-to-rest profile of one coordinate under speed, acceleration and jerk
// limits: the seven-phase "double S" (Biagiotti and Melchiorri, Trajectory Planning for Automatic
// Machines and Robots, 2008, section 3.4, with v0 = v1 = 0).  Jerk +J, 0, -J while the speed rises
// to v_lim, a cruise, and the mirror image down to rest:
//
//   T_j = min(A/J, sqrt(V/J))                           (the limits allow the peak speed V)
//   T_a = T_j + V/A  (A reached) or 2 T_j               T_v = L/V - T_a
//   T_v < 0: no cruise; L >= 2A^3/J^2: T_j = A/J, T_a = T_j/2 + sqrt((T_j/2)^2 + L/A)
//                        otherwise   T_j = (L/(2J))^(1/3), T_a = 2 T_j
//   duration T = 2 T_a + T_v,  peak acceleration a_lim = J T_j,  peak speed v_lim = a_lim (T_a - T_j)
//
// The profile of a path's arc length, of a joint-space move and of the gripper (control/arm_path.hpp).
// Evaluation is closed form and branch-light; sample() is noexcept and allocation-free.

#include <algorithm>
#include <cmath>

#include "mobarm/core/error.hpp"

namespace mobarm::control {

/// The limits of one coordinate's motion (all > 0; infinity allowed for none).
struct MotionLimits {
  double speed = 1.0;         ///< |ds/dt| [unit/s]
  double acceleration = 1.0;  ///< |d2s/dt2| [unit/s^2]
  double jerk = 1.0;          ///< |d3s/dt3| [unit/s^3]
};

/// Position, speed, acceleration and jerk of a profile at one time.
struct MotionSample {
  double position = 0.0;      ///< s [unit], in [0, distance]
  double speed = 0.0;         ///< ds/dt
  double acceleration = 0.0;  ///< d2s/dt2
  double jerk = 0.0;          ///< d3s/dt3
};

/// What the errors of JerkLimitedProfile::create call the distance and each limit.
struct MotionNames {
  const char* distance = "distance";          ///< the distance's name
  const char* speed = "speed";                ///< the speed limit's
  const char* acceleration = "acceleration";  ///< the acceleration limit's
  const char* jerk = "jerk";                  ///< the jerk limit's
};

/// The rest-to-rest double-S profile over `distance` (see the file's header).
class JerkLimitedProfile {
 public:
  /// Validates the distance (finite, >= 0) and the limits (> 0, not NaN; an infinite speed or
  /// acceleration is "none", the jerk must be finite) and builds the profile; the first error
  /// otherwise, named with `names`.
  [[nodiscard]] static Expected<JerkLimitedProfile> create(double distance, const MotionLimits& limits,
                                                           const MotionNames& names = {}) noexcept {
    Checks checks;
    checks.non_negative(names.distance, distance);
    // Positive and not NaN; an infinite limit is "none", but the jerk must bound the motion.
    for (auto [name, v] : {std::pair{names.speed, limits.speed}, std::pair{names.acceleration, limits.acceleration}})
      if (!checks.failed() && !(v > 0.0)) checks.fail(Error{ErrorCode::kNotPositive, name, v});
    checks.positive(names.jerk, limits.jerk);
    if (checks.failed()) return *checks.result();
    return JerkLimitedProfile(distance, limits);
  }

  /// The empty profile: no distance, no time.
  JerkLimitedProfile() noexcept = default;

  /// The total time [s].
  [[nodiscard]] double duration() const noexcept { return 2 * t_a_ + t_v_; }
  /// The distance covered [unit].
  [[nodiscard]] double distance() const noexcept { return distance_; }
  /// The highest speed reached (v_lim).
  [[nodiscard]] double peak_speed() const noexcept { return v_lim_; }
  /// The highest |acceleration| reached (a_lim).
  [[nodiscard]] double peak_acceleration() const noexcept { return jerk_ * t_j_; }
  /// Length of each jerk phase T_j, of the acceleration phase T_a and of the cruise T_v [s].
  [[nodiscard]] double jerk_time() const noexcept { return t_j_; }
  /// The acceleration phase T_a [s].
  [[nodiscard]] double acceleration_time() const noexcept { return t_a_; }
  /// The cruise T_v [s].
  [[nodiscard]] double cruise_time() const noexcept { return t_v_; }

  /// The profile at time `t` [s]; before 0 at rest at 0, after duration() at rest at distance().
  [[nodiscard]] MotionSample sample(double t) const noexcept {
    const double total = duration();
    if (!(t > 0.0)) return {};
    if (t >= total) return {distance_, 0.0, 0.0, 0.0};
    if (t <= t_a_ + t_v_ && t >= t_a_) return {v_lim_ * (t_a_ / 2 + (t - t_a_)), v_lim_, 0.0, 0.0};
    if (t < t_a_) return rising(t);
    // The deceleration mirrors the acceleration: s(t) = L - s_a(T - t).
    const MotionSample m = rising(total - t);
    return {distance_ - m.position, m.speed, -m.acceleration, m.jerk};
  }

 private:
  JerkLimitedProfile(double distance, const MotionLimits& l) noexcept : distance_(distance), jerk_(l.jerk) {
    if (!(distance > 0.0)) return;
    const double v = l.speed, a = l.acceleration, j = l.jerk;
    // The peak speed the limits allow, whether or not A is reached on the way.
    if (v * j >= a * a) {
      t_j_ = a / j;
      t_a_ = t_j_ + v / a;
    } else {
      t_j_ = std::sqrt(v / j);
      t_a_ = 2 * t_j_;
    }
    t_v_ = std::isfinite(v) ? distance / v - t_a_ : -1.0;
    if (!(t_v_ >= 0.0)) {
      // No cruise: the peak speed is below V.
      t_v_ = 0.0;
      if (std::isfinite(a) && distance >= 2 * a * a * a / (j * j)) {
        t_j_ = a / j;
        t_a_ = t_j_ / 2 + std::sqrt(t_j_ * t_j_ / 4 + distance / a);
      } else {
        t_j_ = std::cbrt(distance / (2 * j));
        t_a_ = 2 * t_j_;
      }
    }
    v_lim_ = jerk_ * t_j_ * (t_a_ - t_j_);
    // With a cruise the distance fixes v_lim exactly: v_lim (T_a + T_v) = L.
    if (t_v_ > 0.0) v_lim_ = distance / (t_a_ + t_v_);
  }

  /// The acceleration phase, 0 <= t <= T_a.
  [[nodiscard]] MotionSample rising(double t) const noexcept {
    const double a_lim = jerk_ * t_j_;
    if (t < t_j_) return {jerk_ * t * t * t / 6, jerk_ * t * t / 2, jerk_ * t, jerk_};
    if (t < t_a_ - t_j_)
      return {a_lim / 6 * (3 * t * t - 3 * t_j_ * t + t_j_ * t_j_), a_lim * (t - t_j_ / 2), a_lim, 0.0};
    const double r = t_a_ - t;
    return {v_lim_ * t_a_ / 2 - v_lim_ * r + jerk_ * r * r * r / 6, v_lim_ - jerk_ * r * r / 2, jerk_ * r, -jerk_};
  }

  double distance_ = 0.0;
  double jerk_ = 1.0;
  double t_j_ = 0.0;
  double t_a_ = 0.0;
  double t_v_ = 0.0;
  double v_lim_ = 0.0;
};

}  // namespace mobarm::control
