// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// A slotted-disk wheel encoder (the paper's robot reads two optical slot sensors with 20-slot disks)
// and the speed estimates a firmware makes from it (docs/model.md, "Encoder feedback").
//
// The count is a function of the continuous wheel angle, never an accumulated rate, so it cannot
// drift or skip an edge however many edges pass in one tick:
//
//   index(phi) = floor(phi E / 2 pi),   E = slots * edges_per_slot edges per revolution
//   quadrature (two channels): count = index(phi), the direction is seen by the sensor;
//   single channel: count += s |index(phi_k) - index(phi_{k-1})|, s the sign of the wheel voltage
//     applied over the tick (the last non-zero one; +1 before any): a slot sensor cannot see the
//     direction, so the firmware takes it from its own command, and counts wrongly while the wheel
//     still turns against a reversed command.
//
// Two speed estimates, refreshed every sample period Ts (a whole number of ticks) and held between:
//   counts per sample   (count_k - count_{k-Ts}) 2 pi / (E Ts): steps of exactly 2 pi / (E Ts);
//   edge timing         the edge times are stamped by a timer of resolution r (the edge's instant
//                       is interpolated within its tick, then floored to the timer), and the speed is
//                       the edges between the last two stamps over their time.  No edge for
//                       `timeout_s`: zero.  The estimate never exceeds one edge over the time since
//                       the last edge (a wheel that stops is seen slowing down, not held at speed).
//
// Errors (create): "sensors.encoder.slots" and "sensors.encoder.edges_per_slot" (1 or 2 for one channel, 1, 2 or 4
// in quadrature), "sensors.encoder.sample_period_s" not a whole number of ticks, "sensors.encoder.timer_resolution_s",
// "sensors.encoder.timeout_s".  Firmware-safe: noexcept, no allocation.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>

#include "mobarm/core/error.hpp"
#include "mobarm/core/fields.hpp"
#include "mobarm/core/lanes.hpp"
#include "mobarm/core/ticks.hpp"

namespace mobarm::robot {

/// One channel, or two in quadrature (which also counts direction).
enum class EncoderChannels : std::uint8_t { kSingle, kQuadrature };
/// The EncoderChannels values' names, in order.
inline constexpr std::array<std::string_view, 2> kEncoderChannelsNames{"single", "quadrature"};
/// How speed is estimated from the edges: counts per sample period, or the time between edges.
enum class SpeedEstimator : std::uint8_t { kCountsPerSample, kEdgeTiming };
/// The SpeedEstimator values' names, in order.
inline constexpr std::array<std::string_view, 2> kSpeedEstimatorNames{"counts_per_sample", "edge_timing"};

/// A wheel encoder's disk, channels and speed estimator (the scenario's `sensors.encoder` table).
struct EncoderParameters {
  int slots = 20;                                       ///< slots per revolution of the disk
  EncoderChannels channels = EncoderChannels::kSingle;  ///< one channel or two in quadrature
  /// Edges counted per slot: 1 (one edge of each slot) or 2 (both) on one channel; 1, 2 or 4 in quadrature.
  int edges_per_slot = 2;
  /// counts per sample period, or the time between edges
  SpeedEstimator estimator = SpeedEstimator::kCountsPerSample;
  double sample_period_s = 0.01;     ///< Ts of the speed estimate [s], a whole number of ticks
  double timer_resolution_s = 4e-6;  ///< edge-timing clock (an Arduino Uno's micros() ticks by 4 us) [s]
  double timeout_s = 0.1;            ///< edge timing: no edge for this long reads as standstill [s]

  /// The most slots accepted (keeps slots x 4 and the counts of any run far inside int64).
  static constexpr int kMaxSlots = 1 << 20;  // keeps slots * 4 and the counts of any run far inside int64

