// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Counts of the expensive things a run does once (validating its scenario, building its
// controller), for the tests that hold the engines to "once per run".  Compiled in only where
// MOBARM_COUNT_CONSTRUCTIONS is 1 (one test executable, every translation unit of it); elsewhere
// MOBARM_COUNT is nothing, so no build carries process-wide state for it.
#if MOBARM_COUNT_CONSTRUCTIONS
#include <atomic>

namespace mobarm::counters {
/// Scenario::validate() calls.
inline std::atomic<long long> scenario_validations{0};
/// RobotController builds (a MobileManipulator's, a batch lane's), refused ones included.
inline std::atomic<long long> controller_builds{0};
}  // namespace mobarm::counters

/// Counts one `name` (a member of mobarm::counters).
#define MOBARM_COUNT(name) (++::mobarm::counters::name)
#else
/// Counts one `name` (nothing in this build).
#define MOBARM_COUNT(name) ((void)0)
#endif
