// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Differential-drive kinematics, docs/model.md section 3 (eq. 1-5, with the corrections T1-T3).
//
// Frames: world {X_I, Y_I}; chassis {X_r forward, Y_r left} at A, the middle of the wheel axle.
// Pose q = [x, y, theta]: position of A in the world [m], heading counter-clockwise from X_I [rad].
//
//   direct (4):   v = (R_R phi_R + R_L phi_L) / 2,   w = (R_R phi_R - R_L phi_L) / (2 L)
//   inverse (5):  phi_R = (v + L w) / R_R,          phi_L = (v - L w) / R_L
//   unicycle (3): x' = v cos theta,  y' = v sin theta,  theta' = w
//   exact arc for (v, w) held over h:
//       x+ = x + v h sinc(w h / 2) cos(theta + w h / 2),  y+ likewise with sin,  theta+ = theta + w h
//
// L is the half-track [m] (0.24 m, half of the paper's "2b = 0.48 m"), R_R and R_L the wheel radii
// [m] (0.0095 m each by default; the paper's eq. 4 assumes them equal).  Wheel speeds are in
// [rad/s], v in [m/s], w in [rad/s].
// Errors (construction): "half_track_m", "wheel_radius_right_m", "wheel_radius_left_m" not finite
// or <= 0.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <numbers>

#include "mobarm/core/error.hpp"
#include "mobarm/core/lanes.hpp"
#include "mobarm/kinematics/angles.hpp"

namespace mobarm::kinematics {

/// The drive's geometry (the scenario's `drive` table).
struct DiffDriveParameters {
  double half_track_m = 0.24;  ///< L: half the distance between the wheels [m]
  double wheel_radius_right_m = 0.0095;  ///< R_R [m]
  double wheel_radius_left_m = 0.0095;  ///< R_L [m]

  /// The first invalid field, named as its scenario key, or nothing (all finite and > 0).
  [[nodiscard]] std::optional<Error> validate() const noexcept {
    Checks checks;
    checks.positive("half_track_m", half_track_m)
        .positive("wheel_radius_right_m", wheel_radius_right_m)
        .positive("wheel_radius_left_m", wheel_radius_left_m);
    return checks.result();
  }
};

template <typename Scalar>
/// The two wheels' angular speeds.
struct WheelSpeeds {
  Scalar right = 0;  ///< phi_R [rad/s]
  Scalar left = 0;   ///< phi_L [rad/s]
};

template <typename Scalar>
/// The chassis twist: forward speed and yaw rate.
struct BodyTwist {
  Scalar v = 0;      ///< forward speed [m/s]
  Scalar omega = 0;  ///< yaw rate [rad/s]
};

/// Pose of the chassis.  `theta` is wrapped to (-pi, pi] (use it for geometry and display);
/// `heading` is the integrated heading, continuous across +-pi (use it for unwinding, winding
/// counts and comparisons against a continuous-time reference).
template <typename Scalar>
struct Pose {
  Scalar x = 0;        ///< [m]
  Scalar y = 0;        ///< [m]
  Scalar theta = 0;    ///< heading wrapped to (-pi, pi] [rad]
  Scalar heading = 0;  ///< heading, continuous [rad]

