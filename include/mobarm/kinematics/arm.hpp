// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Closed-form kinematics of the MeArm-type arm, docs/model.md sections 2, 5 and 8 (eq. 7-12 with the
// corrections T5-T14, plus the forward four-bar 12F the paper lacks).
//
// Frames: arm frame {X_a forward, Y_a left, Z_a up}; joint-1 axis l0 in front of its origin; the
// shoulder axis l1 in front of the joint-1 axis and h1 above the origin.  Directions in the plane:
//     u(theta1) = (sin theta1, -cos theta1, 0),   n(theta1) = (-cos theta1, -sin theta1, 0)
//
// Angles [rad]: theta1 base servo, theta2 shoulder servo (link 2 from the backward horizontal),
// theta3 elbow servo (crank l3I from the upward vertical, positive backward), theta3_0 elbow joint
// (exterior angle from link 2's prolongation to link 3).
//
//   (7)   r = -l2 cos theta2 - l3 cos(theta2 + theta3_0)              (from the shoulder axis)
//   (8)   z = h1 + l2 sin theta2 + l3 sin(theta2 + theta3_0)
//   (9)   p_xy = (l0, 0) + (r + l1 + l5) u + d5 n
//   (10)  rho = |p_xy - (l0, 0)|,  theta1 = atan2(p_x - l0, -p_y) + asin(d5 / rho)
//   (11)  r = sqrt(rho^2 - d5^2) - l1 - l5,  z_e = z - h1,  s = |(r, z_e)|,  alpha = atan2(z_e, r)
//         gamma = acos((l2^2 + l3^2 - s^2)/(2 l2 l3)),  beta = acos((s^2 + l2^2 - l3^2)/(2 s l2))
//         theta3_0 = pi - gamma,  theta2 = pi - alpha - beta                 (elbow up)
//   (12)  e = sqrt(l3O^2 + l2^2 - 2 l3O l2 cos theta3_0),  rho' = atan2(l3O sin theta3_0, l2 - l3O cos theta3_0)
//         phi = acos((e^2 + l3I^2 - l4^2)/(2 e l3I)),  theta3 = rho' + phi + pi/2 - theta2   (+phi)
//   (12F) Omega = theta2 + theta3 - pi/2,  f = sqrt(l2^2 + l3I^2 - 2 l2 l3I cos Omega)
//         theta3_0 = acos((l2^2 + f^2 - l3I^2)/(2 l2 f)) + acos((l3O^2 + f^2 - l4^2)/(2 l3O f))
//         for 0 < Omega < pi; evaluated geometrically so that it also holds for Omega > pi.
//
// Lengths are in [m].  inverse() checks, in this order: asin domain (rho >= d5), the tool in front
// of the yaw axis (r + l1 + l5 > 0), the triangle (0 < s, |l2 - l3| <= s <= l2 + l3), four-bar
// closure (|l4 - l3I| <= e <= l4 + l3I, reported as the equivalent range of s), the servo ranges.
// It returns the angles or an Error naming the limit, the quantity and its bounds: never a NaN,
// never a clamped angle.  The only clamping is of acos/asin arguments that a passed limit check
// guarantees to lie in [-1, 1] up to rounding.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <optional>
#include <string_view>
#include <tuple>

#include "mobarm/core/error.hpp"
#include "mobarm/core/fields.hpp"
#include "mobarm/core/lanes.hpp"
#include "mobarm/kinematics/angles.hpp"
#include "mobarm/kinematics/diff_drive.hpp"

