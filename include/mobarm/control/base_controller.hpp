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
#include <limits>
#include <cstdint>
#include <numbers>

#include "mobarm/core/error.hpp"
#include "mobarm/core/lanes.hpp"
#include "mobarm/core/static_vector.hpp"
#include "mobarm/kinematics/angles.hpp"
#include "mobarm/kinematics/diff_drive.hpp"

namespace mobarm::control {

/// The most waypoints a scenario holds.
inline constexpr std::size_t kMaxWaypoints = 32;

/// The base's steering law: move-to-point (Corke) or polar pose (Astolfi); see the file's header.
enum class BaseControlLaw : std::uint8_t { kMoveToPoint, kPolarPose };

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
  double k_rho = 0.5;       ///< move-to-point distance gain [1/s]
  double k_alpha = 2.0;     ///< move-to-point heading gain [1/s]
  double polar_k_rho = 3.0;     ///< polar law [1/s]
  double polar_k_alpha = 8.0;   ///< polar law [1/s]
  double polar_k_beta = -1.5;   ///< polar law [1/s]
  double final_heading_rad = std::numeric_limits<double>::quiet_NaN();  ///< polar only; NaN: last segment's
  double v_max = 0.2;       ///< [m/s]
  double omega_max = 1.0;   ///< [rad/s]
  double accept_radius_m = 0.05;  ///< an intermediate waypoint is accepted inside this distance [m]
  double final_accept_radius_m = 0.01;  ///< the last waypoint is accepted inside this distance [m]

  /// The first invalid field, named as its scenario key (`base.k_rho`, ...), or nothing.
  [[nodiscard]] std::optional<Error> validate() const noexcept {
    Checks checks;
    checks.positive("base.k_rho", k_rho).positive("base.k_alpha", k_alpha)
        .positive("base.v_max", v_max).positive("base.omega_max", omega_max)
        .positive("base.accept_radius_m", accept_radius_m)
        .positive("base.final_accept_radius_m", final_accept_radius_m);
    if (law == BaseControlLaw::kPolarPose) {
      checks.positive("base.polar_k_rho", polar_k_rho);
      checks.finite("base.polar_k_beta", polar_k_beta);
      if (!checks.failed() && !(polar_k_beta < 0.0))
        checks.fail(Error{ErrorCode::kNotLess, "base.polar_k_beta", polar_k_beta, 0.0});
      checks.finite("base.polar_k_alpha", polar_k_alpha);
      if (!checks.failed() && !(polar_k_alpha > polar_k_rho))
        checks.fail(Error{ErrorCode::kNotLess, "base.polar_k_rho", polar_k_rho, polar_k_alpha});
      if (!std::isnan(final_heading_rad)) checks.finite("base.final_heading_rad", final_heading_rad);
    }
    return checks.result();
  }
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
    const Scalar dx = goals_x_[index_] - q.x, dy = goals_y_[index_] - q.y;
    const Scalar rho = std::sqrt(dx * dx + dy * dy);  // metres: no overflow for hypot to guard against
    const Scalar bearing = std::atan2(dy, dx);
    const Scalar alpha = kinematics::wrap_angle(bearing - q.theta);
    if (law_ == BaseControlLaw::kMoveToPoint) {
      const Scalar v = std::min(k_rho_ * rho, v_max_) * std::max(std::cos(alpha), Scalar(0));
      return {v, std::clamp(k_alpha_ * alpha, -omega_max_, omega_max_)};
    }
    const Scalar beta = kinematics::wrap_angle(goal_heading_[index_] - bearing);
    return {std::min(polar_k_rho_ * rho, v_max_),
            std::clamp(polar_k_alpha_ * alpha + polar_k_beta_ * beta, -omega_max_, omega_max_)};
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
  /// Waypoint `i` (x, y) [m].
  [[nodiscard]] std::array<Scalar, 2> waypoint(std::size_t i) const noexcept { return {goals_x_[i], goals_y_[i]}; }
  /// The polar law's goal heading at waypoint `i` [rad].
  [[nodiscard]] Scalar goal_heading(std::size_t i) const noexcept { return goal_heading_[i]; }

 private:
  BaseController(const BaseControllerParameters& p, const WaypointList& w) noexcept
      : law_(p.law), k_rho_(Scalar(p.k_rho)), k_alpha_(Scalar(p.k_alpha)),
        polar_k_rho_(Scalar(p.polar_k_rho)), polar_k_alpha_(Scalar(p.polar_k_alpha)),
        polar_k_beta_(Scalar(p.polar_k_beta)), v_max_(Scalar(p.v_max)), omega_max_(Scalar(p.omega_max)),
        accept_(Scalar(p.accept_radius_m)), accept_final_(Scalar(p.final_accept_radius_m)), count_(w.size()) {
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

  BaseControlLaw law_;
  Scalar k_rho_, k_alpha_, polar_k_rho_, polar_k_alpha_, polar_k_beta_, v_max_, omega_max_;
  Scalar accept_, accept_final_;
  std::size_t count_;
  std::size_t index_ = 1;
  bool arrived_ = false;
  std::array<Scalar, kMaxWaypoints> goals_x_{};
  std::array<Scalar, kMaxWaypoints> goals_y_{};
  std::array<Scalar, kMaxWaypoints> goal_heading_{};
};

/// The gains of N robots' base laws, one lane each, as BaseController holds them: what
/// twist_toward_lanes() reads.
template <typename Scalar, int N>
struct BaseLawLanes {
  alignas(64) std::array<Scalar, N> polar{};  ///< 1 where the robot runs the polar law, else 0
  alignas(64) std::array<Scalar, N> k_rho{};          ///< move-to-point distance gain [1/s]
  alignas(64) std::array<Scalar, N> k_alpha{};        ///< move-to-point heading gain [1/s]
  alignas(64) std::array<Scalar, N> polar_k_rho{};    ///< polar law [1/s]
  alignas(64) std::array<Scalar, N> polar_k_alpha{};  ///< polar law [1/s]
  alignas(64) std::array<Scalar, N> polar_k_beta{};   ///< polar law [1/s]
  alignas(64) std::array<Scalar, N> v_max{};          ///< [m/s]
  alignas(64) std::array<Scalar, N> omega_max{};      ///< [rad/s]

