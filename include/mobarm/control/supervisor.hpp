// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The base-then-arm supervisor (docs/model.md section 7, Q5, Q6, section 13).
//
//   driving    the base steers through the waypoints; the arm holds its home pose
//   braking    the last waypoint is accepted; wheel references are 0 until the wheels are still
//   arm        latched once max(|phi_R|, |phi_L|) < wheel_still_rad_s; the wheels stay braked and
//              the joint setpoints step through the arm targets in order
//   recovering (robust mode only) the base was pushed beyond the final radius while at rest; the
//              arm holds its setpoints, the base drives back, brakes, and the arm resumes
//   done       every target reached; setpoints held
//
// The paper's "wheel speeds are 0" is already true at t = 0, hence the latch on "final waypoint
// accepted AND wheels still".  An arm path counts as one target after the others, its setpoint
// moving until the path's time is up (reference_moving).  A target is reached when every |theta*_j - theta_j| <
// joint_tolerance_rad has held for settle_time_s (Q6), or, with the fixed-dwell rule, after
// dwell_s.  Without robust mode a push at rest is ignored: the base stays displaced (the paper's
// reported behaviour).

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>

#include "mobarm/core/error.hpp"
#include "mobarm/core/fields.hpp"
#include "mobarm/core/ticks.hpp"

namespace mobarm::control {

/// The supervisor's modes (see the file's header); the numbers are the `mode` signal's values.
enum class Mode : std::uint8_t { kDriving = 0, kBraking = 1, kArm = 2, kRecovering = 3, kDone = 4 };

/// The modes' names as the signals and Python spell them, in the order of Mode's values.
inline constexpr std::array<const char*, 5> kModeNames{"driving", "braking", "arm", "recovering", "done"};

/// The mode's name ("driving", ...), "?" for a value outside Mode.
[[nodiscard]] constexpr const char* mode_name(Mode m) noexcept {
  const auto i = static_cast<std::size_t>(m);
  return i < kModeNames.size() ? kModeNames[i] : "?";
}

/// When an arm target counts as reached: settled within the joint tolerance for settle_time_s, or after a
/// fixed dwell.
enum class AdvanceRule : std::uint8_t { kSettled, kFixedDwell };
/// The AdvanceRule values' names, in order (the scenario's `supervisor.advance`).
inline constexpr std::array<std::string_view, 2> kAdvanceRuleNames{"settled", "fixed_dwell"};

/// The supervisor's thresholds and rules (the scenario's `supervisor` table).
struct SupervisorParameters {
  double wheel_still_rad_s = 1e-3;                              ///< epsilon_w [rad/s]
  double joint_tolerance_rad = 0.5 * std::numbers::pi / 180.0;  ///< [rad]
  double settle_time_s = 0.1;                                   ///< [s]
  /// when an arm target counts as reached: settled within tolerance, or after a fixed dwell
  AdvanceRule advance = AdvanceRule::kSettled;
  double dwell_s = 1.0;  ///< fixed-dwell rule [s]
  bool robust = false;   ///< re-engage the base after a push at rest

  /// The scenario table these fields are read from.
  static constexpr std::string_view kTable = "supervisor";
  /// Each field's key, unit, range and source (core/fields.hpp).
  template <class Visit>
  static constexpr void fields(Visit visit) noexcept {
    using namespace mobarm::fields;
    visit(positive(
        "wheel_still_rad_s", "rad/s", "epsilon_w of the switch", "model s7",
        [](auto& p) -> auto& { return p.wheel_still_rad_s; }));
    visit(positive(
        "joint_tolerance_rad", "rad", "target reached within", "model Q6: 0.5 deg",
        [](auto& p) -> auto& { return p.joint_tolerance_rad; }));
    visit(non_negative(
        "settle_time_s", "s", "held for", "model Q6: 0.1 s", [](auto& p) -> auto& { return p.settle_time_s; }));
    visit(choice(
        "advance", "settled or fixed_dwell", "model Q6", kAdvanceRuleNames,
        [](auto& p) -> auto& { return p.advance; }));
    visit(positive(
        "dwell_s", "s", "fixed-dwell time", "model Q6 alternative: 1 s", [](auto& p) -> auto& { return p.dwell_s; }));
    visit(flag(
        "robust", "re-engage the base after a push at rest", "model s13", [](auto& p) -> auto& { return p.robust; }));
  }
  /// The first invalid field, named by its key (`supervisor.dwell_s`), or nothing.
  [[nodiscard]] std::optional<Error> validate() const noexcept { return check_declared(*this); }
};

/// What the supervisor reads each tick.
template <typename Scalar>
struct SupervisorInputs {
  bool base_arrived = false;    ///< last waypoint inside its radius
  Scalar peak_wheel_speed = 0;  ///< max(|phi_R|, |phi_L|) [rad/s]
  Scalar distance_to_goal = 0;  ///< [m]
  Scalar goal_radius = 0;       ///< [m]
  Scalar peak_joint_error = 0;  ///< max_j |theta*_j - theta_j| [rad]
  /// the target's setpoint still moves (an arm path under way): it cannot count as reached yet
  bool reference_moving = false;
};

template <typename ScalarT>
/// The base-then-arm supervisor: decides each tick whether the base drives, brakes, or the arm works through
/// its targets (modes in the file's header).
class Supervisor {
 public:
  /// Arithmetic type of the inputs.
  using Scalar = ScalarT;

