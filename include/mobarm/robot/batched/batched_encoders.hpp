// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// N robots' wheel encoders (robot/encoder.hpp: two per robot), with their speed estimates in
// lanes for the batched wheel laws that read them (sensors.wheel_feedback = "encoder").  Most
// ticks cross no edge and take no sample (Encoder::QuietWindow): those are taken in lanes and
// handed to the encoder when it next counts (Encoder::pass_quiet), so that only a tick that counts
// an edge or samples the speed runs Encoder::update, in scalar code.  A robot's encoders are
// updated each step only where something reads them (its laws, or a caller recording the
// counts).  Every call is noexcept and allocates nothing.
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>
#include <optional>
#include <utility>

#include "mobarm/core/lanes.hpp"
#include "mobarm/robot/encoder.hpp"

namespace mobarm::robot {

/// N robots' wheel encoders (see the file's header).
template <typename ScalarT, int N>
class BatchedEncoders {
 public:
  /// Arithmetic type.
  using Scalar = ScalarT;
  /// One value per robot.
  using Lane = Eigen::Array<Scalar, N, 1>;

  /// Robot `i`'s encoders (both wheels the same), whether its wheel laws read them (`feedback`)
  /// and whether they are updated each step (`updated`: implied by `feedback`).
  void configure(int i, const Encoder<Scalar>& encoder, bool feedback, bool updated) noexcept {
    encoders_[i] = {encoder, encoder};
    feedback_[i] = feedback ? Scalar(1) : Scalar(0);
    updated_[i] = feedback || updated;
    updated_bits_ = (updated_bits_ & ~(std::uint64_t(1) << i)) | (std::uint64_t(updated_[i]) << i);
    any_updated_ = std::any_of(updated_.begin(), updated_.end(), [](bool u) { return u; });
  }

  /// Robot `i`'s encoders at rest, `ticks` ticks at rest taken as done (their edge timers ran).
  void reset(int i, std::int64_t ticks) noexcept {
    for (int side = 0; side < 2; ++side) {
      auto& e = encoders_[i][side];
      e->reset();
      if (updated_[i])
        for (std::int64_t t = 0; t < ticks; ++t) e->update(Scalar(0), Scalar(0));
      resume(i, side);
    }
    estimate_[0][i] = encoders_[i][0]->speed();
    estimate_[1][i] = encoders_[i][1]->speed();
  }

  /// After a plant step, in lanes, the encoders of robots i .. i + W - 1 from their new wheel angles
  /// (`wheel_angle[side]`) and the voltages just applied: a quiet tick is noted; any other is left
  /// for update_counting().
  template <int W>
  [[gnu::always_inline]] void update_quiet(int i, const std::array<Lane, 2>& wheel_angle, const Lane& voltage_right,
                                           const Lane& voltage_left) noexcept {
    using L = lanes::Lanes<Scalar, W>;
    using V = typename L::Vector;
    const std::array<const Lane*, 2> voltage{&voltage_right, &voltage_left};
    for (int side = 0; side < 2; ++side) {
      Window& w = window_[side];
      const V angle = L::load(wheel_angle[side].data() + i);
      const V left = L::load(w.quiet_ticks.data() + i);
      const auto quiet =
          L::both(Encoder<Scalar>::template within_edge<V>(angle, L::load(w.edges_per_radian.data() + i),
                                                           L::load(w.lower.data() + i), L::load(w.upper.data() + i)),
                  left >= Scalar(1));
      const V u = L::load(voltage[side]->data() + i);
      const V direction = L::load(w.direction.data() + i);
      L::store(
          w.direction.data() + i,
          L::select(quiet, L::select(u > Scalar(0), L::splat(1), L::select(u < Scalar(0), L::splat(-1), direction)),
                    direction));
      L::store(w.quiet_ticks.data() + i, L::select(quiet, left - Scalar(1), left));
      L::store(w.last_angle.data() + i, L::select(quiet, angle, L::load(w.last_angle.data() + i)));
      // The robots whose tick counts, as bits: update_counting() visits only those.
      if (!L::all(quiet)) [[unlikely]]
        for (int k = 0; k < W; ++k) counting_[side] |= std::uint64_t(!lanes::lane_true(quiet, k)) << (i + k);
    }
  }

