// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The arm along a spatial path (docs/model.md section 15): a sequence of segments in the arm frame,
// each time-scaled by a jerk-limited profile (control/motion_profile.hpp), evaluated by closed-form
// IK at any time.  The path starts where the arm stands when it begins (the last arm target, or
// home) and is worked through after the arm targets.  The segments, their kinds and the limits
// are control/path_segments.hpp's.
//
// A motion is one rest-to-rest profile: a line, an arc, a run of vias with the line or via that
// ends it, a move or a grip.  Its path parameter follows the double-S profile bounded by the tool
// speed, acceleration and jerk; on lines and arcs also by every servo's speed (the limit
// omega_j / |dtheta_j/ds| along the path, from the dense samples below) and, on arcs, by the
// centripetal acceleration (v <= sqrt(a R)).  Where those bind, the speed follows a limit curve
// along the path (scale_cartesian), so a path is not slowed throughout by its worst point.
//
// create() samples every motion at most kSampleSpacingM apart (kMaxSamples at most) and solves the IK at each sample, so
// a path that leaves the workspace between reachable ends is refused with the segment, the first
// unreachable point (Error::at) and the limit.  The evaluation at() allocates nothing and runs the
// closed-form IK once.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <span>
#include <string_view>

#include "mobarm/control/motion_profile.hpp"
#include "mobarm/control/path_pieces.hpp"
#include "mobarm/control/path_segments.hpp"
#include "mobarm/control/path_speed_limits.hpp"
#include "mobarm/control/path_timing.hpp"
#include "mobarm/core/error.hpp"
#include "mobarm/core/static_vector.hpp"
#include "mobarm/kinematics/arm.hpp"
#include "mobarm/kinematics/gripper.hpp"

namespace mobarm::control {

template <typename ScalarT>
/// A validated, time-scaled path and its evaluation at any time (see the file's header).
class ArmPath {
 public:
  /// Arithmetic type of the angles.
  using Scalar = ScalarT;
  /// The arm kinematics the path is solved with.
  using Kinematics = kinematics::ArmKinematics<Scalar>;
  /// The arm's angles.
  using Angles = kinematics::ArmAngles<Scalar>;
  /// A point in the arm frame [m]; the geometry is kept in double whatever Scalar is.
  using Point = Eigen::Vector3d;

  /// Samples of a motion are at most this far apart along it when create() checks reachability and
  /// measures dtheta/ds [m].
  static constexpr double kSampleSpacingM = 2.5e-4;
  /// Intervals of a motion's speed-limit curve (where the servos or an arc limit its speed).
  static constexpr std::size_t kKnotsPerMotion = 16;
  /// Constant-acceleration pieces of every limited motion's timing together (three per interval
  /// at most, two or three dozen in practice); a motion that finds the pool full runs at its
  /// lowest limit throughout (slower, never faster than allowed).  Sized for the firmware's RAM.
  static constexpr std::size_t kMaxTimingPieces = 160;
  /// The most samples of one motion (a 1 m path at kSampleSpacingM; longer ones are sampled
  /// less densely).
  static constexpr std::size_t kMaxSamples = 4000;

  /// The reference at one time: the servo angles, the gripper, the tool point [m].
  struct Reference {
    Angles angles{};             ///< servo angles and theta3_0 [rad]
    Scalar gripper = 0;          ///< gripper servo [rad]
    Point tool = Point::Zero();  ///< tool point in the arm frame [m]
    bool reachable = true;       ///< false if the IK failed here (between two checked samples)
  };

  /// Validates and time-scales `path` (in the arm frame) starting from `start` (angles) and
  /// `start_gripper` [rad], the claw's `gripper`; the first error otherwise: a segment's numbers, an
  /// unreachable point (the segment, the point in Error::at, the limit), a grip out of the gripper
  /// servo's range or a limit of `p`.
  [[nodiscard]] static Expected<ArmPath> create(const PathSegments& path, const PathParameters& p,
                                                const Kinematics& arm, const Angles& start, double start_gripper,
                                                const kinematics::GripperParameters& gripper) noexcept {
    ArmPath out;
    if (auto e = out.plan(path, p, arm, start, start_gripper, gripper)) return *e;
    return out;
  }

