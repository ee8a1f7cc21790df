// SPDX-License-Identifier: BSD-3-Clause
// The scenario-level batch against N MobileManipulators (the reference), each robot with its own
// scenario: every signal of every tick, and what the batch refuses; the summaries it folds in lanes
// (host::run_summarized) against RunSummary on its records.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "mobarm/host/batch.hpp"
#include "mobarm/robot/batched/batched_manipulator.hpp"
#include "support/tolerances.hpp"

namespace {

using mobarm::ErrorCode;
using mobarm::robot::BatchedManipulator;
using mobarm::robot::MobileManipulator;
using mobarm::robot::Scenario;
using mobarm::robot::Signals;
using mobarm::test::kClosedLoopEnginesAgreeRel;
using mobarm::test::kEnginesAgreeRel;

constexpr int kN = 16;

/// kN short runs of the paper's robot (the base arrives within seconds, the arm then works through
/// its targets), spread parameters, and robots 1 to 10 each on one path of the loop.
std::vector<Scenario> scenarios(unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> f(0.9, 1.1);
  std::vector<Scenario> out(kN, mobarm::robot::paper_scenario());
  for (auto& s : out) {
    s.waypoints = {{0, 0}, {0.4 * f(rng), 0.2 * f(rng)}, {0.6 * f(rng), 0.5 * f(rng)}};
    s.initial_heading_rad = 0.3 * f(rng);
    s.robot.plant.wheel.b0 *= f(rng);
    s.robot.plant.servo.time_constant_s *= f(rng);
    s.robot.plant.drive.half_track_m *= f(rng);
    s.robot.base.k_rho = 2.0 * f(rng);
    s.robot.base.k_alpha = 4.0 * f(rng);
    s.pushes = {};
    s.duration_s = 14.0;
  }
  out[1].robot.voltage_limit_v = 6.0;                                        // the wheel PI saturates
  out[2].robot.servo_reading = mobarm::robot::ServoReading::kUnitGain;       // references straight to the servos
  out[3].pushes = {{0.0, 0.05, 0.02}, {1.0, 0.1, -0.05}, {1.0, 0.0, 0.03}};  // at tick 0, two in one tick
  out[4].robot.supervisor.robust = true;  // pushed away at rest: recovers, then the arm resumes
  out[4].pushes = {{10.0, 0.08, 0.0}};
  out[5].robot.base.law = mobarm::control::BaseControlLaw::kPolarPose;
  out[6].robot.supervisor.advance = mobarm::control::AdvanceRule::kFixedDwell;
  out[6].robot.supervisor.dwell_s = 0.3;
  out[7].arm_targets = {};                                                 // straight to done
  out[8].waypoints = {{0, 0}, {0.3, 0}, {0.3, 0.3}, {0, 0.3}, {0, 0.05}};  // more waypoints
  out[9].duration_s = 4.0;                                                 // a shorter run
  out[10].robot.mount_m = {0.02, -0.01, 0.07};
  // Encoder feedback: the wheel laws and the supervisor read the encoders' estimates.
  out[11].robot.sensors.wheel_feedback = mobarm::robot::WheelFeedback::kEncoder;
  out[12].robot.sensors.wheel_feedback = mobarm::robot::WheelFeedback::kEncoder;
  out[12].robot.sensors.encoder.estimator = mobarm::robot::SpeedEstimator::kEdgeTiming;
  out[12].robot.sensors.encoder.slots = 64;
  return out;
}

/// A real signal of one robot compared over a run: its largest difference from the reference
/// and the reference's largest magnitude (the signal's scale).
struct Trajectory {
  double difference = 0;
  double peak = 0;
  void add(double got, double want) {
    const double d = std::abs(got - want);
    difference = std::isnan(d) ? INFINITY : std::max(difference, d);
    peak = std::max(peak, std::abs(want));
  }
  /// max |got - want| / max |want| over the run (0 for a signal that is 0 in both throughout).
  [[nodiscard]] double relative() const { return peak > 0 ? difference / peak : difference; }
};

/// Runs the batch beside kN MobileManipulators for the longest run and compares every signal:
/// each real signal's trajectory within kEnginesAgreeRel of its own scale (max |got - want| over
/// max |want|), every sample within `tolerance` relative (to at least 1), integers and modes
/// equal.  Samples are the looser measure: where a law is ill-conditioned (the move-to-point law's
/// bearing a few millimetres from its goal, as an encoder-fed robot dithers there) the lanes'
/// fused multiply-adds move a sample near zero by more than 1e-12 of itself, never by more than
/// 1e-12 of the signal.
void compare(const std::vector<Scenario>& s, double tolerance,
             std::optional<mobarm::lanes::InstructionLevel> level = std::nullopt) {
  auto batch = std::make_unique<BatchedManipulator<double, kN>>();
  REQUIRE_FALSE(batch->configure(std::span<const Scenario, kN>(s.data(), kN)));
  if (level) REQUIRE_FALSE(batch->plant().select_instruction_level(*level));
  std::vector<MobileManipulator<double>> robots;
  std::int64_t ticks = 0;
  for (int i = 0; i < kN; ++i) {
    robots.emplace_back(s[i]);
    ticks = std::max(ticks, batch->run_ticks(i));
  }
  double worst = 0;
  std::string worst_at;
  std::int64_t discrete_mismatches = 0;
  // By robot and real signal component, in the order for_each_signal visits them.
  std::vector<std::vector<Trajectory>> trajectories(kN);
  std::vector<std::string> component_names;
  std::array<bool, kN> reached_arm{};
  bool recovered = false;  // robot 4, robust, pushed at rest
  for (std::int64_t k = 0; k < ticks; ++k) {
    batch->step();
    for (int i = 0; i < kN; ++i) {
      std::size_t q = 0;
      const Signals<double>& want = robots[i].step();
      const Signals<double>& got = batch->record(i);
      if (i == 4 && want.mode == mobarm::control::Mode::kRecovering) recovered = true;
      reached_arm[i] =
          reached_arm[i] || want.mode == mobarm::control::Mode::kArm || want.mode == mobarm::control::Mode::kDone;
      mobarm::robot::for_each_signal<double>([&](const auto& field) {
        using Field = std::remove_cvref_t<decltype(field)>;
        for (std::size_t c = 0; c < mobarm::robot::signal_width_v<Field>; ++c) {
          const auto a = mobarm::robot::signal_component(field, got, c);
          const auto b = mobarm::robot::signal_component(field, want, c);
          if constexpr (std::is_floating_point_v<decltype(a)>) {
            if (q == trajectories[i].size()) {
              trajectories[i].emplace_back();
              if (i == 0) component_names.push_back(std::string(field.name) + "[" + std::to_string(c) + "]");
            }
            trajectories[i][q++].add(double(a), double(b));
            const double d = std::abs(double(a) - double(b)) / std::max(1.0, std::abs(double(b)));
            if (!(d <= worst)) {  // NaN against a number is the worst of all
              worst = std::isnan(d) ? INFINITY : d;
              worst_at = std::string(field.name) + "[" + std::to_string(c) + "] robot " + std::to_string(i) + " tick " +
                         std::to_string(k);
            }
          } else if (a != b) {
            if (discrete_mismatches++ == 0)
              worst_at += "; first discrete mismatch " + std::string(field.name) + " robot " + std::to_string(i) +
                          " tick " + std::to_string(k);
          }
        }
      });
    }
  }
  double worst_trajectory = 0;
  std::string worst_trajectory_at;
  for (int i = 0; i < kN; ++i)
    for (std::size_t q = 0; q < trajectories[i].size(); ++q)
      if (!(trajectories[i][q].relative() <= worst_trajectory)) {
        worst_trajectory = trajectories[i][q].relative();
        worst_trajectory_at = component_names[q] + " robot " + std::to_string(i);
      }
  INFO("worst relative difference " << worst << " at " << worst_at << "; worst trajectory " << worst_trajectory
                                    << " of its scale, " << worst_trajectory_at);
  CHECK(worst_trajectory <= kEnginesAgreeRel);
  CHECK(worst <= tolerance);
  CHECK(discrete_mismatches == 0);
  CHECK(recovered);
  // The runs moved their arms: what was compared includes the arm phase.
  for (int i = 0; i < kN; ++i)
    if (i != 5 && i != 9 && i != 11 && i != 12) {
      CAPTURE(i);
      CHECK(reached_arm[i]);
    }  // 5: the polar law arrives later; 9: a short run; 11, 12: the encoders' estimates settle later
}

}  // namespace

