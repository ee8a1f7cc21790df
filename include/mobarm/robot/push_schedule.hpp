// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The disturbances of a scenario (docs/model.md, pushes) in time order, as tick indices, so that
// the fixed-step loop and the continuous verification apply the same pushes on the same ticks.

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>

#include "mobarm/core/error.hpp"
#include "mobarm/core/ticks.hpp"
#include "mobarm/robot/scenario.hpp"

namespace mobarm::robot {

template <typename ScalarT>
/// The pushes of a scenario as tick counts, sorted, applied once each as their ticks come.
class PushSchedule {
 public:
  /// Arithmetic type of the displacements.
  using Scalar = ScalarT;

  /// Errors: a push time that is negative, non-finite or beyond 2^53 ticks ("pushes[].time_s").
  [[nodiscard]] static Expected<PushSchedule> create(std::span<const Push> pushes, double dt) noexcept {
    if (pushes.size() > kMaxPushes)
      return Error{ErrorCode::kExceedsCapacity, "pushes", double(pushes.size()), double(kMaxPushes)};
    std::array<Push, kMaxPushes> sorted{};
    std::copy(pushes.begin(), pushes.end(), sorted.begin());
    std::stable_sort(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(pushes.size()),
                     [](const Push& a, const Push& b) { return a.time_s < b.time_s; });
    PushSchedule p;
    p.count_ = pushes.size();
    for (std::size_t i = 0; i < p.count_; ++i) {
      auto tick = ticks_for("pushes[].time_s", sorted[i].time_s, dt);
      if (!tick) return tick.error();
      p.ticks_[i] = tick.value();
      p.dx_[i] = Scalar(sorted[i].dx_m);
      p.dy_[i] = Scalar(sorted[i].dy_m);
    }
    return p;
  }

  /// Calls apply(dx, dy) [m] for every push due at or before `tick` not applied yet.
  template <class Apply>
  bool apply_due(std::int64_t tick, Apply&& apply) noexcept {
    bool any = false;
    for (; next_ < count_ && ticks_[next_] <= tick; ++next_, any = true) apply(dx_[next_], dy_[next_]);
    return any;
  }
  /// Rewinds to the first push (none applied).
  void reset() noexcept { next_ = 0; }
  /// The number of pushes.
  [[nodiscard]] std::size_t size() const noexcept { return count_; }
  /// The tick of the next push not applied yet (the largest int64 when none is left).
  [[nodiscard]] std::int64_t next_tick() const noexcept {
    return next_ < count_ ? ticks_[next_] : std::numeric_limits<std::int64_t>::max();
  }

 private:
  std::array<std::int64_t, kMaxPushes> ticks_{};
  std::array<Scalar, kMaxPushes> dx_{};
  std::array<Scalar, kMaxPushes> dy_{};
  std::size_t count_ = 0;
  std::size_t next_ = 0;
};

}  // namespace mobarm::robot
