// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// N robots' push schedules (robot/push_schedule.hpp), each on its own clock within the batch's:
// robot i's tick k is batch step start[i] + k.  Pushes are rare, so one compare per step decides
// that none is due.  Every call is noexcept and allocates nothing.
#include <algorithm>
#include <array>
#include <cstdint>
#include <limits>

#include "mobarm/robot/push_schedule.hpp"

namespace mobarm::robot {

/// N robots' push schedules (see the file's header).
template <typename Scalar, int N>
class BatchedPushes {
 public:
  /// Robot `i`'s schedule.
  void set(int i, const PushSchedule<Scalar>& schedule) noexcept { schedules_[i] = schedule; }

  /// Robot `i` from the start of its schedule, its tick 0 at batch step `start`; the pushes due
  /// before its tick `tick` (taken as done) are applied now through `push(i, dx, dy)`.
  template <class Push>
  void reset(int i, std::int64_t start, std::int64_t tick, Push&& push) noexcept {
    schedules_[i].reset();
    if (tick > 0) schedules_[i].apply_due(tick - 1, [&](Scalar dx, Scalar dy) { push(i, dx, dy); });
    schedule(i, start);
  }

  /// Applies through `push(i, dx, dy)` the pushes due at batch step `step`, each robot's tick 0
  /// at `start[i]`.  Applying again at the same step applies nothing twice.
  template <class Push>
  void apply_due(std::int64_t step, const std::array<std::int64_t, N>& start, Push&& push) noexcept {
    if (step < next_due_) return;
    for (int i = 0; i < N; ++i) {
      if (due_[i] > step) continue;
      schedules_[i].apply_due(step - start[i], [&](Scalar dx, Scalar dy) { push(i, dx, dy); });
      schedule(i, start[i]);
    }
  }

 private:
  /// Robot i's next push as a batch step.
  void schedule(int i, std::int64_t start) noexcept {
    const std::int64_t next = schedules_[i].next_tick();
    due_[i] = next == std::numeric_limits<std::int64_t>::max() ? next : start + next;
    next_due_ = *std::min_element(due_.begin(), due_.end());
  }

  std::array<PushSchedule<Scalar>, N> schedules_{};
  std::array<std::int64_t, N> due_{};
  std::int64_t next_due_ = std::numeric_limits<std::int64_t>::max();
};

}  // namespace mobarm::robot