TEST_CASE("batched manipulator: 16 scenarios equal 16 MobileManipulators within 1e-12, every signal, every tick",
          "[robot][batched]") {
  const auto s = scenarios(5);
  auto batch = std::make_unique<BatchedManipulator<double, kN>>();
  REQUIRE_FALSE(batch->configure(std::span<const Scenario, kN>(s.data(), kN)));
  CHECK(batch->tool_points().vectorised());
  compare(s, kClosedLoopEnginesAgreeRel);
}

TEST_CASE("batched manipulator: robots with different arms compute their tool points one by one, as the reference",
          "[robot][batched]") {
  auto s = scenarios(6);
  s[11].robot.arm.l5 = 0.004;
  s[12].robot.arm.h1 = 0.01;
  auto batch = std::make_unique<BatchedManipulator<double, kN>>();
  REQUIRE_FALSE(batch->configure(std::span<const Scenario, kN>(s.data(), kN)));
  CHECK_FALSE(batch->tool_points().vectorised());
  compare(s, kClosedLoopEnginesAgreeRel);
}

TEST_CASE("batched manipulator: every instruction level agrees with the reference", "[robot][batched]") {
  const auto s = scenarios(7);
  for (auto level : {mobarm::lanes::InstructionLevel::kBuild, mobarm::lanes::InstructionLevel::kX86_64_V3,
                     mobarm::lanes::InstructionLevel::kX86_64_V4}) {
    if (!mobarm::lanes::supported(level)) continue;
    INFO("level " << mobarm::lanes::name(level));
    compare(s, kClosedLoopEnginesAgreeRel, level);
  }
}