  /// After update_quiet() of every robot: the ticks that count an edge or sample the speed, each
  /// through Encoder::update with the quiet ticks before it handed over first.
  void update_counting(const std::array<Lane, 2>& wheel_angle, const Lane& voltage_right,
                       const Lane& voltage_left) noexcept {
    ++ticks_;
    for (int side = 0; side < 2; ++side) {
      const std::uint64_t counting = std::exchange(counting_[side], 0) & updated_bits_;
      counted_ |= counting;
      for (std::uint64_t bits = counting; bits != 0; bits &= bits - 1) {
        const int i = std::countr_zero(bits);
        Window& w = window_[side];
        auto& e = *encoders_[i][side];
        e.pass_quiet(ticks_ - 1 - synced_[i][side], w.last_angle[i], int(w.direction[i]));
        e.update(wheel_angle[side][i], side == 0 ? voltage_right[i] : voltage_left[i]);
        estimate_[side][i] = e.speed();
        resume(i, side);
      }
    }
  }

  /// The robots whose count or speed estimate may have changed since the last call, as bits (robot
  /// i: bit i), cleared: a caller that copies them into records copies only those.
  [[nodiscard]] std::uint64_t take_counted() noexcept { return std::exchange(counted_, 0); }
  /// Robot `i`'s encoder of `side` (0 right, 1 left).
  [[nodiscard]] const Encoder<Scalar>& encoder(int i, int side) const noexcept { return *encoders_[i][side]; }
  /// Whether any robot's encoders are updated each step.
  [[nodiscard]] bool any_updated() const noexcept { return any_updated_; }
  /// Whether robot `i`'s encoders are updated each step.
  [[nodiscard]] bool updated(int i) const noexcept { return updated_[i]; }
  /// Whether robot `i`'s wheel laws read its encoders' estimates.
  [[nodiscard]] bool feedback(int i) const noexcept { return feedback_[i] != Scalar(0); }
  /// 1 where a robot's wheel laws read its encoders, else 0 (a lane the laws load as a mask).
  [[nodiscard]] const Lane& feedback_lane() const noexcept { return feedback_; }
  /// The speed estimates of `side` [rad/s], one lane per robot.
  [[nodiscard]] const Lane& estimate(int side) const noexcept { return estimate_[side]; }

 private:
  /// Robot i's encoder of `side` now counted to the batch's tick: its window in the columns.
  void resume(int i, int side) noexcept {
    const auto now = encoders_[i][side]->quiet_window();
    Window& w = window_[side];
    w.lower[i] = now.lower, w.upper[i] = now.upper, w.edges_per_radian[i] = now.edges_per_radian;
    // A run of quiet ticks is counted in Scalar: bounded where a float would stop counting exactly.
    w.quiet_ticks[i] = Scalar(std::min<std::int64_t>(now.quiet_ticks, kMaxQuietTicks));
    w.direction[i] = 0;
    synced_[i][side] = ticks_;
  }

  static constexpr std::int64_t kMaxQuietTicks = 1 << 20;

  /// Each side's quiet windows and what the quiet ticks since the last count left, one lane per robot.
  struct Window {
    alignas(lanes::kColumnBytes) Lane lower = Lane::Zero();
    alignas(lanes::kColumnBytes) Lane upper = Lane::Zero();
    alignas(lanes::kColumnBytes) Lane edges_per_radian = Lane::Zero();
    alignas(lanes::kColumnBytes) Lane quiet_ticks = Lane::Zero();  // still quiet before the sample
    alignas(lanes::kColumnBytes) Lane direction = Lane::Zero();    // last voltage sign over them (0: none)
    alignas(lanes::kColumnBytes) Lane last_angle = Lane::Zero();   // the wheel at the last of them
  };
  static_assert(N <= 64, "a batch's counting robots are bits of one word");

  std::array<std::array<std::optional<Encoder<Scalar>>, 2>, N> encoders_{};
  std::array<Window, 2> window_{};
  std::array<std::array<std::int64_t, 2>, N> synced_{};  // the batch's tick each encoder is counted to
  std::int64_t ticks_ = 0;                               // update_counting() calls since construction
  std::array<bool, N> updated_{};
  std::uint64_t updated_bits_ = 0;           // updated_ as bits
  std::array<std::uint64_t, 2> counting_{};  // per side, the robots whose tick counts (update_quiet())
  std::uint64_t counted_ = 0;                // the robots updated by a counting tick (take_counted())
  bool any_updated_ = false;
  alignas(lanes::kColumnBytes) Lane feedback_ = Lane::Zero();
  alignas(lanes::kColumnBytes) std::array<Lane, 2> estimate_{Lane::Zero(), Lane::Zero()};
};

}  // namespace mobarm::robot
