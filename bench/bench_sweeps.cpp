// SPDX-License-Identifier: BSD-3-Clause
// Sweeps at the scenario level: 64 runs, each its own scenario (the paper's robot with its
// parameters spread by up to 10 %), through host::run_each with the exact engine (a
// MobileManipulator per run) and the batched one (16 runs per BatchedManipulator), one thread;
// then the batched engine on two threads against one.  Two sets: short runs through every phase
// (driving, braking, the arm's targets, done) and the paper's long drive.  Each run's record
// goes to a RunSummary, as a sweep keeps it.  Throughput ratios in one run, interleaved so that
// both see the same machine load; the summaries must agree to 1e-9 so that the ratio compares
// the same work.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "harness.hpp"
#include "mobarm/host/batch.hpp"

namespace {

using mobarm::host::Engine;
using mobarm::host::RunSummary;
using mobarm::robot::Scenario;

constexpr int kRuns = 64;
int kRepeats = 3;

/// Short runs: the base arrives within seconds and the arm works through its targets.
std::vector<Scenario> short_runs(double duration_s) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> f(0.9, 1.1);
  std::vector<Scenario> out(kRuns, mobarm::robot::paper_scenario());
  for (auto& s : out) {
    s.waypoints = {{0, 0}, {0.4 * f(rng), 0.2 * f(rng)}, {0.6 * f(rng), 0.5 * f(rng)}};
    s.robot.base.k_rho = 2.0 * f(rng), s.robot.base.k_alpha = 4.0 * f(rng);
    s.robot.plant.wheel.b0 *= f(rng), s.robot.plant.servo.time_constant_s *= f(rng);
    s.pushes = {};
    s.duration_s = duration_s;
  }
  return out;
}

/// The paper's scenario, its first `duration_s` (driving through the waypoints, a push at 10 s).
std::vector<Scenario> paper_runs(double duration_s) {
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> f(0.9, 1.1);
  std::vector<Scenario> out(kRuns, mobarm::robot::paper_scenario());
  for (auto& s : out) {
    s.robot.base.v_max *= f(rng), s.robot.plant.wheel.b0 *= f(rng), s.robot.plant.drive.half_track_m *= f(rng);
    s.duration_s = duration_s;
  }
  return out;
}

struct Sweep {
  std::vector<Scenario> scenarios;
  std::vector<RunSummary> summaries;
  double robot_ticks = 0;
  /// Runs every scenario with `engine` on `threads` threads; returns ns per robot-tick.  Each
  /// record to a sink that folds the summary (run_each), or with `summarized` the summaries alone
  /// (run_summarized, as sweeps and the tuner run).
  double run(Engine engine, unsigned threads, bool summarized = false) {
    summaries.clear();
    for (const auto& s : scenarios) summaries.emplace_back(s);
    const double seconds = mobarm::bench::seconds([&] {
      const auto never = [](unsigned) noexcept { return false; };
      std::vector<RunSummary*> folded;
      for (auto& s : summaries) folded.push_back(&s);
      const auto errors =
          summarized
              ? mobarm::host::run_summarized<double>(
                    scenarios, engine, threads, folded, std::numeric_limits<std::int64_t>::max(),
                    [](std::size_t, const mobarm::robot::Signals<double>&) noexcept {}, never)
              : mobarm::host::run_each<double>(
                    scenarios, engine, threads,
                    [&](std::size_t i, const mobarm::robot::Signals<double>& r) noexcept { summaries[i](r); }, never);
      for (const auto& e : errors)
        if (e) std::printf("FAILED: %s\n", mobarm::describe(*e).c_str()), std::exit(1);
    });
    return seconds / robot_ticks * 1e9;
  }
};

