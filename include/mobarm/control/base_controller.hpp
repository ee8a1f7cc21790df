// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Base position control through a list of waypoints (docs/model.md Q1).
//
// Move-to-point (Corke), toward the current waypoint (default):
//     rho = |goal - p|,  alpha = wrap(atan2(dy, dx) - theta)
//     v = min(k_rho rho, v_max) max(cos alpha, 0),   w = sat(k_alpha alpha, +-w_max)
// Polar pose controller (Astolfi; Siegwart & Nourbakhsh 3.6), with a goal heading theta_g:
//     beta = wrap(theta_g - atan2(dy, dx)),  v = sat(k_rho rho, v_max),  w = sat(k_alpha alpha + k_beta beta, +-w_max)
//     locally exponentially stable for k_rho > 0, k_beta < 0, k_alpha > k_rho.
// Goal headings for the polar law: the direction of the next segment, and `final_heading_rad` at
// the last waypoint.
//
// Waypoint 0 is the start; the controller steers to waypoints 1, 2, ... in order, accepting an
// intermediate one at rho < accept_radius_m and the last at rho < final_accept_radius_m.  Wheel
// speed limiting (curvature kept) happens after this block, in wheel space.
// Units: [m], [rad], [m/s], [rad/s], gains [1/s].

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <type_traits>

#include "mobarm/core/error.hpp"
#include "mobarm/core/fields.hpp"
#include "mobarm/core/lanes.hpp"
#include "mobarm/core/static_vector.hpp"
#include "mobarm/kinematics/angles.hpp"
#include "mobarm/kinematics/diff_drive.hpp"

namespace mobarm::control {

/// The most waypoints a scenario holds.
inline constexpr std::size_t kMaxWaypoints = 32;

/// The base's steering law: move-to-point (Corke) or polar pose (Astolfi); see the file's header.
enum class BaseControlLaw : std::uint8_t { kMoveToPoint, kPolarPose };
/// The BaseControlLaw values' names, in order (the scenario's `base.law`).
inline constexpr std::array<std::string_view, 2> kBaseControlLawNames{"move_to_point", "polar_pose"};

/// A point the base steers to.
struct Waypoint {
  double x = 0.0;  ///< [m], world frame
  double y = 0.0;  ///< [m]
};
/// The waypoints of a scenario (at most kMaxWaypoints).
using WaypointList = StaticVector<Waypoint, kMaxWaypoints>;

/// The base controller's law, gains, limits and acceptance radii (the scenario's `base` table).
struct BaseControllerParameters {
  /// which law steers the base (move-to-point or polar pose)
  BaseControlLaw law = BaseControlLaw::kMoveToPoint;
  double k_rho = 0.5;                                                   ///< move-to-point distance gain [1/s]
  double k_alpha = 2.0;                                                 ///< move-to-point heading gain [1/s]
  double polar_k_rho = 3.0;                                             ///< polar law [1/s]
  double polar_k_alpha = 8.0;                                           ///< polar law [1/s]
  double polar_k_beta = -1.5;                                           ///< polar law [1/s]
  double final_heading_rad = std::numeric_limits<double>::quiet_NaN();  ///< polar only; NaN: last segment's
  double v_max = 0.2;                                                   ///< [m/s]
  double omega_max = 1.0;                                               ///< [rad/s]
  double accept_radius_m = 0.05;        ///< an intermediate waypoint is accepted inside this distance [m]
  double final_accept_radius_m = 0.01;  ///< the last waypoint is accepted inside this distance [m]