  /// As create(), into this object (whose storage is the caller's: no copy of the path on the
  /// stack, which a board's start-up could not afford); on an error it is left empty.
  [[nodiscard]] std::optional<Error> plan(const PathSegments& path, const PathParameters& p, const Kinematics& arm,
                                          const Angles& start, double start_gripper,
                                          const kinematics::GripperParameters& gripper) noexcept {
    auto e = plan_motions(path, p, arm, start, start_gripper, gripper);
    if (e) clear();
    return e;
  }

  /// The empty path: no motion, every state zero.
  void clear() noexcept {
    motions_.clear();
    pieces_.clear();
    timings_.clear();
    start_ = end_ = Reference{};
    duration_ = 0.0;
  }

  /// The time the whole path takes [s].
  [[nodiscard]] double duration() const noexcept { return duration_; }
  /// Motions (rest-to-rest profiles, dwells) the segments make.
  [[nodiscard]] std::size_t motion_count() const noexcept { return motions_.size(); }
  /// When motion `i` starts [s after the path starts].
  [[nodiscard]] double motion_start(std::size_t i) const noexcept { return motions_[i].start_time; }
  /// The first segment of motion `i`.
  [[nodiscard]] std::size_t motion_segment(std::size_t i) const noexcept { return motions_[i].segment; }
  /// The profile of motion `i` (a dwell's is empty).
  [[nodiscard]] const JerkLimitedProfile& motion_profile(std::size_t i) const noexcept { return motions_[i].profile; }
  /// Where the path starts and where it ends.
  [[nodiscard]] const Reference& start() const noexcept { return start_; }
  /// Where the path ends.
  [[nodiscard]] const Reference& end() const noexcept { return end_; }

  /// The reference `t` seconds after the path starts (the start before 0, the end after duration()).
  [[nodiscard]] Reference at(double t, const Kinematics& arm) const noexcept {
    if (!(t > 0.0) || motions_.empty()) return start_;
    if (t >= duration_) return end_;
    std::size_t k = 0;
    while (k + 1 < motions_.size() && t >= motions_[k + 1].start_time) ++k;
    return motion_at(k, t - motions_[k].start_time, arm);
  }

 private:
  /// plan()'s work, from an empty path.
  [[nodiscard]] std::optional<Error> plan_motions(const PathSegments& path, const PathParameters& p,
                                                  const Kinematics& arm, const Angles& start, double start_gripper,
                                                  const kinematics::GripperParameters& gripper) noexcept {
    clear();
    if (auto e = validate_path(path)) return e;
    if (auto e = p.validate()) return e;
    if (auto e = gripper.validate()) return e;
    start_ = {start, Scalar(start_gripper), to_point(arm.forward_joint(start.theta1, start.theta2, start.theta3_0)),
              true};
    Reference cursor = start_;
    double t = 0.0;
    for (std::size_t i = 0; i < path.size();) {
      const PathSegment& seg = path[i];
      Motion m;
      m.start_time = t;
      m.from = cursor;
      m.segment = i;
      std::size_t next = i + 1;
      switch (seg.kind) {
        case PathSegmentKind::kLine:
        case PathSegmentKind::kArc:
        case PathSegmentKind::kArcCentre:
        case PathSegmentKind::kVia: {
          m.kind = MotionKind::kCartesian;
          m.first_piece = pieces_.size();
          auto e = add_pieces(path, i, cursor.tool, next, arm);
          if (e) return e;
          m.piece_count = pieces_.size() - m.first_piece;
          if (auto scaled = scale_cartesian(m, p, arm)) return scaled;
          break;
        }
        case PathSegmentKind::kMove: {
          m.kind = MotionKind::kJoint;
          auto q = arm.inverse(
              Eigen::Matrix<Scalar, 3, 1>(Scalar(seg.values[0]), Scalar(seg.values[1]), Scalar(seg.values[2])));
          if (!q) return located_on_segment(q.error(), i, {seg.values[0], seg.values[1], seg.values[2]});
          m.to_angles = q.value();
          double distance = 0.0;
          for (int j = 0; j < kinematics::kArmServos; ++j)
            distance = std::max(distance, std::abs(double(servo(m.to_angles, j) - servo(cursor.angles, j))));
          if (auto e = check_joint_move(m, arm, distance)) return e;
          auto profile = JerkLimitedProfile::create(
              distance, {p.joint_speed_rad_s, p.joint_acceleration_rad_s2, p.joint_jerk_rad_s3});
          if (!profile) return profile.error();
          m.profile = profile.value();
          break;
        }
        case PathSegmentKind::kDwell: {
          m.kind = MotionKind::kDwell;
          m.dwell_s = seg.values[0];
          break;
        }
        case PathSegmentKind::kGrip:
        case PathSegmentKind::kGripWidth: {
          m.kind = MotionKind::kGrip;
          if (seg.kind == PathSegmentKind::kGripWidth) {
            auto angle = gripper.angle_for_width(seg.values[0], path_segment_name(i));
            if (!angle) return angle.error();
            m.to_gripper = angle.value();
          } else {
            if (auto e = gripper.check_angle(seg.values[0], path_segment_name(i))) return e;
            m.to_gripper = seg.values[0];
          }
          auto profile =
              JerkLimitedProfile::create(std::abs(m.to_gripper - double(cursor.gripper)),
                                         {p.gripper_speed_rad_s, p.joint_acceleration_rad_s2, p.joint_jerk_rad_s3});
          if (!profile) return profile.error();
          m.profile = profile.value();
          break;
        }
      }
      m.duration = m.kind == MotionKind::kDwell ? m.dwell_s
                   : m.timing_count > 0         ? m.duration_override
                                                : m.profile.duration();
      motions_.push_back(m);
      cursor = motion_at(motions_.size() - 1, m.duration, arm);
      t += m.duration;
      i = next;
    }
    end_ = cursor;
    duration_ = t;
    return std::nullopt;
  }

