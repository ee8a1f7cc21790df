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
#include "mobarm/core/fields.hpp"
#include "mobarm/core/lanes.hpp"
#include "mobarm/kinematics/angles.hpp"

namespace mobarm::kinematics {

/// The drive's geometry (the scenario's `drive` table).
struct DiffDriveParameters {
  double half_track_m = 0.24;            ///< L: half the distance between the wheels [m]
  double wheel_radius_right_m = 0.0095;  ///< R_R [m]
  double wheel_radius_left_m = 0.0095;   ///< R_L [m]

  /// The scenario table these fields are read from.
  static constexpr std::string_view kTable = "drive";
  /// Each field's key, unit, range and source (core/fields.hpp).
  template <class Visit>
  static constexpr void fields(Visit visit) noexcept {
    using namespace mobarm::fields;
    visit(positive(
        "half_track_m", "m", "L, half the track", "Table 2 '2b = 0.48 m', model T3",
        [](auto& p) -> auto& { return p.half_track_m; }));
    visit(positive(
        "wheel_radius_right_m", "m", "R_R", "Table 2", [](auto& p) -> auto& { return p.wheel_radius_right_m; }));
    visit(positive(
        "wheel_radius_left_m", "m", "R_L", "Table 2", [](auto& p) -> auto& { return p.wheel_radius_left_m; }));
  }
  /// The first invalid field, named by its key (`drive.half_track_m`), or nothing (all finite and > 0).
  [[nodiscard]] std::optional<Error> validate() const noexcept { return check_declared(*this); }
};

template <typename Scalar>
/// The two wheels' angular speeds.
struct WheelSpeeds {
  Scalar right{};  ///< phi_R [rad/s]
  Scalar left{};   ///< phi_L [rad/s]
};

template <typename Scalar>
/// The chassis twist: forward speed and yaw rate.
struct BodyTwist {
  Scalar v{};      ///< forward speed [m/s]
  Scalar omega{};  ///< yaw rate [rad/s]
};

// The drive's laws, each once for one robot's Scalar or a vector of robots' lanes (core/lanes.hpp).

/// The drive's geometry as one robot's Scalar or a vector of robots' lanes.
template <typename V>
struct DriveGeometry {
  V radius_right{};  ///< R_R [m]
  V radius_left{};   ///< R_L [m]
  V half_track{};    ///< L [m]

  /// Every member, in order (lanes::Columns stores a batch's geometries by them).
  static constexpr auto members() noexcept {
    return std::array{&DriveGeometry::radius_right, &DriveGeometry::radius_left, &DriveGeometry::half_track};
  }
};

/// Eq. 4 (direct kinematics): the body twist of wheel speeds `w` on radii R_R, R_L and half-track L.
template <typename V>
[[nodiscard, gnu::always_inline]] inline BodyTwist<V> body_twist(const WheelSpeeds<V>& w, const V& radius_right,
                                                                 const V& radius_left, const V& half_track) noexcept {
  using Scalar = lanes::ScalarOf<V>;
  const V rim_right = radius_right * w.right, rim_left = radius_left * w.left;
  return {(rim_right + rim_left) / Scalar(2), (rim_right - rim_left) / (Scalar(2) * half_track)};
}

/// Eq. 5 (inverse kinematics), the exact inverse of body_twist().
template <typename V>
[[nodiscard, gnu::always_inline]] inline WheelSpeeds<V> wheel_speeds(const BodyTwist<V>& t, const V& radius_right,
                                                                     const V& radius_left,
                                                                     const V& half_track) noexcept {
  return {(t.v + half_track * t.omega) / radius_right, (t.v - half_track * t.omega) / radius_left};
}

/// Scales both wheel references by one factor so that neither exceeds `max_speed` [rad/s] in
/// magnitude.  The ratio phi_R / phi_L, hence the path curvature w / v, is kept: a single
/// saturated wheel would turn the robot.  Returns the factor in (0, 1] (1 where nothing was
/// over).  Precondition: max_speed > 0 (validated by the owner).
template <typename V>
[[gnu::always_inline]] inline V limit_wheel_speeds_in_place(WheelSpeeds<V>& w, const V& max_speed) noexcept {
  const V peak = lanes::max(lanes::abs(w.right), lanes::abs(w.left));
  const auto over = peak > max_speed;
  if (!lanes::any(over)) [[likely]]
    return lanes::splat<V>(1);
  const V one = lanes::splat<V>(1);
  const V factor = lanes::select<V>(over, max_speed / lanes::select<V>(over, peak, one), one);
  w.right = lanes::select<V>(over, w.right * factor, w.right);
  w.left = lanes::select<V>(over, w.left * factor, w.left);
  return factor;
}

/// The exact arc's increments for (v, w) held over h from heading theta (see the file's header).
template <typename V>
struct ArcIncrement {
  V dx{};      ///< [m]
  V dy{};      ///< [m]
  V dtheta{};  ///< [rad]
};

/// The exact arc for (v, w) held over `h` [s] from heading `theta`; finite and exact for w -> 0
/// (series sinc).
template <typename V>
[[nodiscard, gnu::always_inline]] inline ArcIncrement<V> arc(const V& theta, const BodyTwist<V>& twist,
                                                             lanes::ScalarOf<V> h) noexcept {
  const V half_turn = twist.omega * h / lanes::ScalarOf<V>(2);
  const V chord = twist.v * h * sinc(half_turn);
  V sin_mid, cos_mid;
  lanes::sincos<V>(theta + half_turn, sin_mid, cos_mid);
  return {chord * cos_mid, chord * sin_mid, twist.omega * h};
}

/// Keeps the compensated heading sum + compensation in (-pi, pi] after an increment: 2 pi, as a
/// two-term constant, added or taken where it left (so no error builds up with the number of
/// turns), and the rest wrapped at once where one step turned more than a turn (|omega| beyond
/// 6e4 rad/s at a 0.1 ms tick), so the heading stays in range whatever the twist.
template <typename V>
[[gnu::always_inline]] inline void wrap_compensated_heading(V& sum, V& compensation) noexcept {
  using Scalar = lanes::ScalarOf<V>;
  constexpr Scalar kPi = std::numbers::pi_v<Scalar>;
  constexpr Scalar kTwoPiHigh = static_cast<Scalar>(2 * std::numbers::pi_v<long double>);
  constexpr Scalar kTwoPiLow =
      static_cast<Scalar>(2 * std::numbers::pi_v<long double> - static_cast<long double>(kTwoPiHigh));
  const V theta = sum + compensation;
  // A wrap is rare (once a turn, thousands of steps).
  if (lanes::all(lanes::both(theta > -kPi, theta <= kPi))) [[likely]]
    return;
  const V zero = lanes::splat<V>(0);
  const V turn =
      lanes::select<V>(theta > kPi, lanes::splat<V>(-1), lanes::select<V>(theta <= -kPi, lanes::splat<V>(1), zero));
  lanes::compensated_add(sum, compensation, turn * kTwoPiHigh);
  lanes::compensated_add(sum, compensation, turn * kTwoPiLow);
  const V rest = sum + compensation;
  const auto beyond = lanes::negate(lanes::both(rest > -kPi, rest <= kPi));
  if (lanes::any(beyond)) [[unlikely]] {
    sum = lanes::select<V>(beyond, wrap_angle(rest), sum);
    compensation = lanes::select<V>(beyond, zero, compensation);
  }
}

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
  const auto d = arc<Scalar>(theta, twist, h);
  return {d.dx, d.dy, d.dtheta};
}