namespace mobarm::kinematics {

/// The servos the arm kinematics involve (theta1, theta2, theta3; the gripper is not kinematic).
inline constexpr int kArmServos = 3;

/// The arm's lengths, servo limits and home pose (the scenario's `arm` table; the named sets of docs/model.md
/// section 8).
struct ArmParameters {
  double l0 = 0.005;                                        ///< arm-frame origin to the joint-1 axis, along X_a [m]
  double l1 = 0.0151;                                       ///< joint-1 axis to the shoulder axis [m]
  double l2 = 0.080;                                        ///< shoulder to elbow (link 2) [m]
  double l3 = 0.080;                                        ///< elbow to wrist (link 3) [m]
  double l3_inner = 0.0239;                                 ///< crank l3I of the elbow servo, at the shoulder [m]
  double l3_outer = 0.035;                                  ///< rear lever l3O of link 3, behind the elbow [m]
  double l4 = 0.080;                                        ///< rod from the crank tip to the rear lever [m]
  double d5 = 0.0107;                                       ///< lateral tool offset along n [m]
  double h1 = 0.0;                                          ///< shoulder axis height above the arm-frame origin [m]
  double l5 = 0.0;                                          ///< wrist to tool point along u [m]
  std::array<double, kArmServos> servo_min{0.0, 0.0, 0.0};  ///< theta1..3 lower limits [rad]
  std::array<double, kArmServos> servo_max{std::numbers::pi, std::numbers::pi, std::numbers::pi};  ///< [rad]
  /// Home pose as joint angles (theta1, theta2, theta3_0) [rad] (docs/model.md Q6: 90 deg each).
  std::array<double, 3> home{std::numbers::pi / 2, std::numbers::pi / 2, std::numbers::pi / 2};

  /// The scenario table these fields are read from.
  static constexpr std::string_view kTable = "arm";
  /// Each field's key, unit, range and source (core/fields.hpp).
  template <class Visit>
  static constexpr void fields(Visit visit) noexcept {
    using namespace mobarm::fields;
    visit(non_negative(
        "l0", "m", "arm origin to joint-1 axis", "Table 2", [](auto& p) -> auto& { return p.l0; }));
    visit(positive(
        "l1", "m", "joint-1 axis to shoulder", "Table 2", [](auto& p) -> auto& { return p.l1; }));
    visit(positive(
        "l2", "m", "link 2", "Table 2", [](auto& p) -> auto& { return p.l2; }));
    visit(positive(
        "l3", "m", "link 3", "Table 2", [](auto& p) -> auto& { return p.l3; }));
    visit(positive(
        "l3_inner", "m", "crank l3I", "Table 2", [](auto& p) -> auto& { return p.l3_inner; }));
    visit(positive(
        "l3_outer", "m", "rear lever l3O", "Table 2", [](auto& p) -> auto& { return p.l3_outer; }));
    visit(positive(
        "l4", "m", "rod l4", "Table 2", [](auto& p) -> auto& { return p.l4; }));
    visit(non_negative(
        "d5", "m", "lateral tool offset", "Table 2", [](auto& p) -> auto& { return p.d5; }));
    visit(any(
        "h1", "m", "shoulder height", "model s8 default 0, T11", [](auto& p) -> auto& { return p.h1; }));
    visit(non_negative(
        "l5", "m", "wrist to tool", "model s8 default 0, T11", [](auto& p) -> auto& { return p.l5; }));
    visit(triple(
        "servo_min", "rad", "servo lower limits theta1..3", "assumed 0", [](auto& p) -> auto& { return p.servo_min; }));
    visit(triple(
        "servo_max", "rad", "servo upper limits theta1..3", "assumed pi",
        [](auto& p) -> auto& { return p.servo_max; }));
    visit(triple(
        "home", "rad", "home (theta1, theta2, theta3_0)", "model Q6: 90 deg each",
        [](auto& p) -> auto& { return p.home; }));
  }
  /// What ranges cannot say: limits ordered, a four-bar that can close, a home pose it can hold.
  [[nodiscard]] std::optional<Error> check_relations() const noexcept;
  /// The first invalid field, named by its key (`arm.l2`, ...), or nothing.
  [[nodiscard]] std::optional<Error> validate() const noexcept { return check_declared(*this); }

