// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// N robots' wheel encoders (robot/encoder.hpp: two per robot), with their speed estimates in
// lanes for the batched wheel laws that read them (sensors.wheel_feedback = "encoder").  The
// encoders count edges and branch, so each is updated in scalar code; a robot's are updated each
// step only where something reads them (its laws, or a caller recording the counts).  Every call
// is noexcept and allocates nothing.
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cstdint>
#include <optional>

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
    any_updated_ = std::any_of(updated_.begin(), updated_.end(), [](bool u) { return u; });
  }

  /// Robot `i`'s encoders at rest, `ticks` ticks at rest taken as done (their edge timers ran).
  void reset(int i, std::int64_t ticks) noexcept {
    for (auto& e : encoders_[i]) {
      e->reset();
      if (updated_[i])
        for (std::int64_t t = 0; t < ticks; ++t) e->update(Scalar(0), Scalar(0));
    }
    estimate_[0][i] = encoders_[i][0]->speed();
    estimate_[1][i] = encoders_[i][1]->speed();
  }

  /// After a plant step: every updated robot's encoders from its new wheel angles
  /// (`wheel_angle[side]`, lanes) and the voltages just applied (`voltage_right`, `voltage_left`).
  void update(const std::array<Lane, 2>& wheel_angle, const Lane& voltage_right, const Lane& voltage_left) noexcept {
    if (!any_updated_) return;
    for (int i = 0; i < N; ++i) {
      if (!updated_[i]) continue;
      encoders_[i][0]->update(wheel_angle[0][i], voltage_right[i]);
      encoders_[i][1]->update(wheel_angle[1][i], voltage_left[i]);
      estimate_[0][i] = encoders_[i][0]->speed();
      estimate_[1][i] = encoders_[i][1]->speed();
    }
  }

  /// Robot `i`'s encoder of `side` (0 right, 1 left).
  [[nodiscard]] const Encoder<Scalar>& encoder(int i, int side) const noexcept { return *encoders_[i][side]; }
  /// Whether robot `i`'s encoders are updated each step.
  [[nodiscard]] bool updated(int i) const noexcept { return updated_[i]; }
  /// Whether robot `i`'s wheel laws read its encoders' estimates.
  [[nodiscard]] bool feedback(int i) const noexcept { return feedback_[i] != Scalar(0); }
  /// 1 where a robot's wheel laws read its encoders, else 0 (a lane the laws load as a mask).
  [[nodiscard]] const Lane& feedback_lane() const noexcept { return feedback_; }
  /// The speed estimates of `side` [rad/s], one lane per robot.
  [[nodiscard]] const Lane& estimate(int side) const noexcept { return estimate_[side]; }

 private:
  std::array<std::array<std::optional<Encoder<Scalar>>, 2>, N> encoders_{};
  std::array<bool, N> updated_{};
  bool any_updated_ = false;
  alignas(lanes::kColumnBytes) Lane feedback_ = Lane::Zero();
  alignas(lanes::kColumnBytes) std::array<Lane, 2> estimate_{Lane::Zero(), Lane::Zero()};
};

}  // namespace mobarm::robot