  /// The pose at (x, y) with the continuous `heading`, `theta` its wrapped value.
  [[nodiscard]] static Pose at(Scalar x, Scalar y, Scalar heading) noexcept {
    return Pose{x, y, wrap_angle(heading), heading};
  }
};

/// Eq. 3: time derivative of (x, y, heading) for the body twist.  The right-hand side of the pose,
/// shared by the exact update and the variable-step reference.
template <typename Scalar>
[[nodiscard]] Eigen::Matrix<Scalar, 3, 1> pose_derivative(const Pose<Scalar>& q,
                                                          const BodyTwist<Scalar>& twist) noexcept {
  return {twist.v * std::cos(q.theta), twist.v * std::sin(q.theta), twist.omega};
}

/// The exact arc's increments (dx, dy, dtheta) for (v, w) held over `h` [s] from heading `theta`;
/// finite and exact for w -> 0 (series sinc).
template <typename Scalar>
[[nodiscard]] Eigen::Matrix<Scalar, 3, 1> arc_increment(Scalar theta, const BodyTwist<Scalar>& twist,
                                                        Scalar h) noexcept {
  const Scalar half_turn = twist.omega * h / 2;
  const Scalar chord = twist.v * h * sinc(half_turn);
  const Scalar mid = theta + half_turn;
  return {chord * std::cos(mid), chord * std::sin(mid), twist.omega * h};
}

/// Exact pose update for (v, w) held over `h` [s].
template <typename Scalar>
[[nodiscard]] Pose<Scalar> propagate(const Pose<Scalar>& q, const BodyTwist<Scalar>& twist,
                                     Scalar h) noexcept {
  const auto d = arc_increment(q.theta, twist, h);
  return Pose<Scalar>{q.x + d.x(), q.y + d.y(), wrap_angle(q.theta + d.z()), q.heading + d.z()};
}

/// N compensated sums side by side: each running total with the rounding error it has shed.
///
/// The error of each addition is recovered exactly by Knuth's TwoSum, six additions and no branch
/// (Neumaier's form, which gives the same error, needs a comparison of magnitudes to choose its
/// formula), so that the N sums of one add() are the same operations lane by lane and the
/// compiler may do them in one vector instruction each.
template <typename Scalar, std::size_t N>
class CompensatedSums {
 public:
  /// The N values.
  using Values = std::array<Scalar, N>;
  constexpr CompensatedSums() noexcept = default;
  /// Sums starting at `values`.
  explicit CompensatedSums(const Values& values) noexcept : sum_(L::load(values.data())) {}
  /// Adds `v[i]` to sum i, keeping its rounding error.
  void add(const Values& v) noexcept { add(L::load(v.data())); }
  /// Adds `v` to sum `i` alone.
  void add(std::size_t i, Scalar v) noexcept {
    using One = lanes::Lanes<Scalar, 1>;
    typename One::Vector sum = One::splat(sum_[i]), compensation = One::splat(compensation_[i]);
    One::compensated_add(sum, compensation, One::splat(v));
    sum_[i] = sum[0], compensation_[i] = compensation[0];
  }
  /// Restarts sum `i` at `v` (no rounding error carried).
  void set(std::size_t i, Scalar v) noexcept { sum_[i] = v, compensation_[i] = 0; }
  /// The compensated total of sum `i`.
  [[nodiscard]] Scalar value(std::size_t i) const noexcept { return sum_[i] + compensation_[i]; }
  /// Every compensated total.
  [[nodiscard]] Values values() const noexcept {
    Values out;
    L::store(out.data(), sum_ + compensation_);
    return out;
  }

 private:
  using L = lanes::Lanes<Scalar, int(N)>;
  void add(const typename L::Vector& v) noexcept { L::compensated_add(sum_, compensation_, v); }
  typename L::Vector sum_{};
  typename L::Vector compensation_{};
};

/// Integrates the pose step by step with the exact arc, in compensated sums.
///
/// A 0.1 ms step moves the base ~4e-5 m; at x = 10 m one float ulp is 1e-6 m, so plain float
/// accumulation would lose 2 % of every step.  Compensated sums keep the float pose to millimetres
/// over tens of metres (the float rounding of the compensation itself is what remains: 1.8 mm after
/// 40 m in a million steps, tests/kinematics/test_diff_drive.cpp), and cost six additions per
/// coordinate; in double the remainder is below 1e-12 m.  Heading wraps subtract 2 pi as
/// a two-term constant, so no error builds up with the number of turns.
template <typename Scalar>
class PoseIntegrator {
 public:
  PoseIntegrator() noexcept = default;
  /// An integrator starting at `q`.
  explicit PoseIntegrator(const Pose<Scalar>& q) noexcept { reset(q); }

  /// Restarts at `q`.
  void reset(const Pose<Scalar>& q) noexcept {
    sums_ = Sums({q.x, q.y, wrap_angle(q.theta), q.heading});
    refresh();
  }
  /// Advances the pose by the exact arc of `twist` held for `h` [s].
  void advance(const BodyTwist<Scalar>& twist, Scalar h) noexcept { apply(arc_increment(pose_.theta, twist, h)); }