  enum class MotionKind : std::uint8_t { kCartesian, kJoint, kDwell, kGrip };

  struct Motion {
    MotionKind kind = MotionKind::kDwell;
    double start_time = 0.0;
    double duration = 0.0;
    double dwell_s = 0.0;
    JerkLimitedProfile profile{};
    Reference from{};
    Angles to_angles{};
    double to_gripper = 0.0;
    std::size_t first_piece = 0;
    std::size_t piece_count = 0;
    std::size_t segment = 0;
    /// A Cartesian motion whose speed limit varies along it: its arc length follows the timing
    /// pieces, smoothed over `smoothing` seconds (timing_count 0: the profile's position).
    std::size_t first_timing = 0;
    std::size_t timing_count = 0;
    double smoothing = 0.0;
    double duration_override = 0.0;
    double length = 0.0;
  };

  static Point to_point(const Eigen::Matrix<Scalar, 3, 1>& v) noexcept { return v.template cast<double>(); }
  static Scalar servo(const Angles& q, int j) noexcept { return j == 0 ? q.theta1 : j == 1 ? q.theta2 : q.theta3; }

  /// The pieces of the motion that starts at segment `i` from `from`; `next` is set to the segment
  /// after the motion.  Fails on a degenerate arc or a blend that does not fit.
  std::optional<Error> add_pieces(const PathSegments& path, std::size_t i, Point from, std::size_t& next,
                                  const Kinematics& arm) noexcept {
    // A point so far away that its distance overflows is out of reach: the IK says why, before
    // the geometry below turns it into NaN.
    for (std::size_t k = i; k < path.size(); ++k) {
      const PathSegment& seg = path[k];
      const std::size_t points = seg.kind == PathSegmentKind::kArc ? 2 : 1;
      for (std::size_t j = 0; j < points; ++j) {
        const Point x(seg.values[3 * j], seg.values[3 * j + 1], seg.values[3 * j + 2]);
        if (std::isfinite((x - from).squaredNorm())) continue;
        auto q = arm.inverse(Eigen::Matrix<Scalar, 3, 1>(x.template cast<Scalar>()));
        return located_on_segment(q ? Error{ErrorCode::kNonFinite, "", (x - from).squaredNorm()} : q.error(), k, x);
      }
      // Only the segments this motion takes in: a run of vias and the line or via that ends it.
      const bool blends = seg.kind == PathSegmentKind::kVia && k + 1 < path.size() &&
                          (path[k + 1].kind == PathSegmentKind::kLine || path[k + 1].kind == PathSegmentKind::kVia);
      if (!blends) break;
    }
    return append_path_pieces(path, i, from, next, pieces_);
  }

  /// The motion's pieces.
  [[nodiscard]] std::span<const PathPiece> pieces(const Motion& m) const noexcept {
    return {pieces_.begin() + m.first_piece, m.piece_count};
  }

