// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The tool point in the world frame: the arm frame's point carried by the base pose and the arm's
// mount on the base (docs/model.md section 2), for one robot or a vector of robots' lanes.

#include <Eigen/Core>
#include <array>

#include "mobarm/core/lanes.hpp"
#include "mobarm/kinematics/diff_drive.hpp"

namespace mobarm::kinematics {

/// A point in three axes [m], one robot's Scalar or a vector of robots' lanes.
template <typename V>
using Point3 = std::array<V, 3>;

/// tool_point_in_world() below with the heading's sine and cosine given (a caller that keeps them).
template <typename V>
[[nodiscard, gnu::always_inline]] inline Point3<V> tool_point_in_world(const V& x, const V& y, const V& sin_theta,
                                                                       const V& cos_theta, const Point3<V>& mount,
                                                                       const Point3<V>& tool) noexcept {
  const V px = mount[0] + tool[0], py = mount[1] + tool[1];
  return {x + (cos_theta * px - sin_theta * py), y + (sin_theta * px + cos_theta * py), mount[2] + tool[2]};
}

/// Tool point in the world: p_world = [x, y, 0] + Rz(theta) (p_mount + p_T)  (docs/model.md
/// section 2), for the base at (x, y, theta); one robot's Scalar or a vector of robots' lanes.
template <typename V>
[[nodiscard, gnu::always_inline]] inline Point3<V> tool_point_in_world(const V& x, const V& y, const V& theta,
                                                                       const Point3<V>& mount,
                                                                       const Point3<V>& tool) noexcept {
  V s, c;
  lanes::sincos<V>(theta, s, c);
  return tool_point_in_world(x, y, s, c, mount, tool);
}

/// tool_point_in_world() of one robot in Eigen's vectors.
template <typename Scalar>
[[nodiscard]] Eigen::Matrix<Scalar, 3, 1> tool_in_world(const Pose<Scalar>& base,
                                                        const Eigen::Matrix<Scalar, 3, 1>& mount,
                                                        const Eigen::Matrix<Scalar, 3, 1>& tool) noexcept {
  const auto p = tool_point_in_world<Scalar>(base.x, base.y, base.theta, {mount.x(), mount.y(), mount.z()},
                                             {tool.x(), tool.y(), tool.z()});
  return {p[0], p[1], p[2]};
}

}  // namespace mobarm::kinematics
