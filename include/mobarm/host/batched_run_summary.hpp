// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The RunSummary of every robot of a robot::BatchedManipulator, folded in vector lanes after each
// step, so that a batch whose caller wants the summaries and a few records (a sweep, a tuner's
// candidates) neither writes every tick's records nor folds them one robot at a time.
//
// The same fold as RunSummary::operator() on the robot's records, through the same laws
// (RunSummary::fold_peak, fold_closest, fold_discrete, fold_final):
//   every tick, in lanes   the peak wheel voltages and speeds, the closest approach to the arm
//                          target in progress, the ticks spent recovering;
//   updated ticks only     the discrete part (waypoints passed, the modes' first times, which
//                          target is in progress), since the mode, waypoint and target of a record
//                          change only on the ticks its robot's discrete logic runs
//                          (BatchedManipulator::updated_robots);
//   its last tick          the final position, mode and faults, from that tick's record (the
//                          caller has the batch write it).
// A record's wheel speeds are those measured at the start of its tick: tick 0's are folded at
// start(), tick k + 1's after step k (the plants' outputs then), while the robot has a tick k + 1.
// Equal to RunSummary on the same records but for the rounding of the target distances (the
// lanes' fused multiply-adds; tests/host/test_batched_run_summary.cpp).

#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "mobarm/core/lanes.hpp"
#include "mobarm/host/run_summary.hpp"
#include "mobarm/robot/batched/batched_manipulator.hpp"

namespace mobarm::host {

/// Every robot's RunSummary of a BatchedManipulator<double, N> (see the file's header).
template <int N>
class BatchedRunSummary {
 public:
  /// The batch it folds.
  using Batch = robot::BatchedManipulator<double, N>;

  /// Starts folding robot i's ticks into *summaries[i] (which must be prepared for its scenario and
  /// outlive the fold; nullptr: not folded) for the first `ticks[i]` ticks of a batch just reset
  /// at tick 0.
  void start(const Batch& batch, const std::array<RunSummary*, N>& summaries,
             const std::array<std::int64_t, N>& ticks) noexcept {
    summaries_ = summaries;
    dt_ = batch.dt();
    const auto& speed = batch.plant().outputs();
    for (int i = 0; i < N; ++i) {
      tick_[i] = 0;
      ticks_[i] = summaries[i] != nullptr ? static_cast<double>(ticks[i]) : 0.0;
      for (int side = 0; side < 2; ++side) peak_voltage_[side][i] = peak_speed_[side][i] = 0;
      active_[i] = recovering_[i] = recovering_ticks_[i] = 0;
      target_[i] = kNone;
      best_[i] = std::numeric_limits<double>::infinity();
      best_time_[i] = RunSummary::kNever;
      target_x_[i] = target_y_[i] = target_z_[i] = 0;
      if (ticks_[i] > 0) {
        RunSummary::fold_peak(peak_speed_[0][i], speed.wheel_speed_right[i]);
        RunSummary::fold_peak(peak_speed_[1][i], speed.wheel_speed_left[i]);
      }
    }
  }

  /// Folds the tick the batch has just stepped (its scenario level, records written or not) into
  /// the summaries of the robots still running.
  void after_step(const Batch& batch) noexcept {
    for (std::uint64_t bits = batch.updated_robots(); bits != 0; bits &= bits - 1) {
      const int i = std::countr_zero(bits);
      if (tick_[i] < ticks_[i]) discrete(batch.record(i), i);
    }
    lanes::dispatch(batch.plant().instruction_level(), [&]<int kBytes>() MOBARM_INLINE_LAMBDA {
      lanes::for_chunks<lanes::batch_width<double>(kBytes, N), N>(
          [&]<int W>(int i) MOBARM_INLINE_LAMBDA { continuous<W>(batch, i); });
    });
  }

  /// Completes robot i's summary; precondition: after_step() of its last tick, whose record the
  /// batch wrote.
  void finish(const Batch& batch, int i) noexcept {
    RunSummary& s = *summaries_[i];
    leave_target(s, i);
    for (int side = 0; side < 2; ++side) {
      s.peak_voltage_v[side] = peak_voltage_[side][i];
      s.peak_wheel_speed_rad_s[side] = peak_speed_[side][i];
    }
    s.recovering_ticks = static_cast<std::size_t>(recovering_ticks_[i]);
    s.fold_final(batch.record(i));
  }

 private:
  static constexpr int kNone = -1;  // no target in progress
  using Lane = std::array<double, N>;