  /// The scenario table these fields are read from (under `sensors`).
  static constexpr std::string_view kTable = "encoder";
  /// Each field's key, unit, range and source (core/fields.hpp).
  template <class Visit>
  static constexpr void fields(Visit visit) noexcept {
    using namespace mobarm::fields;
    visit(integer(
        "slots", "1", "slots per revolution of the encoder disk", "paper s3: 20", 1, kMaxSlots,
        [](auto& p) -> auto& { return p.slots; }));
    visit(choice(
        "channels", "single (direction from the voltage sign) or quadrature", "model s14", kEncoderChannelsNames,
        [](auto& p) -> auto& { return p.channels; }));
    visit(integer(
        "edges_per_slot", "1", "edges counted per slot (single: 1, 2; quadrature: 1, 2, 4)", "model s14", 1, 4,
        [](auto& p) -> auto& { return p.edges_per_slot; }));
    visit(choice(
        "estimator", "speed from counts_per_sample or edge_timing", "model s14", kSpeedEstimatorNames,
        [](auto& p) -> auto& { return p.estimator; }));
    visit(positive(
        "sample_period_s", "s", "speed estimate period (whole ticks)", "model s14",
        [](auto& p) -> auto& { return p.sample_period_s; }));
    visit(positive(
        "timer_resolution_s", "s", "edge-timing clock resolution", "model s14 (Uno micros(): 4 us)",
        [](auto& p) -> auto& { return p.timer_resolution_s; }));
    visit(positive(
        "timeout_s", "s", "edge timing: no edge this long reads as zero speed", "model s14",
        [](auto& p) -> auto& { return p.timeout_s; }));
  }
  /// What a range cannot say: the edges a channel setting can count.
  [[nodiscard]] std::optional<Error> check_relations() const noexcept {
    const bool quadrature = channels == EncoderChannels::kQuadrature;
    if (edges_per_slot == 1 || edges_per_slot == 2 || (quadrature && edges_per_slot == 4)) return std::nullopt;
    return Error{ErrorCode::kOutOfRange,
                 quadrature ? "edges_per_slot (quadrature: 1, 2 or 4)" : "edges_per_slot (one channel: 1 or 2)",
                 double(edges_per_slot), 1.0, quadrature ? 4.0 : 2.0};
  }
  /// The first invalid field, named by its key (`encoder.slots`), or nothing.
  [[nodiscard]] std::optional<Error> validate() const noexcept { return check_declared(*this); }
  /// Edges per revolution E = slots x edges_per_slot.
  [[nodiscard]] int edges_per_revolution() const noexcept { return slots * edges_per_slot; }
};

/// What the wheel PI and the supervisor read as the wheel speeds.
enum class WheelFeedback : std::uint8_t { kExact, kEncoder };
/// The WheelFeedback values' names, in order.
inline constexpr std::array<std::string_view, 2> kWheelFeedbackNames{"exact", "encoder"};

/// The robot's sensors.  The encoders always run (their counts and estimates are signals); the
/// feedback choice only decides what the loop reads.
struct SensorParameters {
  /// what the wheel PI and the supervisor read: the exact speeds or the encoders' estimates
  WheelFeedback wheel_feedback = WheelFeedback::kExact;
  EncoderParameters encoder;  ///< both wheels' encoders

  /// The scenario table these fields are read from.
  static constexpr std::string_view kTable = "sensors";
  /// Each field's key, unit, range and source (core/fields.hpp).
  template <class Visit>
  static constexpr void fields(Visit visit) noexcept {
    using namespace mobarm::fields;
    visit(choice(
        "wheel_feedback", "what the wheel PI and the supervisor read: exact speed or the encoder estimate", "model s14",
        kWheelFeedbackNames, [](auto& p) -> auto& { return p.wheel_feedback; }));
    visit(nested([](auto& p) -> auto& { return p.encoder; }));
  }
  /// The first invalid field, named by its key (`sensors.encoder.slots`), or nothing.
  [[nodiscard]] std::optional<Error> validate() const noexcept { return check_declared(*this); }
};

template <typename ScalarT>
/// A wheel encoder: counts the edges a wheel's angle passes and estimates its speed (counts per sample or
/// edge timing), stepped at the tick.
class Encoder {
 public:
  /// Arithmetic type of the angles and estimates.
  using Scalar = ScalarT;

