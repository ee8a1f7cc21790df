// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// An arm path as a scenario holds it (docs/model.md section 15): its segments, their kinds, the
// limits it is time-scaled within, the checks of each segment's numbers and the move from the
// world frame into the arm frame.  control/arm_path.hpp time-scales and evaluates it.
//
//   move  x y z        to the point with the servos interpolated linearly (joint space)
//   line  x y z        a straight line to the point
//   arc   xm ym zm x y z   the circle through (xm, ym, zm) to (x, y, z)
//   arc_centre cx cy cz ax ay az angle
//                      about the axis through (cx, cy, cz) along (ax, ay, az) by angle (right-handed,
//                      |angle| <= 2 pi): the circle's centre is the start's projection on the axis
//   via   x y z r      a line toward the point without stopping: the corner into the next line or
//                      via is rounded by the circle tangent to both lines r before and r after it;
//                      a via followed by anything else ends at rest, as a line does
//   dwell t            hold still for t seconds
//   grip  angle        the gripper servo to the angle, the arm holding still
//   grip_width w       the jaws to an opening of w (kinematics/gripper.hpp), the arm holding still
//
// The points are in the arm frame, or with `path.frame = world` in the world frame: then they are
// moved into the arm frame of the stand pose (the last waypoint, the base's goal heading there)
// when the controller is built (path_in_arm_frame), so every check sees them as the arm will.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <optional>
#include <string_view>

#include "mobarm/core/error.hpp"
#include "mobarm/core/fields.hpp"
#include "mobarm/core/static_vector.hpp"

namespace mobarm::control {

/// The most segments a path holds.
inline constexpr std::size_t kMaxPathSegments = 24;

/// What a path segment does (the names and the numbers each takes: kPathSegmentKinds).
enum class PathSegmentKind : std::uint8_t { kMove, kLine, kArc, kArcCentre, kVia, kDwell, kGrip, kGripWidth };

/// A segment kind as the scenario files and Python spell it, with the numbers after its name.
struct PathSegmentKindInfo {
  std::string_view name;     ///< the row's first element ("line")
  std::size_t values;        ///< the numbers that follow it
  std::string_view meaning;  ///< what the numbers are
};

/// Every kind, in the order of PathSegmentKind.
inline constexpr std::array<PathSegmentKindInfo, 8> kPathSegmentKinds{{
    {"move", 3, "x, y, z [m]: to the point, the servos interpolated"},
    {"line", 3, "x, y, z [m]: a straight line to the point"},
    {"arc", 6, "xm, ym, zm, x, y, z [m]: the circle through the first point to the second"},
    {"arc_centre", 7,
     "cx, cy, cz [m], ax, ay, az, angle [rad]: about the axis through the point along the direction, by the angle "
     "(right-handed, at most one turn)"},
    {"via", 4, "x, y, z, r [m]: toward the point without stopping, the corner rounded from r before to r after"},
    {"dwell", 1, "t [s]: hold still"},
    {"grip", 1, "angle [rad]: the gripper servo to the angle"},
    {"grip_width", 1, "w [m]: the jaws to the opening"},
}};

/// The most numbers a segment takes.
inline constexpr std::size_t kMaxSegmentValues = 7;

/// One segment of a path: its kind and its numbers (kPathSegmentKinds[kind].values of them).
struct PathSegment {
  PathSegmentKind kind = PathSegmentKind::kLine;   ///< what it does
  std::array<double, kMaxSegmentValues> values{};  ///< its numbers, the unused ones 0
  /// Equal kinds and numbers.
  friend bool operator==(const PathSegment&, const PathSegment&) = default;
};

/// A path: its segments in order.
using PathSegments = StaticVector<PathSegment, kMaxPathSegments>;

/// The frame a path's points are given in.
enum class PathFrame : std::uint8_t { kArm, kWorld };
/// The PathFrame values' names, in order (the scenario's `path.frame`).
inline constexpr std::array<std::string_view, 2> kPathFrameNames{"arm", "world"};

/// The limits the path is time-scaled within (the scenario's `path` table).
struct PathParameters {
  double speed_m_s = 0.05;         ///< tool speed along lines and arcs [m/s]
  double acceleration_m_s2 = 0.5;  ///< tool acceleration along the path, and centripetal on arcs [m/s^2]
  double jerk_m_s3 = 20.0;         ///< tool jerk along the path [m/s^3]
  /// every servo's speed limit [rad/s]: SG90 datasheet, 0.1 s per 60 deg at 4.8 V
  double joint_speed_rad_s = std::numbers::pi / 3 / 0.1;
  double joint_acceleration_rad_s2 = 100.0;                 ///< servo acceleration in moves and grips [rad/s^2]
  double joint_jerk_rad_s3 = 5000.0;                        ///< servo jerk in moves and grips [rad/s^3]
  double gripper_speed_rad_s = std::numbers::pi / 3 / 0.1;  ///< the gripper servo's speed limit [rad/s]
  /// lead the joint setpoints by the servo loop's dead time and velocity lag (the path is known)
  bool preview = true;
  /// added to the preview's lead, for joints that lag their setpoints by more than the model's
  /// velocity lag (latency the servo model leaves out: a PWM frame, a bus) [s]
  double preview_extra_s = 0.0;
  PathFrame frame = PathFrame::kArm;  ///< the frame of the path's points