  /// The motion's time scaling.  IK at samples at most kSampleSpacingM apart (the first failure
  /// refused with its segment and point) gives the speed limit of each sample interval: the tool's,
  /// omega_max / max_j |dtheta_j/ds|, and sqrt(A R) on arcs.  Where it is the tool's throughout,
  /// the double-S profile runs on the arc length.  Otherwise the limit is pooled into
  /// kKnotsPerMotion intervals (at equal shares of the time the limit itself would take: short
  /// where the path is slow), each capped at the lowest limit within reach of it; the speeds at
  /// the interval ends come from a forward and a backward pass under |a| <= A (the time-optimal
  /// timing for those caps), each interval is accelerate-cruise-decelerate, and the arc length is
  /// that timing's moving average over T_s = 2A/J: speed and acceleration stay within the
  /// unsmoothed ones', the jerk within J, for T_s more time.  Where the motion at its lowest
  /// limit throughout is faster (too short to cruise), that double-S is taken.
  [[nodiscard]] std::optional<Error> scale_cartesian(Motion& m, const PathParameters& p,
                                                     const Kinematics& arm) noexcept {
    const PathPiece& last = pieces_[m.first_piece + m.piece_count - 1];
    const double length = last.s0 + last.length;
    m.length = length;
    // Counted in double: a hostile length (1e308) must not overflow the cast.
    const auto n = static_cast<std::size_t>(std::clamp(std::ceil(length / kSampleSpacingM), 16.0, double(kMaxSamples)));
    const double ds = length / double(n);
    // The speed limit over each sample interval (s_k, s_{k+1}), in order, recomputed by each of
    // the three passes below rather than held: up to kMaxSamples of them would take 16 KB of
    // stack, more than a board's start-up has, for three times the IK at load time.
    PathSpeedLimits<Kinematics> limits(pieces(m), m.length, m.from.angles, p, arm, n, ds);
    double lowest_limit = p.speed_m_s;
    double total = 0.0;  // sum ds / limit: the time the limit itself would take
    for (; limits.k < n; limits.next()) {
      if (limits.error) return limits.error;
      lowest_limit = std::min(lowest_limit, limits.v);
      total += ds / double(limits.limit);
    }
    const MotionNames names{path_segment_name(m.segment), "path.speed_m_s", "path.acceleration_m_s2", "path.jerk_m_s3"};
    auto flat = JerkLimitedProfile::create(length, {lowest_limit, p.acceleration_m_s2, p.jerk_m_s3}, names);
    if (!flat) return flat.error();
    m.profile = flat.value();
    if (!(lowest_limit < p.speed_m_s) || !(length > 0.0)) return std::nullopt;

    // The intervals: sample boundaries at equal shares of sum ds / limit (short where the path is
    // slow), strictly increasing.  The smoothing below averages the speed over T_s = 2A/J, so the
    // tool may be up to v_max T_s either side of where the unsmoothed timing puts it: each
    // interval takes the lowest limit within that much of it.
    const double smoothing = 2 * p.acceleration_m_s2 / p.jerk_m_s3;
    const auto reach = static_cast<std::size_t>(std::min(double(n), std::ceil(p.speed_m_s * smoothing / ds)));
    constexpr std::size_t kK = kKnotsPerMotion;
    std::array<std::size_t, kK + 1> at{};
    at[kK] = n;
    double elapsed = 0.0;
    limits.restart();
    for (std::size_t i = 1; i < kK; ++i) {
      const double share = total * double(i) / double(kK);
      while (limits.k < n && elapsed + ds / double(limits.limit) <= share) {
        elapsed += ds / double(limits.limit);
        limits.next();
      }
      at[i] = std::clamp(limits.k, at[i - 1] + 1, n - (kK - i));
      while (limits.k < at[i]) {
        elapsed += ds / double(limits.limit);
        limits.next();
      }
    }
    std::array<double, kK> cap{};  // each interval's speed limit
    cap.fill(p.speed_m_s);
    limits.restart();
    for (; limits.k < n; limits.next())
      for (std::size_t i = 0; i < kK; ++i) {
        const std::size_t from = at[i] > reach ? at[i] - reach : 0, to = std::min(n, at[i + 1] + reach);
        if (limits.k >= from && limits.k < to) cap[i] = std::min(cap[i], double(limits.limit));
      }
    std::array<double, kK> span{};  // each interval's arc length
    for (std::size_t i = 0; i < kK; ++i) span[i] = ds * double(at[i + 1] - at[i]);
    const std::size_t first = timings_.size();
    const auto end = append_capped_timing(span, cap, p.acceleration_m_s2, length, timings_);
    // The smoothed timing takes T_s longer; keep it only if it is faster than the flat profile
    // (and if the pool had room for it).
    if (!end || !(*end + smoothing < m.profile.duration())) {
      timings_.truncate(first);
      return std::nullopt;
    }
    const std::size_t count = timings_.size() - first;
    integrate_timing_areas({timings_.begin() + first, count});
    m.first_timing = first;
    m.timing_count = count;
    m.smoothing = smoothing;
    m.profile = JerkLimitedProfile{};
    m.duration_override = *end + smoothing;
    return std::nullopt;
  }