  /// Validates `p` and `dt` [s] and builds the supervisor for `target_count` arm targets, starting in
  /// driving; the first error otherwise.
  [[nodiscard]] static Expected<Supervisor> create(const SupervisorParameters& p, double dt,
                                                   std::size_t target_count) noexcept {
    Checks checks;
    checks.merge(p.validate()).positive("dt", dt);
    if (checks.failed()) return *checks.result();
    // Counted in 32 bits: a time whose tick count would wrap is refused, not shortened.
    auto settle = ticks_for<std::uint32_t>("supervisor.settle_time_s", p.settle_time_s, dt);
    if (!settle) return settle.error();
    auto dwell = ticks_for<std::uint32_t>("supervisor.dwell_s", p.dwell_s, dt);
    if (!dwell) return dwell.error();
    return Supervisor(p, settle.value(), dwell.value(), target_count);
  }

  /// Advances the state machine by one tick; returns the mode for this tick.
  Mode update(const SupervisorInputs<Scalar>& in) noexcept {
    switch (mode_) {
      case Mode::kDriving:
      case Mode::kRecovering:
        if (in.base_arrived) mode_ = Mode::kBraking;
        break;
      case Mode::kBraking:
        if (in.peak_wheel_speed < wheel_still_) {
          latched_ = true;
          mode_ = target_ < target_count_ ? Mode::kArm : Mode::kDone;
          ticks_in_target_ = ticks_settled_ = 0;
        }
        break;
      case Mode::kArm:
        if (pushed_away(in)) {
          mode_ = Mode::kRecovering;
          break;
        }
        if (in.reference_moving) {
          ticks_in_target_ = ticks_settled_ = 0;
          break;
        }
        ++ticks_in_target_;
        ticks_settled_ = in.peak_joint_error < joint_tolerance_ ? ticks_settled_ + 1 : 0;
        if (advance_ == AdvanceRule::kSettled ? ticks_settled_ >= settle_ticks_ : ticks_in_target_ >= dwell_ticks_) {
          ++target_;
          ticks_in_target_ = ticks_settled_ = 0;
          if (target_ == target_count_) mode_ = Mode::kDone;
        }
        break;
      case Mode::kDone:
        if (pushed_away(in)) mode_ = Mode::kRecovering;
        break;
    }
    return mode_;
  }

  /// The current mode.
  [[nodiscard]] Mode mode() const noexcept { return mode_; }
  /// True once the base -> arm switch has happened (it stays true: the latch).
  [[nodiscard]] bool latched() const noexcept { return latched_; }
  /// Target being worked on (== target count when done).
  [[nodiscard]] std::size_t target_index() const noexcept { return target_; }
  /// epsilon_w: the braking base counts as still below this wheel speed [rad/s].
  [[nodiscard]] Scalar wheel_still() const noexcept { return wheel_still_; }
  /// Whether a push at rest re-engages the base (robust mode).
  [[nodiscard]] bool robust() const noexcept { return robust_; }
  /// True in the modes in which the base controller steers (driving, recovering).
  [[nodiscard]] bool base_should_drive() const noexcept {
    return mode_ == Mode::kDriving || mode_ == Mode::kRecovering;
  }

 private:
  Supervisor(const SupervisorParameters& p, std::uint32_t settle_ticks, std::uint32_t dwell_ticks,
             std::size_t target_count) noexcept
      : wheel_still_(Scalar(p.wheel_still_rad_s)),
        joint_tolerance_(Scalar(p.joint_tolerance_rad)),
        settle_ticks_(settle_ticks),
        dwell_ticks_(dwell_ticks),
        advance_(p.advance),
        robust_(p.robust),
        target_count_(target_count) {}

  [[nodiscard]] bool pushed_away(const SupervisorInputs<Scalar>& in) const noexcept {
    return robust_ && in.distance_to_goal > in.goal_radius;
  }

  Scalar wheel_still_;
  Scalar joint_tolerance_;
  std::uint32_t settle_ticks_;
  std::uint32_t dwell_ticks_;
  AdvanceRule advance_;
  bool robust_;
  std::size_t target_count_;
  Mode mode_ = Mode::kDriving;
  bool latched_ = false;
  std::size_t target_ = 0;
  std::uint32_t ticks_in_target_ = 0;
  std::uint32_t ticks_settled_ = 0;
};

}  // namespace mobarm::control