  /// Adds increments (dx, dy, dtheta) computed by arc_increment() from pose().theta.
  void apply(const Eigen::Matrix<Scalar, 3, 1>& d) noexcept {
    sums_.add({d.x(), d.y(), d.z(), d.z()});
    constexpr Scalar kPi = std::numbers::pi_v<Scalar>;
    if (const Scalar theta = sums_.value(kTheta); !(theta > -kPi && theta <= kPi)) [[unlikely]] {
      if (theta > kPi) {
        sums_.add(kTheta, -kTwoPiHigh);
        sums_.add(kTheta, -kTwoPiLow);
      } else if (theta <= -kPi) {
        sums_.add(kTheta, kTwoPiHigh);
        sums_.add(kTheta, kTwoPiLow);
      }
      // More than a turn in one step (|omega| beyond 6e4 rad/s at a 0.1 ms tick): the rest
      // wrapped at once, so that theta stays in (-pi, pi] whatever the twist.
      if (const Scalar rest = sums_.value(kTheta); !(rest > -kPi && rest <= kPi)) sums_.set(kTheta, wrap_angle(rest));
    }
    refresh();
  }
  /// A displacement of the base in world axes [m] (a push).
  void translate(Scalar dx, Scalar dy) noexcept {
    sums_.add(0, dx);
    sums_.add(1, dy);
    refresh();
  }
  /// The current pose.
  [[nodiscard]] const Pose<Scalar>& pose() const noexcept { return pose_; }

 private:
  using Sums = CompensatedSums<Scalar, 4>;  // x, y, theta, heading
  static constexpr std::size_t kTheta = 2;
  static constexpr Scalar kTwoPiHigh = static_cast<Scalar>(2 * std::numbers::pi_v<long double>);
  static constexpr Scalar kTwoPiLow =
      static_cast<Scalar>(2 * std::numbers::pi_v<long double> - static_cast<long double>(kTwoPiHigh));

  void refresh() noexcept {
    const auto v = sums_.values();
    pose_ = Pose<Scalar>{v[0], v[1], v[2], v[3]};
  }

  Sums sums_{};
  Pose<Scalar> pose_{};
};

/// Rz(theta) of eq. 3: chassis-frame vector (point offset or velocity) into world axes.
template <typename Scalar>
[[nodiscard]] Eigen::Matrix<Scalar, 2, 1> rotate_to_world(Scalar theta,
                                                          const Eigen::Matrix<Scalar, 2, 1>& v) noexcept {
  const Scalar c = std::cos(theta), s = std::sin(theta);
  return {c * v.x() - s * v.y(), s * v.x() + c * v.y()};
}

/// A point given in the chassis frame, in world coordinates (the pose is a translation plus this
/// rotation, not the rotation alone: correction T1 of eq. 1).
template <typename Scalar>
[[nodiscard]] Eigen::Matrix<Scalar, 2, 1> chassis_to_world(const Pose<Scalar>& q,
                                                           const Eigen::Matrix<Scalar, 2, 1>& p) noexcept {
  return Eigen::Matrix<Scalar, 2, 1>(q.x, q.y) + rotate_to_world(q.theta, p);
}

/// The world point `p` in the chassis frame of pose `q` [m].
template <typename Scalar>
[[nodiscard]] Eigen::Matrix<Scalar, 2, 1> world_to_chassis(const Pose<Scalar>& q,
                                                           const Eigen::Matrix<Scalar, 2, 1>& p) noexcept {
  return rotate_to_world(-q.theta, Eigen::Matrix<Scalar, 2, 1>(p.x() - q.x, p.y() - q.y));
}

/// World-frame velocity of A for a body twist (eq. 2 then eq. 3: no sideways slip).
template <typename Scalar>
[[nodiscard]] Eigen::Matrix<Scalar, 3, 1> twist_to_world(Scalar theta, const BodyTwist<Scalar>& t) noexcept {
  return {t.v * std::cos(theta), t.v * std::sin(theta), t.omega};
}

/// Result of limit_wheel_speeds: the scaled speeds and the common factor in (0, 1].
template <typename Scalar>
struct LimitedWheelSpeeds {
  WheelSpeeds<Scalar> speeds;  ///< the scaled wheel speeds
  Scalar factor = 1;  ///< the common factor applied, in (0, 1]
};

/// Scales both wheel references by one factor so that neither exceeds `max_speed` [rad/s] in
/// magnitude.  The ratio phi_R / phi_L, hence the path curvature w / v, is kept: a single
/// saturated wheel would turn the robot.  Precondition: max_speed > 0 (validated by the owner).
template <typename Scalar>
[[nodiscard]] LimitedWheelSpeeds<Scalar> limit_wheel_speeds(const WheelSpeeds<Scalar>& w,
                                                            Scalar max_speed) noexcept {
  const Scalar peak = std::max(std::abs(w.right), std::abs(w.left));
  if (!(peak > max_speed)) return {w, Scalar(1)};
  const Scalar factor = max_speed / peak;
  return {{w.right * factor, w.left * factor}, factor};
}

/// DiffDrive::wheel_speeds (eq. 5) then limit_wheel_speeds for W robots in lanes (core/lanes.hpp),
/// each with its own geometry and limit: the same operations in the same order, so the same
/// values.
template <int W, typename Scalar>
[[gnu::always_inline]] inline void limited_wheel_speeds_lanes(
    const typename lanes::Lanes<Scalar, W>::Vector& v, const typename lanes::Lanes<Scalar, W>::Vector& omega,
    const typename lanes::Lanes<Scalar, W>::Vector& half_track, const typename lanes::Lanes<Scalar, W>::Vector& radius_right,
    const typename lanes::Lanes<Scalar, W>::Vector& radius_left, const typename lanes::Lanes<Scalar, W>::Vector& max_speed,
    typename lanes::Lanes<Scalar, W>::Vector& right, typename lanes::Lanes<Scalar, W>::Vector& left) noexcept {
  using L = lanes::Lanes<Scalar, W>;
  using V = typename L::Vector;
  const V raw_right = (v + half_track * omega) / radius_right, raw_left = (v - half_track * omega) / radius_left;
  const V peak = L::max(L::abs(raw_right), L::abs(raw_left));
  const auto over = peak > max_speed;
  const V factor = max_speed / L::select(over, peak, L::splat(1));
  right = L::select(over, raw_right * factor, raw_right);
  left = L::select(over, raw_left * factor, raw_left);
}

template <typename ScalarT>
/// Differential-drive kinematics (eq. 4, 5) for a validated geometry.
class DiffDrive {
 public:
  /// Arithmetic type.
  using Scalar = ScalarT;

