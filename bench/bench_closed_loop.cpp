// SPDX-License-Identifier: BSD-3-Clause
// The full closed loop: MobileManipulator::step() on the paper scenario, every step timed with the
// time-stamp counter (calibrated against steady_clock), plus a parked tail to show that the cost
// does not grow once the states have settled (denormals).
#include <cstdio>
#include <vector>
#if defined(__x86_64__)
#include <x86intrin.h>
#endif

#include "harness.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"

namespace {

inline unsigned long long ticks_now() {
#if defined(__x86_64__)
  return __rdtsc();
#else
  return static_cast<unsigned long long>(std::chrono::steady_clock::now().time_since_epoch().count());
#endif
}

}  // namespace

int main() {
  using mobarm::bench::distribution;
  mobarm::robot::Scenario s = mobarm::robot::paper_scenario();
  mobarm::bench::JsonLog log("closed_loop");

  // Paper scenario, 1.2e6 steps, each timed.
  mobarm::robot::MobileManipulator<double> robot(s);
  const long steps = std::lround(s.duration_s / s.robot.plant.dt);
  std::vector<double> cycles(static_cast<std::size_t>(steps));
  const auto wall_start = std::chrono::steady_clock::now();
  const unsigned long long tsc_start = ticks_now();
  for (long k = 0; k < steps; ++k) {
    const unsigned long long t0 = ticks_now();
    mobarm::bench::keep(robot.step());
    cycles[static_cast<std::size_t>(k)] = static_cast<double>(ticks_now() - t0);
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  const double ns_per_tick = wall * 1e9 / static_cast<double>(ticks_now() - tsc_start);
  // The timer's own cost, measured the same way and subtracted.
  std::vector<double> empty(100000);
  for (auto& e : empty) {
    const unsigned long long t0 = ticks_now();
    e = static_cast<double>(ticks_now() - t0);
  }
  const double overhead = distribution(empty).median;
  std::vector<double> ns(cycles.size());
  for (std::size_t i = 0; i < cycles.size(); ++i) ns[i] = std::max(0.0, cycles[i] - overhead) * ns_per_tick;
  const auto d = distribution(ns);
  log.add("MobileManipulator::step, paper scenario (ns/step)", d, "ns", d.p99 / d.median, "p99/median");
  std::printf("real-time factor at dt = 0.1 ms: %.0f (median), whole run %.3f s wall for %.0f s simulated\n",
              1e5 / d.median, wall, s.duration_s);
  log.add("real-time factor (0.1 ms / median step)", {1e5 / d.median, 1e5 / d.p99, 1e5 / d.min, 1e5 / d.max, d.samples},
          "x");

  // Parked: the paper run continued to 700 s.  Early (90-100 s, active) against late (600-700 s,
  // every state settled to zero or a constant).
  mobarm::robot::MobileManipulator<double> parked(s);
  std::vector<double> early, late;
  const long total = std::lround(700.0 / s.robot.plant.dt);
  for (long k = 0; k < total; ++k) {
    const bool timed_early = k >= 900'000 && k < 1'000'000;
    const bool timed_late = k >= 6'000'000;
    if (!timed_early && !timed_late) {
      mobarm::bench::keep(parked.step());
      continue;
    }
    const unsigned long long t0 = ticks_now();
    mobarm::bench::keep(parked.step());
    const double t = std::max(0.0, static_cast<double>(ticks_now() - t0) - overhead) * ns_per_tick;
    (timed_early ? early : late).push_back(t);
  }
  const auto de = distribution(early), dl = distribution(late);
  log.add("step at 90-100 s (arm working)", de, "ns");
  log.add("step at 600-700 s (settled, parked)", dl, "ns", dl.median / de.median, "90-100 s");
  return 0;
}
