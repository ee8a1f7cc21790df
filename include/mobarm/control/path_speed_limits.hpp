// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The speed limits along one Cartesian motion of the arm's path (control/arm_path.hpp's time
// scaling), sample interval after sample interval: the tool's speed limit, every servo's
// (omega_max / max_j |dtheta_j/ds|, from the IK at the interval's end against the one before) and,
// on an arc, the centripetal one (v <= sqrt(A R)).  Streamed rather than held: up to 4,000 of them
// would take 16 KB of stack, more than a board's start-up has.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <optional>
#include <span>

#include "mobarm/control/path_pieces.hpp"
#include "mobarm/control/path_segments.hpp"
#include "mobarm/core/error.hpp"
#include "mobarm/kinematics/arm.hpp"

namespace mobarm::control {

/// The speed limits of a motion's sample intervals, one after the other (see the file's header);
/// `error` where the IK fails, located at the segment and point.
template <typename Kinematics>
class PathSpeedLimits {
 public:
  /// The arm's angles.
  using Angles = typename Kinematics::Angles;

  /// The `n` intervals of `ds` [m] along the motion's `pieces` (`length` [m] in all), from the
  /// servo angles `start`, under the limits `p`; the first interval is evaluated.
  PathSpeedLimits(std::span<const PathPiece> pieces, double length, const Angles& start, const PathParameters& p,
                  const Kinematics& arm, std::size_t n, double ds) noexcept
      : pieces_(pieces), length_(length), start_(start), p_(p), arm_(arm), n_(n), ds_(ds) {
    restart();
  }
  /// Back to the first interval.
  void restart() noexcept {
    k = 0;
    previous_ = start_;
    error.reset();
    evaluate();
  }
  /// On to the next interval.
  void next() noexcept {
    ++k;
    if (k < n_) evaluate();
  }
  std::size_t k = 0;           ///< the interval
  double v = 0.0;              ///< its limit [m/s]
  float limit = 0.0f;          ///< v rounded down to a float: the curve stays below the double limit
  std::optional<Error> error;  ///< the IK's failure at the interval's end

 private:
  static auto servo(const Angles& q, int j) noexcept { return j == 0 ? q.theta1 : j == 1 ? q.theta2 : q.theta3; }

  void evaluate() noexcept {
    const double s1 = length_ * double(k + 1) / double(n_);
    const PathPiece& piece = path_piece_at(pieces_, s1);
    const Eigen::Vector3d x = piece.point(s1 - piece.s0);
    using Vector3 = Eigen::Matrix<typename Kinematics::Scalar, 3, 1>;
    auto q = arm_.inverse(Vector3(x.template cast<typename Kinematics::Scalar>()));
    if (!q) {
      error = located_on_segment(q.error(), piece.segment, x);
      return;
    }
    double rate = 0.0;  // max_j |dtheta_j/ds| [rad/m]
    for (int j = 0; j < kinematics::kArmServos; ++j)
      rate = std::max(rate, std::abs(double(servo(q.value(), j) - servo(previous_, j))) / ds_);
    previous_ = q.value();
    v = p_.speed_m_s;
    if (rate > 0.0) v = std::min(v, p_.joint_speed_rad_s / rate);
    if (piece.radius > 0.0) v = std::min(v, std::sqrt(p_.acceleration_m_s2 * piece.radius));
    limit = std::nextafter(static_cast<float>(v), 0.0f);
  }

  std::span<const PathPiece> pieces_;
  double length_;
  Angles start_;
  const PathParameters& p_;
  const Kinematics& arm_;
  std::size_t n_;
  double ds_;
  Angles previous_{};
};

}  // namespace mobarm::control
