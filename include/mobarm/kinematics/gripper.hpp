// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The gripper's jaw opening from its servo angle (docs/model.md section 15, Q12).
//
// The MeArm's claw is two fingers on meshed spur gears of equal size: the servo turns one gear,
// the mesh turns the other the opposite way, so the fingers open symmetrically about the claw's
// centre line.  Each finger pivots on its gear's axis; its jaw face lies `jaw_offset` from the
// centre line when the finger points straight ahead (servo at `parallel_angle`) and moves on a
// circle of radius `finger_length` about the pivot.  At servo angle q the finger has turned
// phi = q - parallel_angle outward, and the faces are
//
//     w(q) = 2 (d + L sin phi)      apart,  0 where the faces meet (phi_closed = -asin(d / L)),
//
// widest (2 (d + L)) with the fingers square to the centre line (phi = pi/2).  A servo commanded
// past phi_closed presses the closed jaws (w = 0); past pi/2 the fingers would fold back, so the
// grip's range of angles is [closed_angle, open_angle].

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>

#include "mobarm/core/error.hpp"
#include "mobarm/core/fields.hpp"

namespace mobarm::kinematics {

/// The claw's geometry (section 15, Q12; the scenario's `gripper` table).
struct GripperParameters {
  double finger_length_m = 0.025;  ///< finger pivot to jaw face [m]
  double jaw_offset_m = 0.005;     ///< a jaw face's distance from the centre line, fingers straight [m]
  double parallel_angle_rad = std::numbers::pi / 2;  ///< servo angle with the fingers straight ahead [rad]
  double servo_min_rad = 0.0;                        ///< the gripper servo's range, low end [rad]
  double servo_max_rad = std::numbers::pi;           ///< the gripper servo's range, high end [rad]

  /// The scenario table these fields are read from.
  static constexpr std::string_view kTable = "gripper";
  /// Each field's key, unit, range and source (core/fields.hpp).
  template <class Visit>
  static constexpr void fields(Visit visit) noexcept {
    using namespace mobarm::fields;
    visit(positive(
        "finger_length_m", "m", "finger pivot to jaw face", "model Q12 (assumed)",
        [](auto& p) -> auto& { return p.finger_length_m; }));
    visit(non_negative(
        "jaw_offset_m", "m", "a jaw face's distance from the claw's centre line, fingers straight",
        "model Q12 (assumed)", [](auto& p) -> auto& { return p.jaw_offset_m; }));
    visit(any(
        "parallel_angle_rad", "rad", "gripper servo angle with the fingers straight ahead", "model Q12 (assumed)",
        [](auto& p) -> auto& { return p.parallel_angle_rad; }));
    visit(any(
        "servo_min_rad", "rad", "the gripper servo's range, low end", "SG90 datasheet: 180 deg",
        [](auto& p) -> auto& { return p.servo_min_rad; }));
    visit(any(
        "servo_max_rad", "rad", "the gripper servo's range, high end", "SG90 datasheet: 180 deg",
        [](auto& p) -> auto& { return p.servo_max_rad; }));
  }
  /// What ranges cannot say: an ordered servo range, and faces that can meet.
  [[nodiscard]] std::optional<Error> check_relations() const noexcept {
    if (!(servo_min_rad < servo_max_rad))
      return Error{ErrorCode::kOutOfRange, "servo_max_rad", servo_max_rad, servo_min_rad,
                   std::numeric_limits<double>::infinity()};
    // The offset must lie within a finger's reach of the centre line.
    if (!(jaw_offset_m < finger_length_m))
      return Error{ErrorCode::kOutOfRange, "jaw_offset_m", jaw_offset_m, 0.0, finger_length_m};
    return std::nullopt;
  }
  /// The first invalid field, named by its key (`gripper.finger_length_m`), or nothing.
  [[nodiscard]] std::optional<Error> validate() const noexcept { return check_declared(*this); }

  /// The servo angle at which the jaw faces meet [rad].
  [[nodiscard]] double closed_angle() const noexcept {
    return parallel_angle_rad - std::asin(jaw_offset_m / finger_length_m);
  }
  /// The servo angle of the widest opening, fingers square to the centre line [rad].
  [[nodiscard]] double open_angle() const noexcept { return parallel_angle_rad + std::numbers::pi / 2; }
  /// The widest opening [m].
  [[nodiscard]] double max_width() const noexcept { return 2 * (jaw_offset_m + finger_length_m); }

  /// The jaw opening at servo angle `angle` [m]: 0 at and below closed_angle() (the jaws pressed).
  template <typename Scalar>
  [[nodiscard]] Scalar width(Scalar angle) const noexcept {
    using std::sin;
    const Scalar w =
        Scalar(2) * (Scalar(jaw_offset_m) + Scalar(finger_length_m) * sin(angle - Scalar(parallel_angle_rad)));
    return angle <= Scalar(closed_angle()) || w < Scalar(0) ? Scalar(0) : w;
  }
  /// The servo angle that opens the jaws to `width_m`, within [0, max_width()] and the servo's
  /// range; the error names `parameter` with the range otherwise.
  [[nodiscard]] Expected<double> angle_for_width(double width_m, const char* parameter) const noexcept {
    if (!(width_m >= 0.0 && width_m <= max_width()))
      return Error{ErrorCode::kOutOfRange, parameter, width_m, 0.0, max_width()};
    // Within the range the ratio is in [-d/L, 1]; the clamp only absorbs the last bit of rounding.
    const double s = std::clamp((width_m / 2 - jaw_offset_m) / finger_length_m, -1.0, 1.0);
    const double angle = parallel_angle_rad + std::asin(s);
    if (auto e = check_angle(angle, parameter)) return *e;
    return angle;
  }
  /// Nothing if the servo can reach `angle`; otherwise the error naming `parameter` and the range.
  [[nodiscard]] std::optional<Error> check_angle(double angle, const char* parameter) const noexcept {
    if (angle >= servo_min_rad && angle <= servo_max_rad) return std::nullopt;
    return Error{ErrorCode::kOutOfRange, parameter, angle, servo_min_rad, servo_max_rad};
  }
};

}  // namespace mobarm::kinematics