  /// The lengths the forward kinematics reads (the servo limits and the home pose do not enter
  /// it): two arms whose geometry() are equal place the tool at the same point for the same angles.
  [[nodiscard]] auto geometry() const noexcept {
    return std::tuple{l0, l1, l2, l3, l3_inner, l3_outer, l4, d5, h1, l5};
  }
  /// Every field equal.
  friend bool operator==(const ArmParameters&, const ArmParameters&) = default;
};

template <typename Scalar>
/// The arm's angles: the three servos and the elbow joint the four-bar gives.
struct ArmAngles {
  Scalar theta1 = 0;    ///< base servo [rad]
  Scalar theta2 = 0;    ///< shoulder servo [rad]
  Scalar theta3 = 0;    ///< elbow servo [rad]
  Scalar theta3_0 = 0;  ///< elbow joint (not a servo) [rad]
};

namespace detail {
template <typename Scalar>
[[nodiscard]] Scalar acos_clamped(Scalar c) noexcept {
  return std::acos(std::clamp(c, Scalar(-1), Scalar(1)));
}
/// Law of cosines: the side opposite the angle between sides a and b.
template <typename Scalar>
[[nodiscard]] Scalar opposite_side(Scalar a, Scalar b, Scalar angle) noexcept {
  return std::sqrt(std::max(Scalar(0), a * a + b * b - 2 * a * b * std::cos(angle)));
}
}  // namespace detail

template <typename ScalarT>
/// Closed-form forward and inverse kinematics of the MeArm-type arm with its four-bar elbow (eq. 7-12, 12F;
/// frames and angles in the file's header).
class ArmKinematics {
 public:
  /// Arithmetic type.
  using Scalar = ScalarT;
  /// A point or direction in the arm frame [m].
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  /// The arm's angles.
  using Angles = ArmAngles<Scalar>;

  /// Validates `p` and builds the kinematics; the first error otherwise.
  [[nodiscard]] static Expected<ArmKinematics> create(const ArmParameters& p) noexcept {
    if (auto e = p.validate()) return *e;
    return ArmKinematics(p, Unchecked{});
  }
#if MOBARM_HAS_EXCEPTIONS
  /// Host builds: as create(), throwing ParameterError (UnreachableError for an arm target) instead of
  /// returning the error.
  explicit ArmKinematics(const ArmParameters& p = {}) : ArmKinematics(value_or_throw(create(p))) {}
#endif

  /// (9)'s directions u(theta1) and n(theta1), horizontal.
  [[nodiscard]] static Vector3 arm_direction(Scalar theta1) noexcept {
    return {std::sin(theta1), -std::cos(theta1), 0};
  }
  /// (9)'s n(theta1): the horizontal direction of the tool offset d5.
  [[nodiscard]] static Vector3 offset_direction(Scalar theta1) noexcept {
    return {-std::cos(theta1), -std::sin(theta1), 0};
  }

  /// (7)-(9): tool point p_T [m] in the arm frame from the joint angles.
  [[nodiscard]] Vector3 forward_joint(Scalar theta1, Scalar theta2, Scalar theta3_0) const noexcept {
    const auto p = tool_point<Scalar>(theta1, theta2, theta3_0);
    return {p.x, p.y, p.z};
  }

  /// (12F): elbow joint angle theta3_0 from the servo angles.
  ///
  /// docs/model.md's closed form holds for the convex quadrilateral S-E-B-C (0 < Omega < pi).  Near the
  /// lower elbow limit the assembly the IK picks (+phi) has Omega > pi, so the same relation is
  /// evaluated geometrically: B is the intersection of the circles |B - E| = l3O and |B - C| = l4
  /// that puts C on the far side of line S-B from E with rho, phi > 0 (the +phi branch), and theta3_0 is the angle
  /// from link 2 to link 3 (E - B).  In the convex case this is exactly (12F).
  /// Fails (kFourBarAssembly on "theta3": value f = |E - C|, bounds |l4 - l3O|, l4 + l3O) where the
  /// four-bar cannot be assembled in that branch.
  [[nodiscard]] Expected<Scalar> elbow_from_servo(Scalar theta2, Scalar theta3) const noexcept {
    const auto elbow = elbow_angle<Scalar>(theta2, theta3);
    if (!elbow.ok)
      return Error{ErrorCode::kFourBarAssembly, "theta3", static_cast<double>(elbow.f),
                   static_cast<double>(std::abs(l4_ - l3_outer_)), static_cast<double>(l4_ + l3_outer_)};
    return elbow.theta3_0;
  }