  /// Robot i's gains from its (validated) parameters.
  void set(int i, const BaseControllerParameters& p) noexcept {
    polar[i] = p.law == BaseControlLaw::kPolarPose ? Scalar(1) : Scalar(0);
    k_rho[i] = Scalar(p.k_rho), k_alpha[i] = Scalar(p.k_alpha);
    polar_k_rho[i] = Scalar(p.polar_k_rho), polar_k_alpha[i] = Scalar(p.polar_k_alpha);
    polar_k_beta[i] = Scalar(p.polar_k_beta);
    v_max[i] = Scalar(p.v_max), omega_max[i] = Scalar(p.omega_max);
  }
};

/// BaseController::twist_toward for robots i .. i + W - 1 in lanes (core/lanes.hpp), each with its
/// own law and gains: (dx, dy) from the robot to its goal, its heading theta in (-pi, pi], the
/// goal heading of the polar law.  The branches are selects with std::min, max and clamp's
/// orders; the bearing is the lanes' atan2 and cos(alpha) their cosine, so the twist equals
/// twist_toward's to a few ulp (tests/control/test_base_controller.cpp).
template <int W, typename Scalar, int N>
[[gnu::always_inline]] inline void twist_toward_lanes(const BaseLawLanes<Scalar, N>& g, int i,
                                                      const typename lanes::Lanes<Scalar, W>::Vector& dx,
                                                      const typename lanes::Lanes<Scalar, W>::Vector& dy,
                                                      const typename lanes::Lanes<Scalar, W>::Vector& theta,
                                                      const typename lanes::Lanes<Scalar, W>::Vector& goal_heading,
                                                      typename lanes::Lanes<Scalar, W>::Vector& v,
                                                      typename lanes::Lanes<Scalar, W>::Vector& omega) noexcept {
  using L = lanes::Lanes<Scalar, W>;
  using V = typename L::Vector;
  constexpr Scalar kPi = std::numbers::pi_v<Scalar>, kTwoPi = 2 * std::numbers::pi_v<Scalar>;
  // wrap_angle: one turn added or taken is its remainder exactly for |a| <= 3 pi (a difference of
  // two angles in [-pi, pi]; the subtraction is exact there by Sterbenz's lemma).  A goal heading
  // given in several turns (base.final_heading_rad = 7) reaches beyond: those lanes take
  // wrap_angle itself, so the lanes never differ from twist_toward.
  const auto wrap = [&](const V& a) {
    V out = L::select(a > kPi, a - kTwoPi, L::select(a <= -kPi, a + kTwoPi, a));
    if (!L::all(L::both(a <= 3 * kPi, a >= -3 * kPi))) [[unlikely]]
      for (int k = 0; k < W; ++k) out[k] = kinematics::wrap_angle(a[k]);
    return out;
  };
  const auto min = [](const V& a, const V& b) { return L::select(b < a, b, a); };
  const auto clamp = [](const V& x, const V& lo, const V& hi) {
    return L::select(x < lo, lo, L::select(hi < x, hi, x));
  };
  const V rho = L::sqrt(dx * dx + dy * dy);
  const V bearing = L::atan2(dy, dx);
  const V alpha = wrap(bearing - theta);
  const V v_max = L::load(g.v_max.data() + i), omega_max = L::load(g.omega_max.data() + i);
  V sin_alpha, cos_alpha;
  L::sincos(alpha, sin_alpha, cos_alpha);
  const V v_point = min(L::load(g.k_rho.data() + i) * rho, v_max) * L::max(cos_alpha, L::splat(0));
  const V omega_point = clamp(L::load(g.k_alpha.data() + i) * alpha, -omega_max, omega_max);
  const V beta = wrap(goal_heading - bearing);
  const V v_polar = min(L::load(g.polar_k_rho.data() + i) * rho, v_max);
  const V omega_polar = clamp(L::load(g.polar_k_alpha.data() + i) * alpha + L::load(g.polar_k_beta.data() + i) * beta,
                              -omega_max, omega_max);
  const auto polar = L::load(g.polar.data() + i) != Scalar(0);
  v = L::select(polar, v_polar, v_point);
  omega = L::select(polar, omega_polar, omega_point);
}

}  // namespace mobarm::control
