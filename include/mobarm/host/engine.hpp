// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// How many robots are stepped: one loop object per robot (exact), or robot::kBatchRobots at a
// time in vector lanes (batched).  Shared by the task environments (host/tasks.hpp) and the run batches
// (host/batch.hpp), and spelled the same in Python.

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace mobarm::host {

/// Ticks between two polls of a long batch's stop request (run_each, TaskBatch::step): about
/// 0.3 ms of one robot, so that Ctrl-C is seen well within a second at any batch size.
inline constexpr std::int64_t kTicksPerStopCheck = 1024;

/// Which engine steps a batch of robots.
enum class Engine : std::uint8_t {
  /// One MobileManipulator per robot: every run is the single robot's, bit for bit.
  kExact,
  /// 16 robots at a time in one robot::BatchedManipulator: their laws and plants in vector
  /// lanes, the discrete logic per robot.  The same trajectories within rounding (fused multiply-adds
  /// at x86-64-v3 and v4, the lanes' sine), so tests bound the difference instead of asking for
  /// bit equality.
  kBatched,
};

/// The engines' names, in the order of Engine.
inline constexpr std::array<std::string_view, 2> kEngineNames{"exact", "batched"};

/// The name of `e` ("exact", "batched").
[[nodiscard]] constexpr std::string_view engine_name(Engine e) noexcept {
  return kEngineNames[static_cast<std::size_t>(e)];
}

/// The engine named `name`, or nothing.
[[nodiscard]] constexpr std::optional<Engine> engine_by_name(std::string_view name) noexcept {
  for (std::size_t i = 0; i < kEngineNames.size(); ++i)
    if (kEngineNames[i] == name) return static_cast<Engine>(i);
  return std::nullopt;
}

}  // namespace mobarm::host