/// Exact pose update for (v, w) held over `h` [s].
template <typename Scalar>
[[nodiscard]] Pose<Scalar> propagate(const Pose<Scalar>& q, const BodyTwist<Scalar>& twist, Scalar h) noexcept {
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
    lanes::compensated_add(sum, compensation, One::splat(v));
    sum_[i] = sum[0], compensation_[i] = compensation[0];
  }
  /// Restarts sum `i` at `v` (no rounding error carried).
  void set(std::size_t i, Scalar v) noexcept { sum_[i] = v, compensation_[i] = 0; }
  /// Sum `i` as its running total and the rounding error it has shed.
  [[nodiscard]] std::array<Scalar, 2> parts(std::size_t i) const noexcept { return {sum_[i], compensation_[i]}; }
  /// Sets sum `i` to `sum` + `compensation`.
  void set_parts(std::size_t i, Scalar sum, Scalar compensation) noexcept {
    sum_[i] = sum, compensation_[i] = compensation;
  }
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
  void add(const typename L::Vector& v) noexcept { lanes::compensated_add(sum_, compensation_, v); }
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
    refresh();
    // The test in range is wrap_compensated_heading's own first one, made here on the refreshed
    // heading so that the common step writes nothing back into the sums: a scalar store into them
    // read back as a vector defeats store-to-load forwarding, which cost a fifth of a plant step.
    if (!(pose_.theta > -std::numbers::pi_v<Scalar> && pose_.theta <= std::numbers::pi_v<Scalar>)) [[unlikely]] {
      auto [sum, compensation] = sums_.parts(kTheta);
      wrap_compensated_heading(sum, compensation);
      sums_.set_parts(kTheta, sum, compensation);
      refresh();
    }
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

  void refresh() noexcept {
    const auto v = sums_.values();
    pose_ = Pose<Scalar>{v[0], v[1], v[2], v[3]};
  }

  Sums sums_{};
  Pose<Scalar> pose_{};
};

/// Rz(theta) of eq. 3: chassis-frame vector (point offset or velocity) into world axes.
template <typename Scalar>
[[nodiscard]] Eigen::Matrix<Scalar, 2, 1> rotate_to_world(Scalar theta, const Eigen::Matrix<Scalar, 2, 1>& v) noexcept {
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
  Scalar factor = 1;           ///< the common factor applied, in (0, 1]
};

/// limit_wheel_speeds_in_place() on a copy: the scaled speeds and the factor.
template <typename Scalar>
[[nodiscard]] LimitedWheelSpeeds<Scalar> limit_wheel_speeds(WheelSpeeds<Scalar> w, Scalar max_speed) noexcept {
  const Scalar factor = limit_wheel_speeds_in_place(w, max_speed);
  return {w, factor};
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
    return body_twist(w, radius_right_, radius_left_, half_track_);
  }
  /// Eq. 5 (inverse kinematics), the exact inverse of twist().
  [[nodiscard]] WheelSpeeds<Scalar> wheel_speeds(const BodyTwist<Scalar>& t) const noexcept {
    return kinematics::wheel_speeds(t, radius_right_, radius_left_, half_track_);
  }

  /// L [m].
  [[nodiscard]] Scalar half_track() const noexcept { return half_track_; }
  /// R_R [m].
  [[nodiscard]] Scalar wheel_radius_right() const noexcept { return radius_right_; }
  /// R_L [m].
  [[nodiscard]] Scalar wheel_radius_left() const noexcept { return radius_left_; }
  /// The geometry as the laws take it.
  [[nodiscard]] DriveGeometry<Scalar> geometry() const noexcept { return {radius_right_, radius_left_, half_track_}; }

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