TEST_CASE("batched manipulator: reset starts every run over, the same records again", "[robot][batched]") {
  const auto s = scenarios(8);
  auto batch = std::make_unique<BatchedManipulator<double, kN>>();
  REQUIRE_FALSE(batch->configure(std::span<const Scenario, kN>(s.data(), kN)));
  std::vector<Signals<double>> first;
  for (int k = 0; k < 70'000; ++k) batch->step();
  for (int i = 0; i < kN; ++i) first.push_back(batch->record(i));
  batch->reset();
  for (int i = 0; i < kN; ++i) CHECK(batch->tick(i) == 0);
  for (int k = 0; k < 70'000; ++k) batch->step();
  for (int i = 0; i < kN; ++i) {
    CHECK(batch->record(i).pose == first[i].pose);
    CHECK(batch->record(i).tool_world == first[i].tool_world);
    CHECK(batch->record(i).encoder_count == first[i].encoder_count);
    CHECK(batch->record(i).mode == first[i].mode);
  }
}

TEST_CASE("batched manipulator: refuses what MobileManipulator refuses, naming the robot",
          "[robot][batched][hostile]") {
  const auto check = [](std::vector<Scenario> s, int robot, const char* parameter, ErrorCode code) {
    auto batch = std::make_unique<BatchedManipulator<double, kN>>();
    const auto e = batch->configure(std::span<const Scenario, kN>(s.data(), kN));
    REQUIRE(e);
    CHECK(batch->failed_robot() == robot);
    CHECK(std::string(e->parameter) == parameter);
    CHECK(e->code == code);
  };
  // As MobileManipulator::create refuses the robot's scenario alone.
  const auto like_reference = [&](const std::vector<Scenario>& s, int robot) {
    const auto reference = MobileManipulator<double>::create(s[robot]);
    REQUIRE_FALSE(reference);
    check(s, robot, reference.error().parameter, reference.error().code);
  };
  auto s = scenarios(9);
  s[4].arm_targets = {{0.3, 0.3, 0.3}};  // out of reach
  like_reference(s, 4);
  s = scenarios(9);
  s[13].duration_s = 1e-6;  // no tick
  like_reference(s, 13);
  s = scenarios(9);
  s[2].duration_s = 1e300;  // a tick count beyond int64
  like_reference(s, 2);
  s = scenarios(9);
  s[6].robot.plant.dt = std::nan("");
  like_reference(s, 6);
  s = scenarios(9);
  s[0].pushes = {{std::numeric_limits<double>::infinity(), 0.1, 0.0}};
  like_reference(s, 0);
  s = scenarios(9);
  s[15].robot.plant.dt = 2e-4;  // one dt per batch
  check(s, 15, "dt (one for the whole batch)", ErrorCode::kOutOfRange);
}

namespace {

/// The first figure of two summaries, through the schema, that differs: bit for bit (a NaN equal to
/// the same NaN) but for the target distances, which lanes with fused multiply-adds round
/// differently, within 1e-15 relative.
std::string summary_difference(const mobarm::host::RunSummary& a, const mobarm::host::RunSummary& b) {
  std::string out;
  mobarm::host::for_each_summary_field([&](const auto& field) {
    const auto& x = a.*(field.member);
    const auto& y = b.*(field.member);
    bool same = std::memcmp(&x, &y, sizeof x) == 0;
    if constexpr (std::is_same_v<decltype(field.member), decltype(&mobarm::host::RunSummary::target_error_m)>) {
      if (field.member == &mobarm::host::RunSummary::target_error_m) {
        same = true;
        for (std::size_t t = 0; t < a.target_count; ++t)
          same = same && (x[t] == y[t] || std::abs(x[t] - y[t]) <= 1e-15 * std::abs(y[t]));
      }
    }
    if (out.empty() && !same) out = std::string(field.name);
  });
  return out;
}

/// Every signal of two records, bit for bit, through the schema.
bool same_record(const Signals<double>& a, const Signals<double>& b) {
  bool same = true;
  mobarm::robot::for_each_signal<double>([&](const auto& field) {
    const auto& x = a.*(field.member);
    const auto& y = b.*(field.member);
    same = same && std::memcmp(&x, &y, sizeof x) == 0;
  });
  return same;
}

/// The summaries and the records handed to the sink of host::run_summarized (`decimation`) or,
/// with decimation 0, of host::run_each with each record folded into a RunSummary and every
/// record of a tick that is a multiple of `every` kept (the reference).
struct Summarized {
  std::vector<mobarm::host::RunSummary> summaries;
  std::vector<std::vector<Signals<double>>> records;
};
Summarized summarize(const std::vector<Scenario>& runs, mobarm::host::Engine engine, std::int64_t decimation,
                     std::int64_t every) {
  Summarized out;
  for (const auto& s : runs) out.summaries.emplace_back(s);
  out.records.resize(runs.size());
  std::vector<std::int64_t> ticks(runs.size(), 0);
  const auto never = [](unsigned) noexcept { return false; };
  std::vector<std::optional<mobarm::Error>> errors;
  if (decimation == 0) {
    errors = mobarm::host::run_each<double>(
        runs, engine, 1,
        [&](std::size_t i, const Signals<double>& r) {
          out.summaries[i](r);
          if (ticks[i]++ % every == 0) out.records[i].push_back(r);
        },
        never);
  } else {
    std::vector<mobarm::host::RunSummary*> summaries;
    for (auto& s : out.summaries) summaries.push_back(&s);
    errors = mobarm::host::run_summarized<double>(
        runs, engine, 1, summaries, decimation,
        [&](std::size_t i, const Signals<double>& r) { out.records[i].push_back(r); }, never);
  }
  for (const auto& e : errors) REQUIRE_FALSE(e);
  return out;
}

}  // namespace

TEST_CASE(
    "run_summarized: the batched engine's summaries folded in lanes are RunSummary's of its records, bit for "
    "bit; the sink is handed every decimation-th record",
    "[robot][batched][summary]") {
  auto runs = scenarios(7);
  // Runs of their own lengths within one batch (each one's last tick is its own), and a second,
  // partly filled batch.
  runs[13].duration_s = 9.37;
  runs[14].duration_s = 0.0003;
  runs[15].robot.supervisor.robust = true;
  runs[15].pushes = {{3.0, 0.06, -0.03}, {11.0, -0.05, 0.04}};  // re-engages twice
  const auto extra = scenarios(8);
  runs.insert(runs.end(), extra.begin(), extra.begin() + 5);
  for (const std::int64_t decimation : {1, 7, 1000000}) {
    CAPTURE(decimation);
    const auto want = summarize(runs, mobarm::host::Engine::kBatched, 0, decimation);
    const auto got = summarize(runs, mobarm::host::Engine::kBatched, decimation, 0);
    for (std::size_t i = 0; i < runs.size(); ++i) {
      CAPTURE(i);
      CHECK(summary_difference(got.summaries[i], want.summaries[i]) == "");
      REQUIRE(got.records[i].size() == want.records[i].size());
      for (std::size_t k = 0; k < got.records[i].size(); ++k) CHECK(same_record(got.records[i][k], want.records[i][k]));
    }
  }
  // What the runs went through, so that the comparison covers it.
  const auto s = summarize(runs, mobarm::host::Engine::kBatched, 1000000, 0).summaries;
  CHECK(s[15].recovering_ticks > 0);
  CHECK(s[0].done_time_s > s[0].switch_time_s);
  CHECK(std::isfinite(s[0].target_error_m[0]));
  CHECK(std::isnan(s[14].switch_time_s));
}

TEST_CASE("run_summarized: the exact engine's summaries and records are run_each's", "[robot][summary]") {
  auto runs = scenarios(9);
  runs.resize(4);
  runs[3].duration_s = 2.5;
  const auto want = summarize(runs, mobarm::host::Engine::kExact, 0, 13);
  const auto got = summarize(runs, mobarm::host::Engine::kExact, 13, 0);
  for (std::size_t i = 0; i < runs.size(); ++i) {
    CAPTURE(i);
    CHECK(summary_difference(got.summaries[i], want.summaries[i]) == "");
    REQUIRE(got.records[i].size() == want.records[i].size());
    for (std::size_t k = 0; k < got.records[i].size(); ++k) CHECK(same_record(got.records[i][k], want.records[i][k]));
  }
}
