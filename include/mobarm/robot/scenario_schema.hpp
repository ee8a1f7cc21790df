// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Every scenario field: the scalar ones composed from the declarations beside each parameters struct
// (core/fields.hpp: `fields()` and `kTable`), the lists declared here.  The TOML loader
// (host/scenario_file.hpp), the `params` listings of the demo and of Python, the Python bindings
// (dicts in both directions) and the FMU all iterate over kScenarioFields and kScenarioLists;
// nothing else names a field.
//
// Ranges are checked when a value is set from a file, a --set or a dict (the error names the key),
// and again by Scenario::validate(), which adds each struct's cross-field rules (a four-bar that
// can close, ordered servo ranges); create() adds the targets' reachability.
// Firmware-safe: constexpr data and noexcept accessors, no allocation.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string_view>
#include <type_traits>

#include "mobarm/core/error.hpp"
#include "mobarm/robot/scenario.hpp"
#include "mobarm/robot/scenario_field.hpp"

namespace mobarm::robot {

/// Every scalar scenario field, composed from the declarations beside each parameters struct: what the
/// TOML loader, the CLI, Python and the FMU read and write.
inline constexpr const auto& kScenarioFields = declared_fields<Scenario>;

/// The list fields: waypoints, arm targets, the arm path, pushes.
inline constexpr std::array<ScenarioList, 4> kScenarioLists{{
    {"waypoints", "m", "rows (x, y) in the world; the first is the start", "Table 3", 2, false, control::kMaxWaypoints,
     [](const Scenario& s) noexcept { return s.waypoints.size(); },
     [](const Scenario& s, std::size_t i, double* out) noexcept {
       out[0] = s.waypoints[i].x;
       out[1] = s.waypoints[i].y;
     },
     [](Scenario& s) noexcept { s.waypoints.clear(); },
     [](Scenario& s, const double* r) noexcept {
       s.waypoints.push_back({r[0], r[1]});
     }},
    {"arm_targets", "m, rad", "rows (x, y, z[, gripper]) in the arm frame; visited in order after the switch",
     "Table 3", 4, true, kMaxArmTargets, [](const Scenario& s) noexcept { return s.arm_targets.size(); },
     [](const Scenario& s, std::size_t i, double* out) noexcept {
       const auto& t = s.arm_targets[i];
       out[0] = t.x, out[1] = t.y, out[2] = t.z, out[3] = t.gripper_rad;
     },
     [](Scenario& s) noexcept { s.arm_targets.clear(); },
     [](Scenario& s, const double* r) noexcept {
       s.arm_targets.push_back({r[0], r[1], r[2], r[3]});
     }},
    {"arm_path", "m, s, rad",
     "rows (kind, numbers...) in path.frame: move, line, arc, arc_centre, via, dwell, grip, grip_width; after the "
     "targets",
     "model s15", kMaxListWidth, false, control::kMaxPathSegments,
     [](const Scenario& s) noexcept { return s.arm_path.size(); },
     [](const Scenario& s, std::size_t i, double* out) noexcept {
       const auto& seg = s.arm_path[i];
       const std::size_t n = control::kPathSegmentKinds[static_cast<std::size_t>(seg.kind)].values;
       out[0] = double(static_cast<std::size_t>(seg.kind));
       for (std::size_t j = 0; j < seg.values.size(); ++j)
         out[1 + j] = j < n ? seg.values[j] : std::numeric_limits<double>::quiet_NaN();
     },
     [](Scenario& s) noexcept { s.arm_path.clear(); },
     [](Scenario& s, const double* r) noexcept {
       control::PathSegment seg;
       seg.kind = static_cast<control::PathSegmentKind>(static_cast<std::uint8_t>(r[0]));
       const std::size_t n = control::kPathSegmentKinds[static_cast<std::size_t>(seg.kind)].values;
       for (std::size_t j = 0; j < n; ++j) seg.values[j] = r[1 + j];
       s.arm_path.push_back(seg);
     },
     control::kPathSegmentKinds},
    {"pushes", "s, m, m", "rows (time, dx, dy): the base displaced in the world frame", "model Q7", 3, false,
     kMaxPushes, [](const Scenario& s) noexcept { return s.pushes.size(); },
     [](const Scenario& s, std::size_t i, double* out) noexcept {
       out[0] = s.pushes[i].time_s, out[1] = s.pushes[i].dx_m, out[2] = s.pushes[i].dy_m;
     },
     [](Scenario& s) noexcept { s.pushes.clear(); },
     [](Scenario& s, const double* r) noexcept {
       s.pushes.push_back({r[0], r[1], r[2]});
     }},
}};

/// The field named `key`, or nullptr.
[[nodiscard]] constexpr const ScenarioField* find_field(std::string_view key) noexcept {
  return find_declared<Scenario>(key);
}
/// The list field `key` ("waypoints", "arm_targets", "arm_path", "pushes"), or nullptr.
[[nodiscard]] constexpr const ScenarioList* find_list(std::string_view key) noexcept {
  for (const auto& l : kScenarioLists)
    if (l.key == key) return &l;
  return nullptr;
}

}  // namespace mobarm::robot