  /// Validates `p` and builds the kinematics; the first error otherwise.
  [[nodiscard]] static Expected<DiffDrive> create(const DiffDriveParameters& p) noexcept {
    if (auto e = p.validate()) return *e;
    return DiffDrive(p, Unchecked{});
  }
#if MOBARM_HAS_EXCEPTIONS
  /// Host builds: as create(), throwing ParameterError (UnreachableError for an arm target) instead of
  /// returning the error.
  explicit DiffDrive(const DiffDriveParameters& p = {}) : DiffDrive(value_or_throw(create(p))) {}
#endif

  /// Eq. 4 (direct kinematics).
  [[nodiscard]] BodyTwist<Scalar> twist(const WheelSpeeds<Scalar>& w) const noexcept {
    const Scalar rim_right = radius_right_ * w.right, rim_left = radius_left_ * w.left;
    return {(rim_right + rim_left) / 2, (rim_right - rim_left) / (2 * half_track_)};
  }
  /// Eq. 5 (inverse kinematics), the exact inverse of twist().
  [[nodiscard]] WheelSpeeds<Scalar> wheel_speeds(const BodyTwist<Scalar>& t) const noexcept {
    return {(t.v + half_track_ * t.omega) / radius_right_, (t.v - half_track_ * t.omega) / radius_left_};
  }

  /// L [m].
  [[nodiscard]] Scalar half_track() const noexcept { return half_track_; }
  /// R_R [m].
  [[nodiscard]] Scalar wheel_radius_right() const noexcept { return radius_right_; }
  /// R_L [m].
  [[nodiscard]] Scalar wheel_radius_left() const noexcept { return radius_left_; }

 private:
  struct Unchecked {};
  DiffDrive(const DiffDriveParameters& p, Unchecked) noexcept
      : half_track_(static_cast<Scalar>(p.half_track_m)),
        radius_right_(static_cast<Scalar>(p.wheel_radius_right_m)),
        radius_left_(static_cast<Scalar>(p.wheel_radius_left_m)) {}

  Scalar half_track_;
  Scalar radius_right_;
  Scalar radius_left_;
};

}  // namespace mobarm::kinematics