  /// The scenario table these fields are read from.
  static constexpr std::string_view kTable = "base";
  /// Each field's key, unit, range and source (core/fields.hpp).
  template <class Visit>
  static constexpr void fields(Visit visit) noexcept {
    using namespace mobarm::fields;
    visit(choice(
        "law", "move_to_point (Corke) or polar_pose (Astolfi)", "model Q1", kBaseControlLawNames,
        [](auto& p) -> auto& { return p.law; }));
    visit(positive(
        "k_rho", "1/s", "move-to-point distance gain", "model Q1", [](auto& p) -> auto& { return p.k_rho; }));
    visit(positive(
        "k_alpha", "1/s", "move-to-point heading gain", "model Q1", [](auto& p) -> auto& { return p.k_alpha; }));
    visit(positive(
        "polar_k_rho", "1/s", "polar law k_rho", "model Q1", [](auto& p) -> auto& { return p.polar_k_rho; }));
    visit(any(
        "polar_k_alpha", "1/s", "polar law k_alpha (> k_rho)", "model Q1",
        [](auto& p) -> auto& { return p.polar_k_alpha; }));
    visit(any(
        "polar_k_beta", "1/s", "polar law k_beta (< 0)", "model Q1", [](auto& p) -> auto& { return p.polar_k_beta; }));
    visit(optional_real(
        "final_heading_rad", "rad", "polar law goal heading; none: the last segment's", "model Q1", -kInf, false,
        [](auto& p) -> auto& { return p.final_heading_rad; }));
    visit(positive(
        "v_max", "m/s", "speed limit", "model Q1 (0.2); paper preset 0.4 for 95 s (s13)",
        [](auto& p) -> auto& { return p.v_max; }));
    visit(positive(
        "omega_max", "rad/s", "yaw-rate limit", "model Q1", [](auto& p) -> auto& { return p.omega_max; }));
    visit(positive(
        "accept_radius_m", "m", "intermediate waypoint accept radius", "model Q1",
        [](auto& p) -> auto& { return p.accept_radius_m; }));
    visit(positive(
        "final_accept_radius_m", "m", "final waypoint accept radius", "model Q1",
        [](auto& p) -> auto& { return p.final_accept_radius_m; }));
  }
  /// What ranges cannot say: the polar law's stability conditions (k_beta < 0 < k_rho < k_alpha).
  [[nodiscard]] std::optional<Error> check_relations() const noexcept {
    if (law != BaseControlLaw::kPolarPose) return std::nullopt;
    if (!(polar_k_beta < 0.0)) return Error{ErrorCode::kNotLess, "polar_k_beta", polar_k_beta, 0.0};
    if (!(polar_k_alpha > polar_k_rho)) return Error{ErrorCode::kNotLess, "polar_k_rho", polar_k_rho, polar_k_alpha};
    return std::nullopt;
  }
  /// The first invalid field, named by its key (`base.k_rho`, ...), or nothing.
  [[nodiscard]] std::optional<Error> validate() const noexcept { return check_declared(*this); }
};

/// Validates a waypoint list: at least a start and one goal, all finite.
[[nodiscard]] inline std::optional<Error> validate_waypoints(const WaypointList& w) noexcept {
  if (w.overflowed())
    return Error{ErrorCode::kExceedsCapacity, "waypoints", static_cast<double>(kMaxWaypoints + 1),
                 static_cast<double>(kMaxWaypoints)};
  if (w.size() < 2) return Error{ErrorCode::kTooFewPoints, "waypoints", static_cast<double>(w.size()), 2.0};
  static constexpr const char* kNames[] = {"waypoints[].x", "waypoints[].y"};
  Checks checks;
  for (const auto& p : w) checks.finite(kNames[0], p.x).finite(kNames[1], p.y);
  return checks.result();
}

/// The base law's gains and limits as one robot's Scalar or a vector of robots' lanes
/// (core/lanes.hpp): what base_twist() reads.
template <typename V>
struct BaseLaw {
  V polar{};          ///< 1 where the robot runs the polar law, else 0 (a value, so a batch holds it in lanes)
  V k_rho{};          ///< move-to-point distance gain [1/s]
  V k_alpha{};        ///< move-to-point heading gain [1/s]
  V polar_k_rho{};    ///< polar law [1/s]
  V polar_k_alpha{};  ///< polar law [1/s]
  V polar_k_beta{};   ///< polar law [1/s]
  V v_max{};          ///< [m/s]
  V omega_max{};      ///< [rad/s]