  /// The motion's timing pieces.
  [[nodiscard]] std::span<const TimingPiece> timing(const Motion& m) const noexcept {
    return {timings_.begin() + m.first_timing, m.timing_count};
  }

  /// A move's intermediate servo angles, sampled as densely, must assemble the four-bar.
  [[nodiscard]] static std::optional<Error> check_joint_move(const Motion& m, const Kinematics& arm,
                                                             double distance) noexcept {
    const auto n = std::max<std::size_t>(16, static_cast<std::size_t>(std::ceil(distance / 1e-3)));
    for (std::size_t k = 1; k < n; ++k) {
      const Angles q = interpolate(m.from.angles, m.to_angles, double(k) / double(n));
      auto tool = arm.forward(q.theta1, q.theta2, q.theta3);
      if (!tool) {
        const auto before = interpolate(m.from.angles, m.to_angles, double(k - 1) / double(n));
        return located_on_segment(tool.error(), m.segment,
                                  to_point(arm.forward_joint(before.theta1, before.theta2, before.theta3_0)));
      }
    }
    return std::nullopt;
  }

  /// Servo angles a fraction `f` of the way from `a` to `b` (theta3_0 interpolated too; the caller
  /// recomputes it where it matters).
  static Angles interpolate(const Angles& a, const Angles& b, double f) noexcept {
    const auto mix = [f](Scalar x, Scalar y) { return Scalar(double(x) + f * (double(y) - double(x))); };
    return {mix(a.theta1, b.theta1), mix(a.theta2, b.theta2), mix(a.theta3, b.theta3), mix(a.theta3_0, b.theta3_0)};
  }

  /// The reference `t` seconds into motion `k`.
  [[nodiscard]] Reference motion_at(std::size_t k, double t, const Kinematics& arm) const noexcept {
    const Motion& m = motions_[k];
    Reference r = m.from;
    switch (m.kind) {
      case MotionKind::kDwell: break;
      case MotionKind::kGrip: {
        const double s = m.profile.sample(t).position;
        r.gripper = Scalar(double(m.from.gripper) + (m.to_gripper >= double(m.from.gripper) ? s : -s));
        if (t >= m.duration) r.gripper = Scalar(m.to_gripper);
        break;
      }
      case MotionKind::kJoint: {
        const double d = m.profile.distance();
        const double f = t >= m.duration || !(d > 0.0) ? 1.0 : m.profile.sample(t).position / d;
        r.angles = f >= 1.0 ? m.to_angles : interpolate(m.from.angles, m.to_angles, f);
        auto elbow = arm.elbow_from_servo(r.angles.theta2, r.angles.theta3);
        r.reachable = elbow.has_value();
        if (elbow) r.angles.theta3_0 = elbow.value();
        r.tool = to_point(arm.forward_joint(r.angles.theta1, r.angles.theta2, r.angles.theta3_0));
        break;
      }
      case MotionKind::kCartesian: {
        double s = m.length;
        if (t < m.duration) {
          const double x = m.timing_count > 0 ? 0.0 : m.profile.sample(t).position;
          s = m.timing_count > 0 ? smoothed_arc_length(timing(m), m.length, m.smoothing, t) : x;
        }
        r.tool = path_point(pieces(m), s);
        auto q = arm.inverse(Eigen::Matrix<Scalar, 3, 1>(r.tool.template cast<Scalar>()));
        r.reachable = q.has_value();
        if (q) r.angles = q.value();
        break;
      }
    }
    return r;
  }

  StaticVector<Motion, kMaxPathSegments> motions_;
  StaticVector<PathPiece, 2 * kMaxPathSegments> pieces_;
  StaticVector<TimingPiece, kMaxTimingPieces> timings_;
  Reference start_{};
  Reference end_{};
  double duration_ = 0.0;
};

}  // namespace mobarm::control