  /// elbow_angle()'s result: theta3_0 where `ok`, and f = |E - C| (the value an error reports).
  template <typename V>
  struct Elbow {
    V theta3_0{};           ///< [rad], meaningless where !ok
    lanes::MaskOf<V> ok{};  ///< the four-bar assembles in the +phi branch
    V f{};                  ///< |E - C| [m]
    V sin2{};               ///< sin(theta2), which the tool point needs again
    V cos2{};               ///< cos(theta2), which the tool point needs again
  };

  /// (12F) for one arm's Scalar or a vector of arms' lanes (core/lanes.hpp), each lane its own
  /// servo angles, this arm's geometry (see elbow_from_servo()).
  template <typename V>
  [[nodiscard, gnu::always_inline]] Elbow<V> elbow_angle(const V& theta2, const V& theta3) const noexcept {
    Elbow<V> out;
    lanes::sincos<V>(theta2, out.sin2, out.cos2);
    const V s2 = out.sin2, c2 = out.cos2;
    V s3, c3;
    lanes::sincos<V>(theta3, s3, c3);
    // (r, z) plane with the shoulder S at the origin: link 2, the elbow E, the crank C.
    const V link2_r = -c2, link2_z = s2;
    const V elbow_r = l2_ * link2_r, elbow_z = l2_ * link2_z;
    const V crank_r = l3_inner_ * -s3, crank_z = l3_inner_ * c3;
    const V ec_r = crank_r - elbow_r, ec_z = crank_z - elbow_z;
    out.f = lanes::sqrt<V>(ec_r * ec_r + ec_z * ec_z);
    const V f = out.f;
    const Scalar f_lo = std::abs(l4_ - l3_outer_), f_hi = l4_ + l3_outer_;
    const auto closes = lanes::both(lanes::both(f >= f_lo, f <= f_hi), f > Scalar(0));
    out.ok = closes;
    if (!lanes::any(closes)) return out;
    const V along_r = ec_r / f, along_z = ec_z / f;
    const V across_r = -along_z, across_z = along_r;
    const V a = (l3_outer_ * l3_outer_ - l4_ * l4_ + f * f) / (Scalar(2) * f);
    const V h = lanes::sqrt<V>(lanes::max<V>(lanes::splat<V>(0), l3_outer_ * l3_outer_ - a * a));
    // B, the intersection of |B - E| = l3O and |B - C| = l4, on the side where theta3_0 in
    // (0, pi) turns S->E to S->B counter-clockwise (rho > 0) and +phi turns S->B to S->C the same
    // way; else the mirror side.
    const auto lever = [&](Scalar side, V& r, V& z) MOBARM_INLINE_LAMBDA {
      const V offset = side * h;
      r = elbow_r + a * along_r + offset * across_r;
      z = elbow_z + a * along_z + offset * across_z;
      return lanes::both(elbow_r * z - elbow_z * r > Scalar(0), r * crank_z - z * crank_r >= Scalar(0));
    };
    V b_r, b_z;
    const auto plus = lever(Scalar(1), b_r, b_z);
    auto assembles = plus;
    if (!lanes::all(plus)) {
      V minus_r, minus_z;
      const auto minus = lever(Scalar(-1), minus_r, minus_z);
      b_r = lanes::select<V>(plus, b_r, minus_r);
      b_z = lanes::select<V>(plus, b_z, minus_z);
      assembles = lanes::either(plus, minus);
    }
    out.ok = lanes::both(closes, assembles);
    // theta3_0: the angle from link 2 to link 3 (E - B).
    const V link3_r = (elbow_r - b_r) / l3_outer_, link3_z = (elbow_z - b_z) / l3_outer_;
    out.theta3_0 = lanes::atan2<V>(link3_r * link2_z - link3_z * link2_r, link2_r * link3_r + link2_z * link3_z);
    return out;
  }