  /// Every member, in order (lanes::Columns stores a batch's laws by them).
  static constexpr auto members() noexcept {
    return std::array{&BaseLaw::polar,         &BaseLaw::k_rho,        &BaseLaw::k_alpha, &BaseLaw::polar_k_rho,
                      &BaseLaw::polar_k_alpha, &BaseLaw::polar_k_beta, &BaseLaw::v_max,   &BaseLaw::omega_max};
  }
  /// The law of (validated) parameters `p`.
  static BaseLaw of(const BaseControllerParameters& p) noexcept requires std::is_floating_point_v<V> {
    return {p.law == BaseControlLaw::kPolarPose ? V(1) : V(0),
            V(p.k_rho),
            V(p.k_alpha),
            V(p.polar_k_rho),
            V(p.polar_k_alpha),
            V(p.polar_k_beta),
            V(p.v_max),
            V(p.omega_max)};
  }
};

/// The base law (see the file's header) toward a goal at (dx, dy) from the robot, its heading
/// theta in (-pi, pi], and the polar law's goal heading: the body twist.  One robot's Scalar or a
/// vector of robots, each with its own law and gains (a vector that mixes the two laws evaluates
/// both).  min, max and clamp are std::'s orders, so one robot's twist is exactly what the
/// hand-written law gave.
template <typename V>
[[nodiscard, gnu::always_inline]] inline kinematics::BodyTwist<V> base_twist(const BaseLaw<V>& g, const V& dx,
                                                                             const V& dy, const V& theta,
                                                                             const V& goal_heading) noexcept {
  using Twist = kinematics::BodyTwist<V>;
  const V rho = lanes::sqrt(dx * dx + dy * dy);  // metres: no overflow for hypot to guard against
  const V bearing = lanes::atan2(dy, dx);
  const V alpha = kinematics::wrap_angle<V>(bearing - theta);
  const auto move_to_point = [&]() MOBARM_INLINE_LAMBDA -> Twist {
    return {lanes::min<V>(g.k_rho * rho, g.v_max) * lanes::max<V>(lanes::cos(alpha), lanes::splat<V>(0)),
            lanes::clamp<V>(g.k_alpha * alpha, -g.omega_max, g.omega_max)};
  };
  const auto polar_pose = [&]() MOBARM_INLINE_LAMBDA -> Twist {
    const V beta = kinematics::wrap_angle<V>(goal_heading - bearing);
    return {lanes::min<V>(g.polar_k_rho * rho, g.v_max),
            lanes::clamp<V>(g.polar_k_alpha * alpha + g.polar_k_beta * beta, -g.omega_max, g.omega_max)};
  };
  const auto polar = g.polar != lanes::ScalarOf<V>(0);
  if (!lanes::any(polar)) return move_to_point();
  if (lanes::all(polar)) return polar_pose();
  const Twist point = move_to_point(), pose = polar_pose();
  return {lanes::select<V>(polar, pose.v, point.v), lanes::select<V>(polar, pose.omega, point.omega)};
}

template <typename ScalarT>
/// Steers the base through a list of waypoints (move-to-point or polar pose law, see the file's header): the
/// body twist for the current pose.
class BaseController {
 public:
  /// Arithmetic type of the state and outputs (double on a host, float on a Cortex-M4F).
  using Scalar = ScalarT;
  /// The base pose (x, y, heading) in the world frame.
  using Pose = kinematics::Pose<Scalar>;
  /// The body twist (v [m/s], omega [rad/s]) the law commands.
  using Twist = kinematics::BodyTwist<Scalar>;

  /// Validates `p` and the waypoints (at least two, all finite) and builds the controller; the first error
  /// otherwise.
  [[nodiscard]] static Expected<BaseController> create(const BaseControllerParameters& p,
                                                       const WaypointList& waypoints) noexcept {
    Checks checks;
    checks.merge(p.validate()).merge(validate_waypoints(waypoints));
    if (checks.failed()) return *checks.result();
    return BaseController(p, waypoints);
  }

