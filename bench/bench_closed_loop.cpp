// SPDX-License-Identifier: BSD-3-Clause
// The full closed loop: MobileManipulator::step() on the paper scenario against the same loop
// written by hand (hand_closed_loop.hpp), whose records must equal mobarm's at every step, so that
// the ratio is the cost of the library's structure alone.  Whole runs interleaved (throughput), then
// every step timed with the time-stamp counter (calibrated against steady_clock) for the median and
// p99, over the whole run and over its phases: driving, the arm working, and parked (the run
// continued to 700 s, every state settled: subnormals would show there).
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>
#if defined(__x86_64__)
#include <x86intrin.h>
#endif

#include "hand_closed_loop.hpp"
#include "harness.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"

namespace {

using Record = mobarm::robot::Signals<double>;

inline unsigned long long ticks_now() {
#if defined(__x86_64__)
  return __rdtsc();
#else
  return static_cast<unsigned long long>(std::chrono::steady_clock::now().time_since_epoch().count());
#endif
}

/// The largest difference between two records over every field (relative to max(1, |value|)); the
/// discrete fields (mode, waypoint, target, counts, faults) count as 1 when they differ.
double difference(const Record& a, const Record& b) {
  double worst = 0;
  const auto cmp = [&](const auto& x, const auto& y) {
    for (std::size_t i = 0; i < x.size(); ++i) {
      const double u = static_cast<double>(x[i]), v = static_cast<double>(y[i]);
      if (std::isnan(u) && std::isnan(v)) continue;
      worst = std::max(worst, std::abs(u - v) / std::max(1.0, std::abs(v)));
    }
  };
  cmp(std::array<double, 1>{a.time}, std::array<double, 1>{b.time});
  cmp(a.pose, b.pose), cmp(a.twist, b.twist), cmp(a.wheel_reference, b.wheel_reference);
  cmp(a.wheel_speed, b.wheel_speed), cmp(a.wheel_angle, b.wheel_angle), cmp(a.encoder_count, b.encoder_count);
  cmp(a.wheel_speed_estimate, b.wheel_speed_estimate), cmp(a.wheel_voltage, b.wheel_voltage);
  cmp(a.joint_reference, b.joint_reference), cmp(a.joint_angle, b.joint_angle), cmp(a.servo_command, b.servo_command);
  cmp(a.elbow, b.elbow), cmp(a.tool_arm, b.tool_arm), cmp(a.tool_world, b.tool_world);
  if (a.mode != b.mode || a.waypoint != b.waypoint || a.target != b.target || a.faults != b.faults) worst = 1;
  return worst;
}

/// Per-step times [ns] of `steps` steps of `loop`, the timer's own cost subtracted.
template <class Loop>
std::vector<double> time_steps(Loop& loop, long steps, double ns_per_tick, double overhead) {
  std::vector<double> ns(static_cast<std::size_t>(steps));
  for (auto& t : ns) {
    const unsigned long long t0 = ticks_now();
    mobarm::bench::keep(loop.step());
    t = std::max(0.0, static_cast<double>(ticks_now() - t0) - overhead) * ns_per_tick;
  }
  return ns;
}

}  // namespace