  /// Robot i's discrete fields of this tick's record.
  void discrete(const robot::Signals<double>& r, int i) noexcept {
    RunSummary& s = *summaries_[i];
    s.fold_discrete(tick_[i] * dt_, r.mode, r.waypoint);
    recovering_[i] = r.mode == control::Mode::kRecovering ? 1.0 : 0.0;
    const robot::ArmTarget* t = s.active_target(r.mode, r.target);
    const int target = t != nullptr ? int(r.target) : kNone;
    if (target == target_[i]) return;
    leave_target(s, i);
    target_[i] = target;
    if (t == nullptr) return;
    // Its closest approach so far (a target may be taken up again, as RunSummary keeps it).
    active_[i] = 1;
    best_[i] = s.target_error_m[std::size_t(target)];
    best_time_[i] = s.target_reached_s[std::size_t(target)];
    target_x_[i] = t->x, target_y_[i] = t->y, target_z_[i] = t->z;
  }

  /// The closest approach to robot i's target in progress into its summary, the target left.
  void leave_target(RunSummary& s, int i) noexcept {
    if (target_[i] == kNone) return;
    s.target_error_m[std::size_t(target_[i])] = best_[i];
    s.target_reached_s[std::size_t(target_[i])] = best_time_[i];
    active_[i] = 0;
    target_[i] = kNone;
  }

  /// Robots i .. i + W - 1's peaks, closest approaches and recovering ticks of this tick.
  template <int W>
  [[gnu::always_inline]] void continuous(const Batch& batch, int i) noexcept {
    using L = lanes::Lanes<double, W>;
    using V = typename L::Vector;
    const auto column = [&](const auto& lane) MOBARM_INLINE_LAMBDA { return L::load(lane.data() + i); };
    const V tick = column(tick_), ticks = column(ticks_), zero = L::splat(0);
    const auto live = tick < ticks;
    const auto& in = batch.plant().applied_inputs();
    const auto fold = [&](Lane& peak, const V& value, const auto& where) MOBARM_INLINE_LAMBDA {
      V p = column(peak);
      RunSummary::fold_peak(p, L::select(where, value, zero));
      L::store(peak.data() + i, p);
    };
    fold(peak_voltage_[0], column(in.voltage_right), live);
    fold(peak_voltage_[1], column(in.voltage_left), live);
    // The speeds the next tick's record measures, where the robot has a next tick.
    const auto& out = batch.plant().outputs();
    const auto next = tick + L::splat(1) < ticks;
    fold(peak_speed_[0], column(out.wheel_speed_right), next);
    fold(peak_speed_[1], column(out.wheel_speed_left), next);
    L::store(recovering_ticks_.data() + i, column(recovering_ticks_) + L::select(live, column(recovering_), zero));
    const auto active = L::both(live, column(active_) != 0);
    if (L::any(active)) [[unlikely]] {
      const auto& t = batch.tool_points();
      const V d = lanes::norm_of<V>(L::load(t.tool_column(0).data() + i) - column(target_x_),
                                    L::load(t.tool_column(1).data() + i) - column(target_y_),
                                    L::load(t.tool_column(2).data() + i) - column(target_z_));
      V best = column(best_), best_time = column(best_time_);
      RunSummary::fold_closest(best, best_time, d, tick * L::splat(dt_), active);
      L::store(best_.data() + i, best);
      L::store(best_time_.data() + i, best_time);
    }
    L::store(tick_.data() + i, tick + L::splat(1));
  }

  std::array<RunSummary*, N> summaries_{};
  double dt_ = 0;
  std::array<int, N> target_{};  // the target in progress (kNone: none)
  // One lane per robot: its ticks folded and to fold, the peaks, the target in progress and its
  // closest approach so far, whether it recovers and for how many ticks it has.
  alignas(lanes::kColumnBytes) Lane tick_{};
  alignas(lanes::kColumnBytes) Lane ticks_{};
  alignas(lanes::kColumnBytes) std::array<Lane, 2> peak_voltage_{};
  alignas(lanes::kColumnBytes) std::array<Lane, 2> peak_speed_{};
  alignas(lanes::kColumnBytes) Lane active_{};
  alignas(lanes::kColumnBytes) Lane best_{};
  alignas(lanes::kColumnBytes) Lane best_time_{};
  alignas(lanes::kColumnBytes) Lane target_x_{};
  alignas(lanes::kColumnBytes) Lane target_y_{};
  alignas(lanes::kColumnBytes) Lane target_z_{};
  alignas(lanes::kColumnBytes) Lane recovering_{};
  alignas(lanes::kColumnBytes) Lane recovering_ticks_{};
};

}  // namespace mobarm::host