  /// A tool point in the arm frame [m], one robot's Scalar or a vector of robots' lanes.
  template <typename V>
  struct Point {
    V x{};  ///< [m]
    V y{};  ///< [m]
    V z{};  ///< [m]
  };

  /// (7)-(9) for one arm's Scalar or a vector of arms' lanes: the tool point from the joint angles.
  template <typename V>
  [[nodiscard, gnu::always_inline]] Point<V> tool_point(const V& theta1, const V& theta2,
                                                        const V& theta3_0) const noexcept {
    V s2, c2;
    lanes::sincos<V>(theta2, s2, c2);
    return tool_point_from(theta1, theta2, s2, c2, theta3_0);
  }
  /// The tool point from the servo angles theta1, theta2 and their `elbow` (elbow_angle(theta2,
  /// theta3)), which has theta2's sine and cosine already.
  template <typename V>
  [[nodiscard, gnu::always_inline]] Point<V> tool_point(const V& theta1, const V& theta2,
                                                        const Elbow<V>& elbow) const noexcept {
    return tool_point_from(theta1, theta2, elbow.sin2, elbow.cos2, elbow.theta3_0);
  }

 private:
  template <typename V>
  [[nodiscard, gnu::always_inline]] Point<V> tool_point_from(const V& theta1, const V& theta2, const V& s2, const V& c2,
                                                             const V& theta3_0) const noexcept {
    V s1, c1, s_sum, c_sum;
    lanes::sincos<V>(theta1, s1, c1);
    lanes::sincos<V>(theta2 + theta3_0, s_sum, c_sum);
    const V r = -l2_ * c2 - l3_ * c_sum;
    const V z = h1_ + l2_ * s2 + l3_ * s_sum;
    const V reach = r + l1_ + l5_;
    return {l0_ + reach * s1 - d5_ * c1, -reach * c1 - d5_ * s1, z};
  }

 public:
  /// (12): elbow servo angle theta3 from (theta2, theta3_0).  Fails (kFourBarClosure on
  /// "theta3_0", value s, bounds the s range of closure) where the four-bar cannot close.
  [[nodiscard]] Expected<Scalar> servo_from_elbow(Scalar theta2, Scalar theta3_0) const noexcept {
    constexpr Scalar kPi = std::numbers::pi_v<Scalar>;
    const Scalar e = detail::opposite_side(l3_outer_, l2_, theta3_0);
    if (!(e >= e_min_ && e <= e_max_ && e > 0)) {
      const Scalar s = detail::opposite_side(l2_, l3_, kPi - theta3_0);
      return Error{ErrorCode::kFourBarClosure, "theta3_0", static_cast<double>(s), static_cast<double>(s_min_),
                   static_cast<double>(s_max_)};
    }
    const Scalar rho = std::atan2(l3_outer_ * std::sin(theta3_0), l2_ - l3_outer_ * std::cos(theta3_0));
    const Scalar phi = detail::acos_clamped((e * e + l3_inner_ * l3_inner_ - l4_ * l4_) / (2 * e * l3_inner_));
    return rho + phi + kPi / 2 - theta2;
  }

  /// (12F) then (7)-(9): tool point from the servo angles.
  [[nodiscard]] Expected<Vector3> forward(Scalar theta1, Scalar theta2, Scalar theta3) const noexcept {
    auto elbow = elbow_from_servo(theta2, theta3);
    if (!elbow) return elbow.error();
    return forward_joint(theta1, theta2, elbow.value());
  }