// Usage: bench_closed_loop [mobarm|hand]; the second form runs one paper scenario through one loop
// only, for instruction counts under callgrind (repeatable where wall time on a shared machine is not).
int main(int argc, char** argv) {
  using mobarm::bench::distribution;
  const std::string only = argc >= 2 ? argv[1] : "";
  const mobarm::robot::Scenario s = mobarm::robot::paper_scenario();
  mobarm::bench::JsonLog log("closed_loop");
  std::string unsupported;
  auto hand = mobarm::bench::HandClosedLoop::create(s, unsupported);
  if (!hand) {
    std::printf("FAILED: the hand-written loop does not cover %s\n", unsupported.c_str());
    return 1;
  }
  mobarm::robot::MobileManipulator<double> robot(s);
  const long steps = std::lround(s.duration_s / s.robot.plant.dt);
  if (only == "mobarm" || only == "hand") {
    for (long k = 0; k < steps; ++k) mobarm::bench::keep(only == "hand" ? hand->step() : robot.step());
    return 0;
  }

  // Same records, step by step, and where the phases are.
  double worst = 0;
  long arm_start = -1, arm_end = -1;
  for (long k = 0; k < steps; ++k) {
    const Record& a = robot.step();
    const Record& b = hand->step();
    worst = std::max(worst, difference(a, b));
    if (a.mode == mobarm::control::Mode::kArm && arm_start < 0) arm_start = k;
    if (a.mode == mobarm::control::Mode::kArm) arm_end = k + 1;
  }
  std::printf("closed loop: mobarm and the hand-written loop agree to %.2e over %ld steps (arm phase %.4f-%.4f s)\n",
              worst, steps, double(arm_start) * 1e-4, double(arm_end) * 1e-4);
  if (!(worst <= 1e-12) || arm_start < 0) {
    std::printf("FAILED: the two loops do not compute the same thing\n");
    return 1;
  }

  // Throughput: whole runs, interleaved.
  std::vector<double> t_ours, t_hand;
  for (int r = 0; r < 5; ++r) {
    robot.reset();
    t_ours.push_back(mobarm::bench::seconds([&] {
                       for (long k = 0; k < steps; ++k) mobarm::bench::keep(robot.step());
                     }) /
                     double(steps) * 1e9);
    hand->reset();
    t_hand.push_back(mobarm::bench::seconds([&] {
                       for (long k = 0; k < steps; ++k) mobarm::bench::keep(hand->step());
                     }) /
                     double(steps) * 1e9);
  }
  const auto run_ours = distribution(t_ours), run_hand = distribution(t_hand);
  log.add("closed loop, hand-written, paper scenario (ns/step, whole runs)", run_hand, "ns");
  log.add("closed loop, MobileManipulator::step (ns/step, whole runs)", run_ours, "ns",
          run_ours.median / run_hand.median, "hand-written");

  // Every step timed: the timer calibrated over one run, its own cost subtracted.
  std::vector<double> empty(100000);
  for (auto& e : empty) {
    const unsigned long long t0 = ticks_now();
    e = static_cast<double>(ticks_now() - t0);
  }
  const double overhead = distribution(empty).median;
  robot.reset();
  const auto wall_start = std::chrono::steady_clock::now();
  const unsigned long long tsc_start = ticks_now();
  for (long k = 0; k < steps; ++k) mobarm::bench::keep(robot.step());
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  const double ns_per_tick = wall * 1e9 / static_cast<double>(ticks_now() - tsc_start);
  // Each run timed three times: one run's p99 mixes the step's own variation with what the shared
  // machine does to it (interrupts, neighbours); the per-step minimum over the runs keeps the first.
  std::vector<double> ours, theirs, ours_min, theirs_min;
  for (int r = 0; r < 3; ++r) {
    robot.reset();
    hand->reset();
    auto a = time_steps(robot, steps, ns_per_tick, overhead);
    auto b = time_steps(*hand, steps, ns_per_tick, overhead);
    if (r == 0) {
      ours = a, theirs = b, ours_min = a, theirs_min = b;
      continue;
    }
    for (std::size_t k = 0; k < a.size(); ++k) {
      ours_min[k] = std::min(ours_min[k], a[k]);
      theirs_min[k] = std::min(theirs_min[k], b[k]);
    }
  }
  const auto d = distribution(ours), h = distribution(theirs);
  const auto d_min = distribution(ours_min), h_min = distribution(theirs_min);
  log.add("closed loop, hand-written, every step timed (ns/step)", h, "ns", h.p99 / h.median, "p99/median");
  log.add("MobileManipulator::step, paper scenario (ns/step)", d, "ns", d.p99 / d.median, "p99/median");
  log.add("closed loop, hand-written, per-step minimum of 3 runs (ns/step)", h_min, "ns", h_min.p99 / h_min.median,
          "p99/median");
  log.add("MobileManipulator::step, per-step minimum of 3 runs (ns/step)", d_min, "ns", d_min.p99 / d_min.median,
          "p99/median");
  log.add("MobileManipulator::step median / hand-written median", {d.median / h.median, d.p99 / h.p99, 0, 0, 1}, "x",
          d.median / h.median, "hand-written (per step)");
  std::printf("real-time factor at dt = 0.1 ms: %.0f (median)\n", 1e5 / d.median);
  log.add("real-time factor (0.1 ms / median step)", {1e5 / d.median, 1e5 / d.p99, 1e5 / d.min, 1e5 / d.max, d.samples},
          "x");

  // Phases: driving (the first 80 % of the drive), the arm working, parked (600-700 s).
  const auto slice = [](const std::vector<double>& v, long from, long to) {
    return std::vector<double>(v.begin() + from, v.begin() + to);
  };
  const long drive_end = arm_start * 8 / 10;
  const auto drive_ours = distribution(slice(ours, 0, drive_end)),
             drive_hand = distribution(slice(theirs, 0, drive_end));
  const auto arm_ours = distribution(slice(ours, arm_start, arm_end)),
             arm_hand = distribution(slice(theirs, arm_start, arm_end));
  log.add("driving: MobileManipulator::step (ns/step)", drive_ours, "ns", drive_ours.median / drive_hand.median,
          "hand-written");
  log.add("arm working: MobileManipulator::step (ns/step)", arm_ours, "ns", arm_ours.median / arm_hand.median,
          "hand-written");
  mobarm::robot::MobileManipulator<double> parked(s);
  auto parked_hand = *hand;
  parked_hand.reset();
  const long settled = std::lround(600.0 / s.robot.plant.dt), timed = std::lround(100.0 / s.robot.plant.dt);
  for (long k = 0; k < settled; ++k) mobarm::bench::keep(parked.step()), mobarm::bench::keep(parked_hand.step());
  const auto late_ours = distribution(time_steps(parked, timed, ns_per_tick, overhead));
  const auto late_hand = distribution(time_steps(parked_hand, timed, ns_per_tick, overhead));
  log.add("parked (600-700 s): MobileManipulator::step (ns/step)", late_ours, "ns", late_ours.median / late_hand.median,
          "hand-written");
  log.add("parked (600-700 s) against the arm working (median)", {late_ours.median / arm_ours.median, 0, 0, 0, 1}, "x",
          late_ours.median / arm_ours.median, "arm working");
  return 0;
}