  /// `dt` is the tick at which update() is called [s].  Errors name the keys under `encoder`.
  [[nodiscard]] static Expected<Encoder> create(const EncoderParameters& p, double dt) noexcept {
    if (auto e = p.validate()) return *e;
    constexpr const char* kSamplePeriod = declared_key<EncoderParameters>("sample_period_s");
    constexpr const char* kTimeout = declared_key<EncoderParameters>("timeout_s");
    auto sample = ticks_for(kSamplePeriod, p.sample_period_s, dt);
    if (!sample) return sample.error();
    const double ratio = p.sample_period_s / dt;
    if (sample.value() == 0 || std::abs(ratio - double(sample.value())) > 1e-9 * ratio)
      return Error{ErrorCode::kNotIntegerSamples, kSamplePeriod, p.sample_period_s, dt, ratio};
    auto timeout = ticks_for(kTimeout, p.timeout_s, p.timer_resolution_s);
    if (!timeout) return timeout.error();
    // A timeout shorter than one timer tick would read every wheel as standing still.
    if (timeout.value() == 0) {
      Error e{ErrorCode::kOutOfRange, "timeout_s (at least the timer resolution)", p.timeout_s, p.timer_resolution_s,
              std::numeric_limits<double>::infinity()};
      e.scope = EncoderParameters::kTable.data();
      return e;
    }
    return Encoder(p, dt, sample.value(), timeout.value());
  }
  /// The encoder of `sensors`; errors name the scenario keys (`sensors.encoder.timeout_s`).
  [[nodiscard]] static Expected<Encoder> create(const SensorParameters& sensors, double dt) noexcept {
    auto encoder = create(sensors.encoder, dt);
    if (!encoder) return composed_error<SensorParameters>(encoder.error(), SensorParameters::kTable);
    return encoder;
  }
#if MOBARM_HAS_EXCEPTIONS
  /// Host builds: as create(), throwing ParameterError (UnreachableError for an arm target) instead of
  /// returning the error.
  explicit Encoder(const EncoderParameters& p = {}, double dt = 1e-4) : Encoder(value_or_throw(create(p, dt))) {}
#endif

  /// At rest at wheel angle `angle` [rad], count zero, estimate zero, tick 0.
  void reset(Scalar angle = 0) noexcept {
    tick_ = 0;
    until_sample_ = sample_ticks_;
    index_ = 0;
    set_index(index_of(angle));
    origin_ = index_;
    count_ = 0;
    sampled_count_ = 0;
    direction_ = 1;
    last_angle_ = angle;
    estimate_ = 0;
    stamps_ = 0;
    edges_since_stamp_ = 0;
    last_stamp_ = previous_stamp_ = 0;
    stamped_edges_ = 0;
  }

  /// One tick: the wheel is at `angle` [rad] now, after `voltage` [V] was applied over the tick
  /// (its sign is the single-channel direction).  Returns the count.
  std::int64_t update(Scalar angle, Scalar voltage) noexcept {
    ++tick_;
    if (voltage > 0) direction_ = 1;
    if (voltage < 0) direction_ = -1;
    // Most ticks cross no edge: one multiply and two compares against the current interval's
    // ends (floor and a float-to-int64 conversion are library calls on a Cortex-M4F).
    if (!within_edge(angle, edges_per_radian_, lower_, upper_)) {
      const std::int64_t index = index_of(angle);
      const std::int64_t moved = index - index_;
      if (moved != 0) {
        const std::int64_t crossed = moved > 0 ? moved : -moved;
        count_ = quadrature_ ? index - origin_ : accumulate(count_, direction_ * crossed);
        stamp(angle, moved, crossed);
        set_index(index);
      }
    }
    last_angle_ = angle;
    if (--until_sample_ == 0) {
      until_sample_ = sample_ticks_;
      refresh();
    }
    return count_;
  }