  /// The scenario table these fields are read from.
  static constexpr std::string_view kTable = "path";
  /// Each field's key, unit, range and source (core/fields.hpp).
  template <class Visit>
  static constexpr void fields(Visit visit) noexcept {
    using namespace mobarm::fields;
    visit(positive(
        "speed_m_s", "m/s", "tool speed limit along lines and arcs", "assumed (MeArm drawing speed)",
        [](auto& p) -> auto& { return p.speed_m_s; }));
    visit(positive(
        "acceleration_m_s2", "m/s^2", "tool acceleration limit, along the path and centripetal on arcs", "assumed",
        [](auto& p) -> auto& { return p.acceleration_m_s2; }));
    visit(positive(
        "jerk_m_s3", "m/s^3", "tool jerk limit along the path", "assumed",
        [](auto& p) -> auto& { return p.jerk_m_s3; }));
    visit(positive(
        "joint_speed_rad_s", "rad/s", "every servo's speed limit along paths and moves",
        "SG90 datasheet: 0.1 s/60 deg at 4.8 V", [](auto& p) -> auto& { return p.joint_speed_rad_s; }));
    visit(positive(
        "joint_acceleration_rad_s2", "rad/s^2", "servo acceleration limit of moves and grips", "assumed",
        [](auto& p) -> auto& { return p.joint_acceleration_rad_s2; }));
    visit(positive(
        "joint_jerk_rad_s3", "rad/s^3", "servo jerk limit of moves and grips", "assumed",
        [](auto& p) -> auto& { return p.joint_jerk_rad_s3; }));
    visit(positive(
        "gripper_speed_rad_s", "rad/s", "the gripper servo's speed limit", "SG90 datasheet: 0.1 s/60 deg at 4.8 V",
        [](auto& p) -> auto& { return p.gripper_speed_rad_s; }));
    visit(flag(
        "preview", "lead the joint setpoints by the servo loop's dead time and velocity lag", "model s15",
        [](auto& p) -> auto& { return p.preview; }));
    visit(non_negative(
        "preview_extra_s", "s", "added to the preview's lead: for joints lagging by more than the model's velocity lag",
        "assumed 0", [](auto& p) -> auto& { return p.preview_extra_s; }));
    visit(choice(
        "frame", "the frame of arm_path's points: arm, or world (moved into the arm frame of the stand pose)",
        "model s15", kPathFrameNames, [](auto& p) -> auto& { return p.frame; }));
  }
  /// The first invalid field, named by its key (`path.speed_m_s`), or nothing.
  [[nodiscard]] std::optional<Error> validate() const noexcept { return check_declared(*this); }
};

/// "arm_path[i]", a static string per index (Error::parameter keeps a pointer).
[[nodiscard]] constexpr const char* path_segment_name(std::size_t i) noexcept {
  constexpr std::array<const char*, kMaxPathSegments> kNames{
      "arm_path[0]",  "arm_path[1]",  "arm_path[2]",  "arm_path[3]",  "arm_path[4]",  "arm_path[5]",
      "arm_path[6]",  "arm_path[7]",  "arm_path[8]",  "arm_path[9]",  "arm_path[10]", "arm_path[11]",
      "arm_path[12]", "arm_path[13]", "arm_path[14]", "arm_path[15]", "arm_path[16]", "arm_path[17]",
      "arm_path[18]", "arm_path[19]", "arm_path[20]", "arm_path[21]", "arm_path[22]", "arm_path[23]"};
  return i < kNames.size() ? kNames[i] : "arm_path";
}

/// The numbers of each segment: finite, a dwell >= 0, a via's radius > 0 (reachability is ArmPath's).
[[nodiscard]] inline std::optional<Error> validate_path(const PathSegments& path) noexcept {
  Checks checks;
  if (path.overflowed())
    checks.fail(Error{ErrorCode::kExceedsCapacity, "arm_path", double(kMaxPathSegments + 1), double(kMaxPathSegments)});
  for (std::size_t i = 0; i < path.size() && !checks.failed(); ++i) {
    const PathSegment& s = path[i];
    const auto kind = static_cast<std::size_t>(s.kind);
    if (kind >= kPathSegmentKinds.size()) {
      checks.fail(
          Error{ErrorCode::kOutOfRange, path_segment_name(i), double(kind), 0.0, double(kPathSegmentKinds.size() - 1)});
      break;
    }
    for (std::size_t j = 0; j < kPathSegmentKinds[kind].values; ++j) checks.finite(path_segment_name(i), s.values[j]);
    if (s.kind == PathSegmentKind::kDwell) checks.non_negative(path_segment_name(i), s.values[0]);
    if (s.kind == PathSegmentKind::kVia) checks.positive(path_segment_name(i), s.values[3]);
    if (s.kind == PathSegmentKind::kArcCentre)
      checks.in_range(path_segment_name(i), s.values[6], -2 * std::numbers::pi, 2 * std::numbers::pi);
    if (s.kind == PathSegmentKind::kGripWidth) checks.non_negative(path_segment_name(i), s.values[0]);
  }
  return checks.result();
}

/// `path` with its points moved from the world frame into the arm frame of a base standing at
/// (x, y, heading) with the arm's origin at `mount` in the chassis frame: the inverse of
/// kinematics::tool_point_in_world, p_arm = Rz(-heading) (p - (x, y, 0)) - mount; an arc's axis
/// is turned, a radius, a dwell or a grip kept.
[[nodiscard]] inline PathSegments path_in_arm_frame(const PathSegments& path, double x, double y, double heading,
                                                    const std::array<double, 3>& mount) noexcept {
  const double c = std::cos(heading), s = std::sin(heading);
  PathSegments out = path;
  for (auto& seg : out) {
    auto point = [&](std::size_t k) {
      const double dx = seg.values[k] - x, dy = seg.values[k + 1] - y;
      seg.values[k] = c * dx + s * dy - mount[0];
      seg.values[k + 1] = -s * dx + c * dy - mount[1];
      seg.values[k + 2] -= mount[2];
    };
    switch (seg.kind) {
      case PathSegmentKind::kMove:
      case PathSegmentKind::kLine:
      case PathSegmentKind::kVia: point(0); break;
      case PathSegmentKind::kArc: point(0), point(3); break;
      case PathSegmentKind::kArcCentre: {
        point(0);
        const double ax = seg.values[3], ay = seg.values[4];
        seg.values[3] = c * ax + s * ay;
        seg.values[4] = -s * ax + c * ay;
        break;
      }
      case PathSegmentKind::kDwell:
      case PathSegmentKind::kGrip:
      case PathSegmentKind::kGripWidth: break;
    }
  }
  return out;
}

}  // namespace mobarm::control