  /// (W): wrist point relative to the joint-1 axis, p_W^0 = p_T - l0 e_x - l5 u - d5 n.
  [[nodiscard]] Vector3 wrist_point(Scalar theta1, const Vector3& tool) const noexcept {
    return tool - Vector3(l0_, 0, 0) - l5_ * arm_direction(theta1) - d5_ * offset_direction(theta1);
  }

  /// (10)-(12): servo angles (and theta3_0) that put the tool at `tool` [m] (arm frame).
  [[nodiscard]] Expected<Angles> inverse(const Vector3& tool) const noexcept {
    constexpr Scalar kPi = std::numbers::pi_v<Scalar>;
    if (!tool.allFinite())
      return Error{ErrorCode::kNonFinite, "target",
                   static_cast<double>(!std::isfinite(tool.x())   ? tool.x()
                                       : !std::isfinite(tool.y()) ? tool.y()
                                                                  : tool.z())};
    const Scalar dx = tool.x() - l0_, dy = tool.y();
    const Scalar rho_xy = std::hypot(dx, dy);
    if (!(rho_xy >= d5_))
      return Error{ErrorCode::kAsinDomain, "target", static_cast<double>(rho_xy), static_cast<double>(d5_)};
    const Scalar theta1 = wrap_angle(std::atan2(dx, -dy) + std::asin(std::min(Scalar(1), d5_ / rho_xy)));
    const Scalar reach = std::sqrt(std::max(Scalar(0), rho_xy * rho_xy - d5_ * d5_));
    if (!(reach > 0)) return Error{ErrorCode::kBehindYawAxis, "target", static_cast<double>(reach), 0.0};
    const Scalar r = reach - l1_ - l5_;
    const Scalar z_e = tool.z() - h1_;
    const Scalar s = std::hypot(r, z_e);
    const Scalar s_lo = std::abs(l2_ - l3_), s_hi = l2_ + l3_;
    if (!(s > 0 && s >= s_lo && s <= s_hi))
      return Error{ErrorCode::kTriangle, "target", static_cast<double>(s), static_cast<double>(s_lo),
                   static_cast<double>(s_hi)};
    const Scalar alpha = std::atan2(z_e, r);
    const Scalar gamma = detail::acos_clamped((l2_ * l2_ + l3_ * l3_ - s * s) / (2 * l2_ * l3_));
    const Scalar beta = detail::acos_clamped((s * s + l2_ * l2_ - l3_ * l3_) / (2 * s * l2_));
    Angles q;
    q.theta1 = theta1;
    q.theta3_0 = kPi - gamma;
    q.theta2 = kPi - alpha - beta;
    auto theta3 = servo_from_elbow(q.theta2, q.theta3_0);
    if (!theta3) {
      Error e = theta3.error();
      e.parameter = "target";
      return e;
    }
    q.theta3 = theta3.value();
    static constexpr const char* kServoNames[kArmServos] = {"theta1", "theta2", "theta3"};
    const Scalar servo[kArmServos] = {q.theta1, q.theta2, q.theta3};
    for (int j = 0; j < kArmServos; ++j)
      if (!(servo[j] >= servo_min_[j] && servo[j] <= servo_max_[j]))
        return Error{ErrorCode::kServoRange, kServoNames[j], static_cast<double>(servo[j]),
                     static_cast<double>(servo_min_[j]), static_cast<double>(servo_max_[j])};
    return q;
  }

  /// Range of s = |shoulder -> wrist| over which the four-bar closes [m].
  [[nodiscard]] Scalar four_bar_s_min() const noexcept { return s_min_; }
  /// Upper end of the range of s over which the four-bar closes [m].
  [[nodiscard]] Scalar four_bar_s_max() const noexcept { return s_max_; }
  /// The parameters it was built from.
  [[nodiscard]] const ArmParameters& parameters() const noexcept { return parameters_; }

