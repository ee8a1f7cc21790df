// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Many independent runs on threads (host only): parameter or disturbance sweeps, Monte Carlo.
//
//   run_each   every scenario for its own duration, each tick's record handed to a sink, with
//              one of two engines (host/engine.hpp):
//                kExact    one MobileManipulator per run (instances share nothing, so results do
//                          not depend on the number of threads);
//                kBatched  robot::kBatchRobots runs at a time in one robot::BatchedManipulator.  Runs are grouped
//                          by what a batch must share (dt, discretisation, delays), then by arm
//                          geometry and length, so that few lanes idle (encoder feedback
//                          included: the batch runs each robot's encoders).
//   run_batch  run_each into records and summaries.
//
// Results are returned in the order of the scenarios.

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <limits>
#include <memory>
#include <optional>
#include <span>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "mobarm/host/batched_run_summary.hpp"
#include "mobarm/host/engine.hpp"
#include "mobarm/host/parallel.hpp"
#include "mobarm/host/run_summary.hpp"
#include "mobarm/robot/batched/batched_manipulator.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/recorder.hpp"
#include "mobarm/robot/valid_scenario.hpp"

namespace mobarm::host {

using robot::MobileManipulator;
using robot::Recorder;
using robot::Scenario;
using robot::Signals;

namespace detail {

/// What runs share in one batch, and then what keeps a batch's lanes alike: the arm geometry
/// (lanes with one arm compute the tool point in vectors) and the length (lanes idle after theirs).
[[nodiscard]] inline auto batch_key(const Scenario& s) noexcept {
  const auto& p = s.robot.plant;
  return std::tuple{p.dt, static_cast<int>(p.discretization), p.wheel.delay_s, p.servo.delay_s};
}
[[nodiscard]] inline auto lane_key(const Scenario& s) noexcept {
  return std::tuple{batch_key(s), s.robot.arm.geometry(), s.duration_s};
}

/// One work item: a run stepped exactly, or up to robot::kBatchRobots runs stepped as one batch.
struct WorkItem {
  std::array<std::size_t, robot::kBatchRobots> runs{};
  int count = 0;
  bool batched = false;
};

}  // namespace detail

namespace detail {

/// run_each's and run_summarized's work: with `summaries` empty every record to `sink`; else
/// summaries[i] folds run i's every tick (in lanes on the batched engine) and `sink` is handed
/// the records of ticks 0, decimation, 2 decimation, ...
template <typename Scalar, class Sink, class Stop>
[[nodiscard]] std::vector<std::optional<Error>> run_runs(std::span<const Scenario> scenarios, Engine engine,
                                                         unsigned threads, std::span<RunSummary* const> summaries,
                                                         std::int64_t decimation, Sink&& sink, Stop&& stop) {
  std::vector<std::optional<Error>> errors(scenarios.size());
  // Each scenario validated once, here; the engines below take the validated ones and build each
  // run once (tests/robot/test_construction_counts.cpp holds them to it).
  std::vector<std::optional<robot::ValidScenario>> valid(scenarios.size());
  std::vector<std::size_t> runs;
  for (std::size_t i = 0; i < scenarios.size(); ++i) {
    auto v = robot::ValidScenario::check(scenarios[i]);
    if (!v) {
      errors[i] = v.error();
      continue;
    }
    valid[i] = v.value();
    runs.push_back(i);
  }
  std::vector<WorkItem> items;
  if (engine == Engine::kExact) {
    for (std::size_t i : runs) {
      WorkItem item;
      item.runs[0] = i;
      item.count = 1;
      items.push_back(item);
    }
  } else {
    std::stable_sort(runs.begin(), runs.end(),
                     [&](std::size_t a, std::size_t b) { return lane_key(scenarios[a]) < lane_key(scenarios[b]); });
    for (std::size_t k = 0; k < runs.size();) {
      WorkItem item;
      item.batched = true;
      const auto key = batch_key(scenarios[runs[k]]);
      while (k < runs.size() && item.count < robot::kBatchRobots && batch_key(scenarios[runs[k]]) == key)
        item.runs[std::size_t(item.count++)] = runs[k++];
      items.push_back(item);
    }
  }

  const bool summarize = !summaries.empty();
  std::atomic<bool> stopped{false};
  const auto halt = [&](unsigned worker) { return stopped || (stopped = stop(worker)); };
  const auto run_exact = [&](std::size_t i, unsigned worker) {
    auto robot = MobileManipulator<Scalar>::create(*valid[i]);
    if (!robot) {
      errors[i] = robot.error();
      return;
    }
    const std::int64_t ticks = MobileManipulator<Scalar>::run_ticks(scenarios[i]).value();
    std::int64_t until_record = 0;  // ticks until the next record the sink is handed
    for (std::int64_t k = 0; k < ticks; ++k) {
      if (k % kTicksPerStopCheck == kTicksPerStopCheck - 1 && halt(worker)) return;
      const auto& r = robot->step();
      if (!summarize) {
        sink(i, r);
        continue;
      }
      (*summaries[i])(r);
      if (until_record-- == 0) sink(i, r), until_record = decimation - 1;
    }
  };
  const auto run_block = [&](const WorkItem& item, unsigned worker) {
    using Batch = robot::BatchedManipulator<Scalar, robot::kBatchRobots>;
    auto batch = std::make_unique<Batch>();
    std::vector<robot::ValidScenario> lanes;
    for (int l = 0; l < item.count; ++l) lanes.push_back(*valid[item.runs[std::size_t(l)]]);
    (void)batch->configure(lanes, /*every_encoder=*/true);
    // A run the batch could not build is refused alone, with MobileManipulator::create's error.
    std::array<bool, robot::kBatchRobots> runs_here{};
    for (int l = 0; l < item.count; ++l) {
      if (const auto& refused = batch->refused(l))
        errors[item.runs[std::size_t(l)]] = refused;
      else
        runs_here[std::size_t(l)] = true;
    }
    if (!batch->plant().configured()) {  // not reached for runs grouped by batch_key; kept exact if it were
      for (int l = 0; l < item.count; ++l)
        if (runs_here[std::size_t(l)]) run_exact(item.runs[std::size_t(l)], worker);
      return;
    }
    std::int64_t ticks = 0;
    std::array<std::int64_t, robot::kBatchRobots> run_ticks{};
    for (int l = 0; l < item.count; ++l)
      if (runs_here[std::size_t(l)]) ticks = std::max(ticks, run_ticks[std::size_t(l)] = batch->run_ticks(l));
    if (!summarize) {
      for (std::int64_t k = 0; k < ticks; ++k) {
        if (k % kTicksPerStopCheck == kTicksPerStopCheck - 1 && halt(worker)) return;
        batch->step();
        for (int l = 0; l < item.count; ++l)
          if (runs_here[std::size_t(l)] && k < run_ticks[std::size_t(l)])
            sink(item.runs[std::size_t(l)], batch->record(l));
      }
      return;
    }
    // The summaries in lanes (double: RunSummary's type); the records written only on the ticks
    // the sink is handed and on each run's last (the summary's final figures).
    constexpr bool kInLanes = std::is_same_v<Scalar, double>;
    std::conditional_t<kInLanes, std::unique_ptr<BatchedRunSummary<robot::kBatchRobots>>, std::nullptr_t> folds{};
    std::array<RunSummary*, robot::kBatchRobots> summary{};
    for (int l = 0; l < item.count; ++l)
      if (runs_here[std::size_t(l)]) summary[std::size_t(l)] = summaries[item.runs[std::size_t(l)]];
    if constexpr (kInLanes) {
      folds = std::make_unique<BatchedRunSummary<robot::kBatchRobots>>();
      folds->start(*batch, summary, run_ticks);
    }
    // The runs' last ticks, in order: the next one is where the records are written next.
    std::array<std::int64_t, robot::kBatchRobots> ends = run_ticks;
    std::sort(ends.begin(), ends.begin() + item.count);
    int next_end = 0;
    std::int64_t until_record = 0;
    for (std::int64_t k = 0; k < ticks; ++k) {
      if (k % kTicksPerStopCheck == kTicksPerStopCheck - 1 && halt(worker)) return;
      const bool recorded = until_record-- == 0;
      if (recorded) until_record = decimation - 1;
      while (next_end < item.count && ends[std::size_t(next_end)] <= k) ++next_end;
      const bool last = next_end < item.count && ends[std::size_t(next_end)] == k + 1;
      batch->step(!kInLanes || recorded || last);
      if constexpr (kInLanes) folds->after_step(*batch);
      if (!kInLanes || recorded || last)
        for (int l = 0; l < item.count; ++l) {
          if (!runs_here[std::size_t(l)] || k >= run_ticks[std::size_t(l)]) continue;
          if constexpr (kInLanes) {
            if (k + 1 == run_ticks[std::size_t(l)]) folds->finish(*batch, l);
          } else {
            (*summary[std::size_t(l)])(batch->record(l));
          }
          if (recorded) sink(item.runs[std::size_t(l)], batch->record(l));
        }
    }
  };
  // Items already running see the stop at their next check; the rest are not started.
  parallel_for(items.size(), 1, threads, halt, [&](std::size_t k, unsigned w) {
    const auto& item = items[k];
    if (item.batched)
      run_block(item, w);
    else
      run_exact(item.runs[0], w);
  });
  return errors;
}

}  // namespace detail

/// Runs every scenario for its own duration with `engine` on `threads` threads (0: one per core),
/// handing each tick's record to `sink(run, record)`: a run's records come in tick order from one
/// thread, different runs' from different threads.  `stop(worker)` is called every
/// kTicksPerStopCheck ticks on each worker (worker 0 is the calling thread); once it returns true
/// the workers return and unfinished runs stay unfinished.  Returns each run's error (nothing: it
/// was accepted and ran), the error being what MobileManipulator::create says of the scenario.
template <typename Scalar = double, class Sink, class Stop>
[[nodiscard]] std::vector<std::optional<Error>> run_each(std::span<const Scenario> scenarios, Engine engine,
                                                         unsigned threads, Sink&& sink, Stop&& stop) {
  return detail::run_runs<Scalar>(scenarios, engine, threads, {}, 1, std::forward<Sink>(sink),
                                  std::forward<Stop>(stop));
}

/// As run_each, with `*summaries[i]` (prepared for scenarios[i], one per scenario) folding every
/// tick of run i, and only the records of ticks 0, decimation, 2 decimation, ... handed to `sink`
/// (precondition: decimation >= 1).  The batched engine folds the summaries in lanes and writes
/// its records only on those ticks (BatchedRunSummary): what a sweep or a tuner that keeps a
/// summary and few records pays for.
template <typename Scalar = double, class Sink, class Stop>
[[nodiscard]] std::vector<std::optional<Error>> run_summarized(std::span<const Scenario> scenarios, Engine engine,
                                                               unsigned threads, std::span<RunSummary* const> summaries,
                                                               std::int64_t decimation, Sink&& sink, Stop&& stop) {
  return detail::run_runs<Scalar>(scenarios, engine, threads, summaries, decimation, std::forward<Sink>(sink),
                                  std::forward<Stop>(stop));
}

template <typename Scalar = double>
/// One scenario's outcome in run_batch: its records and summary, or the error that refused it.
struct BatchRun {
  std::vector<Signals<Scalar>> records;  ///< every `decimation`-th tick
  RunSummary summary;                    ///< the run's summary (RunSummary)
  Error error{};                         ///< when the scenario was rejected (records empty)
  bool ok = false;                       ///< true when the scenario was accepted and ran
};

/// Runs every scenario for its own duration on `threads` threads (0: one per core) with `engine`,
/// keeping every `decimation`-th record (0 is taken as 1) and each run's summary.
template <typename Scalar = double>
[[nodiscard]] std::vector<BatchRun<Scalar>> run_batch(const std::vector<Scenario>& scenarios, std::size_t decimation,
                                                      unsigned threads = 0, Engine engine = Engine::kExact) {
  std::vector<BatchRun<Scalar>> runs;
  std::vector<Recorder<Signals<Scalar>>> recorders;
  std::vector<RunSummary*> summaries;
  runs.reserve(scenarios.size());
  recorders.reserve(scenarios.size());
  const std::size_t every = decimation == 0 ? 1 : decimation;
  for (const auto& s : scenarios) {
    runs.push_back({{}, RunSummary(s), {}, false});
    const auto ticks = MobileManipulator<Scalar>::run_ticks(s);
    if (ticks) runs.back().records.resize(Recorder<Signals<Scalar>>::capacity_for(std::size_t(ticks.value()), every));
    recorders.emplace_back(runs.back().records, 1);  // handed every `every`-th record
  }
  for (auto& r : runs) summaries.push_back(&r.summary);
  const auto errors = run_summarized<Scalar>(
      scenarios, engine, threads, summaries,
      static_cast<std::int64_t>(std::min<std::size_t>(every, std::numeric_limits<std::int64_t>::max())),
      [&](std::size_t i, const Signals<Scalar>& r) noexcept { recorders[i](r); },
      [](unsigned) noexcept { return false; });
  for (std::size_t i = 0; i < runs.size(); ++i) {
    runs[i].records.resize(recorders[i].size());
    runs[i].ok = !errors[i];
    if (errors[i]) runs[i].error = *errors[i];
  }
  return runs;
}

}  // namespace mobarm::host