  /// Accepts waypoints reached from `q` and returns the twist toward the current one.  At the last
  /// waypoint, arrived() tells whether the pose is inside the final radius.
  Twist command(const Pose& q) noexcept {
    advance(q);
    return twist_toward(q);
  }

  /// The waypoint logic alone: moves past every waypoint `q` is inside, updates arrived().
  void advance(const Pose& q) noexcept {
    while (index_ + 1 < count_ && distance_to(index_, q) < accept_) ++index_;
    arrived_ = (index_ + 1 == count_) && distance_to(index_, q) < accept_final_;
  }

  /// The control law toward the current waypoint, without touching the sequencing: a pure function
  /// of the pose, also usable inside a continuous-time right-hand side.
  [[nodiscard]] Twist twist_toward(const Pose& q) const noexcept {
    return base_twist<Scalar>(law_, goals_x_[index_] - q.x, goals_y_[index_] - q.y, q.theta, goal_heading_[index_]);
  }

  /// Distance [m] from `q` to waypoint `i`.
  [[nodiscard]] Scalar distance_to(std::size_t i, const Pose& q) const noexcept {
    const Scalar dx = goals_x_[i] - q.x, dy = goals_y_[i] - q.y;
    return std::sqrt(dx * dx + dy * dy);
  }

  /// Distance [m] from `q` to the last waypoint.
  [[nodiscard]] Scalar distance_to_final(const Pose& q) const noexcept { return distance_to(count_ - 1, q); }
  /// True once the last waypoint has been accepted.
  [[nodiscard]] bool arrived() const noexcept { return arrived_; }
  /// Index of the waypoint being steered to (1 .. count - 1).
  [[nodiscard]] std::size_t waypoint_index() const noexcept { return index_; }
  /// The last waypoint's acceptance radius [m].
  [[nodiscard]] Scalar final_accept_radius() const noexcept { return accept_final_; }
  /// The radius inside which advance() acts on the current waypoint [m]: it moves on from an
  /// intermediate one, or accepts the last.
  [[nodiscard]] Scalar advance_radius() const noexcept { return index_ + 1 < count_ ? accept_ : accept_final_; }
  /// Waypoint `i` (x, y) [m].
  [[nodiscard]] std::array<Scalar, 2> waypoint(std::size_t i) const noexcept { return {goals_x_[i], goals_y_[i]}; }
  /// The polar law's goal heading at waypoint `i` [rad].
  [[nodiscard]] Scalar goal_heading(std::size_t i) const noexcept { return goal_heading_[i]; }
  /// The law's gains and limits.
  [[nodiscard]] const BaseLaw<Scalar>& law() const noexcept { return law_; }

 private:
  BaseController(const BaseControllerParameters& p, const WaypointList& w) noexcept
      : law_(BaseLaw<Scalar>::of(p)),
        accept_(Scalar(p.accept_radius_m)),
        accept_final_(Scalar(p.final_accept_radius_m)),
        count_(w.size()) {
    for (std::size_t i = 0; i < count_; ++i) {
      goals_x_[i] = Scalar(w[i].x);
      goals_y_[i] = Scalar(w[i].y);
    }
    for (std::size_t i = 1; i < count_; ++i) {
      const bool last = i + 1 == count_;
      const std::size_t from = last ? i - 1 : i, to = last ? i : i + 1;
      goal_heading_[i] = Scalar(std::atan2(w[to].y - w[from].y, w[to].x - w[from].x));
    }
    if (!std::isnan(p.final_heading_rad)) goal_heading_[count_ - 1] = Scalar(p.final_heading_rad);
  }

  BaseLaw<Scalar> law_;
  Scalar accept_, accept_final_;
  std::size_t count_;
  std::size_t index_ = 1;
  bool arrived_ = false;
  std::array<Scalar, kMaxWaypoints> goals_x_{};
  std::array<Scalar, kMaxWaypoints> goals_y_{};
  std::array<Scalar, kMaxWaypoints> goal_heading_{};
};

}  // namespace mobarm::control