/// The largest relative difference of the summaries' final positions and target errors.
double difference(const std::vector<RunSummary>& a, const std::vector<RunSummary>& b) {
  double worst = 0;
  const auto cmp = [&](double x, double y) {
    if (std::isinf(x) && x == y) return;
    worst = std::max(worst, std::abs(x - y) / std::max(1.0, std::abs(y)));
  };
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (int c = 0; c < 2; ++c) cmp(a[i].final_position_m[c], b[i].final_position_m[c]);
    for (std::size_t t = 0; t < a[i].target_count; ++t) cmp(a[i].target_error_m[t], b[i].target_error_m[t]);
    if (a[i].final_mode != b[i].final_mode) worst = INFINITY;
  }
  return worst;
}

}  // namespace

// Usage: bench_sweeps [repeats]
//        bench_sweeps profile exact|batched [short|paper|whole] [summarized]
//            one set once with one engine, nothing timed: for `valgrind --tool=callgrind`
//            (instructions are what a shared machine cannot disturb).  short: the short runs (the
//            default); paper: the paper's drive, 20 s; whole: 16 runs of the whole paper scenario
//            (120 s, as the tuner's candidates).  `summarized`: through run_summarized.
int main(int argc, char** argv) {
  if (argc >= 3 && std::string(argv[1]) == "profile") {
    const std::string set = argc >= 4 ? argv[3] : "short";
    Sweep sweep{set == "paper" ? paper_runs(20.0) : set == "whole" ? paper_runs(120.0) : short_runs(8.0), {}, 0};
    if (set == "whole") sweep.scenarios.resize(16);
    for (const auto& s : sweep.scenarios) sweep.robot_ticks += std::round(s.duration_s / s.robot.plant.dt);
    const bool batched = std::string(argv[2]) == "batched";
    if (!batched && std::string(argv[2]) != "exact") return std::printf("engine: exact or batched\n"), 2;
    (void)sweep.run(batched ? Engine::kBatched : Engine::kExact, 1, argc >= 5 && std::string(argv[4]) == "summarized");
    std::printf("%.0f robot-ticks\n", sweep.robot_ticks);
    return 0;
  }
  if (argc >= 2) kRepeats = std::atoi(argv[1]);
  struct Set {
    const char* name;
    Sweep sweep;
  };
  std::vector<Set> sets{{"short runs through every phase, 8 s", {short_runs(8.0), {}, 0}},
                        {"the paper's drive, 20 s", {paper_runs(20.0), {}, 0}}};
  for (auto& set : sets)
    for (const auto& s : set.sweep.scenarios) set.sweep.robot_ticks += std::round(s.duration_s / s.robot.plant.dt);
  mobarm::bench::JsonLog log("scenario_batch");
  for (auto& set : sets) {
    std::vector<double> exact, batched;
    std::vector<RunSummary> reference;
    for (int r = 0; r < kRepeats; ++r) {
      exact.push_back(set.sweep.run(Engine::kExact, 1));
      reference = set.sweep.summaries;
      batched.push_back(set.sweep.run(Engine::kBatched, 1));
    }
    const double d = difference(set.sweep.summaries, reference);
    std::printf("%s: summaries of the engines within %.2e relative\n", set.name, d);
    if (!(d < 1e-9)) {
      std::printf("FAILED: the engines do not compute the same runs\n");
      return 1;
    }
    const auto e = mobarm::bench::distribution(exact), b = mobarm::bench::distribution(batched);
    log.add(std::string("64 runs, exact engine, one thread: ") + set.name + " (ns per robot-tick)", e, "ns");
    log.add(std::string("64 runs, batched engine, one thread: ") + set.name + " (ns per robot-tick)", b, "ns",
            e.median / b.median, "speed-up over the exact engine");
  }
  // Two threads: 64 runs are four batches, two per thread.
  std::vector<double> one, two;
  for (int r = 0; r < kRepeats; ++r) {
    one.push_back(sets[0].sweep.run(Engine::kBatched, 1));
    two.push_back(sets[0].sweep.run(Engine::kBatched, 2));
  }
  const auto o = mobarm::bench::distribution(one), t = mobarm::bench::distribution(two);
  log.add("64 short runs, batched engine, two threads (ns per robot-tick)", t, "ns", o.median / t.median,
          "speed-up over one thread");
  return 0;
}
