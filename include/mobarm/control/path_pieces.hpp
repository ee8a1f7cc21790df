// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// A path's geometry in the arm frame (docs/model.md section 15): the lines and circular arcs its
// segments make, each parameterised by arc length, and the blends a run of vias makes at its
// corners (an arc of radius r / tan(turn / 2) tangent to both lines, taking r of each).  In
// double whatever the arm's scalar is; control/arm_path.hpp times the pieces and solves their IK.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <optional>
#include <span>

#include "mobarm/control/path_segments.hpp"
#include "mobarm/core/error.hpp"
#include "mobarm/core/static_vector.hpp"

namespace mobarm::control {

/// A line or a circular arc, parameterised by arc length from its start [m].
struct PathPiece {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  ///< a line's start; an arc's centre
  Eigen::Vector3d u = Eigen::Vector3d::Zero();       ///< a line's direction; an arc's unit vector to its start
  Eigen::Vector3d w = Eigen::Vector3d::Zero();       ///< an arc's unit tangent at its start (zero for a line)
  double radius = 0.0;                               ///< an arc's radius (0 for a line) [m]
  double length = 0.0;                               ///< [m]
  double s0 = 0.0;                                   ///< arc length of the motion at the piece's start [m]
  std::size_t segment = 0;                           ///< the segment it belongs to
  /// The point `s` [m] along the piece.
  [[nodiscard]] Eigen::Vector3d point(double s) const noexcept {
    if (radius == 0.0) return origin + s * u;
    const double angle = s / radius;
    return origin + radius * (std::cos(angle) * u + std::sin(angle) * w);
  }
};

/// `e` placed at path segment `segment` and the point `at` (Error::at).
[[nodiscard]] inline Error located_on_segment(Error e, std::size_t segment, const Eigen::Vector3d& at) noexcept {
  e.parameter = path_segment_name(segment);
  e.at[0] = at.x(), e.at[1] = at.y(), e.at[2] = at.z();
  return e;
}

/// The piece of one motion's `pieces` (in order of arc length) that holds arc length `s`.
[[nodiscard]] inline const PathPiece& path_piece_at(std::span<const PathPiece> pieces, double s) noexcept {
  std::size_t k = 0;
  while (k + 1 < pieces.size() && s >= pieces[k + 1].s0) ++k;
  return pieces[k];
}

/// The point at arc length `s` of one motion's `pieces` [m].
[[nodiscard]] inline Eigen::Vector3d path_point(std::span<const PathPiece> pieces, double s) noexcept {
  const PathPiece& piece = path_piece_at(pieces, s);
  return piece.point(s - piece.s0);
}

namespace detail {
// Written out: Eigen's cross() lives in <Eigen/Geometry>, which nothing else needs.
[[nodiscard]] inline Eigen::Vector3d cross(const Eigen::Vector3d& a, const Eigen::Vector3d& b) noexcept {
  return {a.y() * b.z() - a.z() * b.y(), a.z() * b.x() - a.x() * b.z(), a.x() * b.y() - a.y() * b.x()};
}
}  // namespace detail

/// Appends to `pieces` the pieces of the motion that starts at segment `i` of `path` from the
/// point `from`, their arc lengths continuing from 0; `next` is set to the segment after the
/// motion (a line, an arc, or a run of vias and the line or via that ends it).  Fails on a
/// degenerate arc or a blend that does not fit.  Precondition: the points are finite distances
/// from `from`, and `pieces` has room for two pieces per segment.
template <std::size_t Capacity>
[[nodiscard]] std::optional<Error> append_path_pieces(const PathSegments& path, std::size_t i,
                                                      const Eigen::Vector3d& from, std::size_t& next,
                                                      StaticVector<PathPiece, Capacity>& pieces) noexcept {
  using Point = Eigen::Vector3d;
  double s = 0.0;
  auto add = [&](PathPiece piece) {
    piece.s0 = s;
    s += piece.length;
    pieces.push_back(piece);
  };
  auto line = [&](const Point& a, const Point& b, std::size_t segment) {
    PathPiece piece;
    piece.origin = a;
    piece.length = (b - a).norm();
    piece.u = piece.length > 0.0 ? Point((b - a) / piece.length) : Point::Zero();
    piece.segment = segment;
    add(piece);
  };
  const PathSegment& first = path[i];
  if (first.kind == PathSegmentKind::kArcCentre) {
    const Point on_axis(first.values[0], first.values[1], first.values[2]);
    Point axis(first.values[3], first.values[4], first.values[5]);
    // Scaled first: an axis of 1e200 must not overflow its norm.
    const double scale = axis.cwiseAbs().maxCoeff();
    if (!(scale > 0.0))
      return located_on_segment(Error{ErrorCode::kNoDirection, path_segment_name(i), scale}, i, on_axis);
    axis = (axis / scale).normalized();
    const double angle = first.values[6];
    const Point centre = on_axis + (from - on_axis).dot(axis) * axis;
    const double radius = (from - centre).norm();
    // A start on the axis turns in place: no circle.
    if (!(radius > 1e-9)) return located_on_segment(Error{ErrorCode::kOnAxis, path_segment_name(i), radius}, i, from);
    PathPiece piece;
    piece.origin = centre;
    piece.radius = radius;
    piece.u = (from - centre) / radius;
    piece.w = (angle < 0.0 ? -1.0 : 1.0) * detail::cross(axis, piece.u);
    piece.length = radius * std::abs(angle);
    piece.segment = i;
    add(piece);
    next = i + 1;
    return std::nullopt;
  }
  if (first.kind == PathSegmentKind::kArc) {
    const Point m(first.values[0], first.values[1], first.values[2]);
    const Point e(first.values[3], first.values[4], first.values[5]);
    const Point b = m - from, c = e - from, normal = detail::cross(b, c);
    const double n2 = normal.squaredNorm();
    // Collinear (or coincident) points define no circle.
    if (!(n2 > 1e-24 * b.squaredNorm() * c.squaredNorm()) || !(n2 > 0.0))
      return located_on_segment(Error{ErrorCode::kCollinear, path_segment_name(i), std::sqrt(n2)}, i, m);
    const Point centre =
        from + (b.squaredNorm() * detail::cross(c, normal) - c.squaredNorm() * detail::cross(b, normal)) / (2 * n2);
    PathPiece piece;
    piece.origin = centre;
    piece.radius = (from - centre).norm();
    piece.u = (from - centre) / piece.radius;
    piece.w = detail::cross(normal.normalized(), piece.u);
    const Point to_end = e - centre;
    double angle = std::atan2(to_end.dot(piece.w), to_end.dot(piece.u));
    if (angle <= 0.0) angle += 2 * std::numbers::pi;
    piece.length = piece.radius * angle;
    piece.segment = i;
    add(piece);
    next = i + 1;
    return std::nullopt;
  }
  // A line, or a run of vias ended by the first segment that is not a via or a line.
  Point start = from;
  std::size_t k = i;
  while (true) {
    const PathSegment& seg = path[k];
    const Point corner(seg.values[0], seg.values[1], seg.values[2]);
    const bool blends = seg.kind == PathSegmentKind::kVia && k + 1 < path.size() &&
                        (path[k + 1].kind == PathSegmentKind::kLine || path[k + 1].kind == PathSegmentKind::kVia);
    if (!blends) {
      line(start, corner, k);
      next = k + 1;
      return std::nullopt;
    }
    const Point after(path[k + 1].values[0], path[k + 1].values[1], path[k + 1].values[2]);
    const double r = seg.values[3];
    const double in_length = (corner - start).norm(), out_length = (after - corner).norm();
    // The blend takes r of each line; the outgoing line may be shared with the next corner.
    const double room = std::min(in_length, out_length / 2);
    if (!(r <= room))
      return located_on_segment(Error{ErrorCode::kOutOfRange, path_segment_name(k), r, 0.0, room}, k, corner);
    const Point d_in = (corner - start) / in_length, d_out = (after - corner) / out_length;
    const double turn = std::acos(std::clamp(d_in.dot(d_out), -1.0, 1.0));
    const Point a = corner - r * d_in;
    line(start, a, k);
    if (turn > 1e-9) {
      // Reversing (turn -> pi) leaves no circle that is tangent to both lines.
      if (!(turn < std::numbers::pi - 1e-6))
        return located_on_segment(
            Error{ErrorCode::kOutOfRange, path_segment_name(k), turn, 0.0, std::numbers::pi - 1e-6}, k, corner);
      PathPiece arc;
      arc.radius = r / std::tan(turn / 2);
      const Point towards = (d_out - d_out.dot(d_in) * d_in).normalized();
      arc.origin = a + arc.radius * towards;
      arc.u = -towards;
      arc.w = d_in;
      arc.length = arc.radius * turn;
      arc.segment = k;
      add(arc);
    } else {
      line(a, corner + r * d_out, k);
    }
    start = corner + r * d_out;
    ++k;
  }
}

}  // namespace mobarm::control