  /// Edges counted since reset (signed: a reversed wheel counts down in quadrature).
  [[nodiscard]] std::int64_t count() const noexcept { return count_; }
  /// The speed estimate in force [rad/s] (refreshed every sample period).
  [[nodiscard]] Scalar speed() const noexcept { return estimate_; }
  /// The counts-per-sample estimate's step 2 pi / (E Ts) [rad/s].
  [[nodiscard]] Scalar resolution() const noexcept { return counts_to_speed_; }
  /// Edges per revolution E.
  [[nodiscard]] int edges_per_revolution() const noexcept { return edges_; }
  /// The speed estimate's sample period in ticks.
  [[nodiscard]] std::int64_t sample_ticks() const noexcept { return sample_ticks_; }
  /// The count as an angle [rad] (count 2 pi / E).
  [[nodiscard]] Scalar angle_of_count() const noexcept { return Scalar(count_) * edge_angle_; }

  /// Whether a wheel at `angle` [rad] is inside the edge interval [lower, upper) (in edges, at
  /// `edges_per_radian`): a tick at which update() counts nothing.  One robot's Scalar or a batch's
  /// lanes (core/lanes.hpp); a NaN is outside.
  template <typename V>
  [[nodiscard, gnu::always_inline]] static auto within_edge(const V& angle, const V& edges_per_radian, const V& lower,
                                                            const V& upper) noexcept {
    const V edges = angle * edges_per_radian;
    return lanes::both(edges >= lower, edges < upper);
  }

  /// What makes a tick quiet for this encoder now: its angle within_edge() of [lower, upper), and
  /// not the tick of a speed sample.  Such a tick changes only the tick count, the direction and the
  /// last angle, so that a batch can take runs of them in lanes and hand them over at once
  /// (pass_quiet()).
  struct QuietWindow {
    Scalar lower;              ///< the edge interval, in edges
    Scalar upper;              ///< its end, in edges
    Scalar edges_per_radian;   ///< edges per radian of wheel angle
    std::int64_t quiet_ticks;  ///< ticks that can still be quiet before the next sample
  };
  /// The encoder's window now.
  [[nodiscard]] QuietWindow quiet_window() const noexcept {
    return {lower_, upper_, edges_per_radian_, until_sample_ - 1};
  }
  /// `ticks` quiet ticks at once, as that many update() calls within the window would have left
  /// the encoder: the wheel at `last_angle` at the last of them, the last non-zero voltage sign over
  /// them `direction` (0: none).  Precondition: ticks <= quiet_window().quiet_ticks, each tick within the edge.
  void pass_quiet(std::int64_t ticks, Scalar last_angle, int direction) noexcept {
    if (ticks == 0) return;
    tick_ += ticks;
    until_sample_ -= ticks;
    last_angle_ = last_angle;
    if (direction != 0) direction_ = direction;
  }

 private:
  Encoder(const EncoderParameters& p, double dt, std::int64_t sample_ticks, std::int64_t timeout_stamps) noexcept
      : dt_(dt),
        resolution_s_(p.timer_resolution_s),
        sample_ticks_(sample_ticks),
        timeout_stamps_(timeout_stamps),
        edges_(p.edges_per_revolution()),
        quadrature_(p.channels == EncoderChannels::kQuadrature),
        timing_(p.estimator == SpeedEstimator::kEdgeTiming),
        edges_per_radian_(Scalar(p.edges_per_revolution() / (2.0 * std::numbers::pi))),
        edge_angle_(Scalar(2.0 * std::numbers::pi / p.edges_per_revolution())),
        counts_to_speed_(Scalar(2.0 * std::numbers::pi / (p.edges_per_revolution() * (double(sample_ticks) * dt)))) {
    reset();
  }

  [[nodiscard]] std::int64_t index_of(Scalar angle) const noexcept {
    const Scalar edges = std::floor(angle * edges_per_radian_);
    // The plant freezes on a non-finite state, so `angle` is finite; a NaN or an absurd angle from
    // another caller reads as no movement or the end of the range, never an undefined conversion.
    if (std::isnan(edges)) return index_;
    return static_cast<std::int64_t>(std::clamp(edges, -kIndexLimit, kIndexLimit));
  }