 private:
  friend std::optional<Error> ArmParameters::check_relations() const noexcept;
  struct Unchecked {};
  ArmKinematics(const ArmParameters& p, Unchecked) noexcept
      : parameters_(p),
        l0_(Scalar(p.l0)),
        l1_(Scalar(p.l1)),
        l2_(Scalar(p.l2)),
        l3_(Scalar(p.l3)),
        l3_inner_(Scalar(p.l3_inner)),
        l3_outer_(Scalar(p.l3_outer)),
        l4_(Scalar(p.l4)),
        d5_(Scalar(p.d5)),
        h1_(Scalar(p.h1)),
        l5_(Scalar(p.l5)),
        e_min_(Scalar(std::abs(p.l4 - p.l3_inner))),
        e_max_(Scalar(p.l4 + p.l3_inner)) {
    for (int j = 0; j < kArmServos; ++j) {
      servo_min_[j] = Scalar(p.servo_min[static_cast<std::size_t>(j)]);
      servo_max_[j] = Scalar(p.servo_max[static_cast<std::size_t>(j)]);
    }
    // e grows with theta3_0 on [0, pi] and s shrinks, so the e limits map to s limits in reverse.
    const auto elbow_at = [&p](double e) {
      return std::acos(
          std::clamp((p.l3_outer * p.l3_outer + p.l2 * p.l2 - e * e) / (2 * p.l3_outer * p.l2), -1.0, 1.0));
    };
    const auto s_at = [&p](double theta3_0) {
      return std::sqrt(p.l2 * p.l2 + p.l3 * p.l3 + 2 * p.l2 * p.l3 * std::cos(theta3_0));
    };
    s_max_ = Scalar(s_at(elbow_at(std::abs(p.l4 - p.l3_inner))));
    s_min_ = Scalar(s_at(elbow_at(p.l4 + p.l3_inner)));
  }

  ArmParameters parameters_;
  Scalar l0_, l1_, l2_, l3_, l3_inner_, l3_outer_, l4_, d5_, h1_, l5_;
  Scalar e_min_, e_max_;
  Scalar s_min_ = 0, s_max_ = 0;
  Scalar servo_min_[kArmServos]{};
  Scalar servo_max_[kArmServos]{};
};

inline std::optional<Error> ArmParameters::check_relations() const noexcept {
  Checks checks;
  static constexpr const char* kRangeNames[kArmServos] = {"servo_range[theta1]", "servo_range[theta2]",
                                                          "servo_range[theta3]"};
  for (std::size_t j = 0; j < kArmServos; ++j) checks.ordered(kRangeNames[j], servo_min[j], servo_max[j]);
  if (checks.failed()) return checks.result();
  // The four-bar closes for some theta3_0 in [0, pi] iff e's range |l2 - l3O| .. l2 + l3O meets
  // the closure range |l4 - l3I| .. l4 + l3I.
  const double e_lo = std::abs(l2 - l3_outer), e_hi = l2 + l3_outer;
  const double closure_lo = std::abs(l4 - l3_inner), closure_hi = l4 + l3_inner;
  if (e_hi < closure_lo || e_lo > closure_hi)
    return Error{ErrorCode::kFourBarNeverCloses, "l4", l4, e_hi < closure_lo ? closure_lo - e_hi : e_lo - closure_hi};
  // The home pose must be a pose the arm can hold: four-bar closed, servos in range.
  const ArmKinematics<double> kinematics(*this, ArmKinematics<double>::Unchecked{});
  auto theta3 = kinematics.servo_from_elbow(home[1], home[2]);
  if (!theta3) {
    Error e = theta3.error();
    e.parameter = "home[theta3_0]";
    return e;
  }
  const double servo[kArmServos] = {home[0], home[1], theta3.value()};
  static constexpr const char* kHomeNames[kArmServos] = {"home[theta1]", "home[theta2]", "home (elbow servo theta3)"};
  for (std::size_t j = 0; j < kArmServos; ++j) checks.in_range(kHomeNames[j], servo[j], servo_min[j], servo_max[j]);
  return checks.result();
}

}  // namespace mobarm::kinematics