  // Indices stay within +-2^53 (a wheel would need 10^14 turns to get there), so differences of
  // two never overflow; a single channel's sum saturates instead of wrapping (unreachable from a
  // plant, reachable only by feeding absurd angles).
  static constexpr Scalar kIndexLimit = Scalar(9007199254740992.0);
  static std::int64_t accumulate(std::int64_t count, std::int64_t step) noexcept {
    constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max() / 2;
    const std::int64_t sum = count + step;  // |count| <= kMax and |step| <= 2^54: no overflow
    return sum > kMax ? kMax : (sum < -kMax ? -kMax : sum);
  }

  void set_index(std::int64_t index) noexcept {
    index_ = index;
    lower_ = static_cast<Scalar>(index);
    upper_ = lower_ + Scalar(1);
  }

  /// Stamps the last edge of this tick: its instant interpolated within the tick, floored to the timer.
  void stamp(Scalar angle, std::int64_t moved, std::int64_t edges) noexcept {
    if (!timing_) return;
    edges_since_stamp_ += edges;
    const std::int64_t boundary = moved > 0 ? index_ + moved : index_ + moved + 1;  // the last edge crossed
    const double edge_angle = double(boundary) * double(edge_angle_);
    const double span = double(angle) - double(last_angle_);
    double fraction = span != 0.0 ? (edge_angle - double(last_angle_)) / span : 1.0;
    fraction = std::clamp(fraction, 0.0, 1.0);
    const double t = (double(tick_ - 1) + fraction) * dt_;
    previous_stamp_ = last_stamp_;
    last_stamp_ = static_cast<std::int64_t>(std::floor(t / resolution_s_));
    stamped_edges_ = edges_since_stamp_;
    edges_since_stamp_ = 0;
    direction_seen_ = quadrature_ ? (moved > 0 ? 1 : -1) : direction_;
    if (stamps_ < 2) ++stamps_;
  }

  void refresh() noexcept {
    if (!timing_) {
      estimate_ = Scalar(count_ - sampled_count_) * counts_to_speed_;
      sampled_count_ = count_;
      return;
    }
    const auto now = static_cast<std::int64_t>(std::floor(double(tick_) * dt_ / resolution_s_));
    const std::int64_t since = now - last_stamp_;
    if (stamps_ < 2 || since > timeout_stamps_) {
      estimate_ = 0;
      return;
    }
    // Two stamps in one timer tick (edges faster than the timer) count as one tick apart.
    const double interval = double(std::max<std::int64_t>(last_stamp_ - previous_stamp_, 1)) * resolution_s_;
    double speed = double(stamped_edges_) * double(edge_angle_) / interval;
    if (since > 0) speed = std::min(speed, double(edge_angle_) / (double(since) * resolution_s_));
    estimate_ = Scalar(double(direction_seen_) * speed);
  }

  double dt_;
  double resolution_s_;
  std::int64_t sample_ticks_;
  std::int64_t timeout_stamps_;
  int edges_;
  bool quadrature_;
  bool timing_;
  Scalar edges_per_radian_;
  Scalar edge_angle_;
  Scalar counts_to_speed_;

  std::int64_t tick_ = 0;
  std::int64_t until_sample_ = 1;  // ticks to the next refresh
  std::int64_t index_ = 0;
  Scalar lower_ = 0, upper_ = 1;  // the edge interval [index, index + 1) as Scalars
  std::int64_t origin_ = 0;
  std::int64_t count_ = 0;
  std::int64_t sampled_count_ = 0;
  std::int64_t direction_ = 1;
  Scalar last_angle_ = 0;
  Scalar estimate_ = 0;
  int stamps_ = 0;
  std::int64_t edges_since_stamp_ = 0;
  std::int64_t stamped_edges_ = 0;
  std::int64_t last_stamp_ = 0;
  std::int64_t previous_stamp_ = 0;
  std::int64_t direction_seen_ = 1;
};

}  // namespace mobarm::robot
