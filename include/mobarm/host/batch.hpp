// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Many independent runs on threads (host only): parameter or disturbance sweeps, Monte Carlo.
// Each run builds its own MobileManipulator (instances share nothing), so results do not depend
// on the number of threads; they are returned in the order of the scenarios.

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <thread>
#include <vector>

#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/recorder.hpp"
#include "mobarm/host/run_summary.hpp"

namespace mobarm::host {

using robot::MobileManipulator;
using robot::Recorder;
using robot::Scenario;
using robot::Signals;


template <typename Scalar = double>
/// One scenario's outcome in run_batch: its records and summary, or the error that refused it.
struct BatchRun {
  std::vector<Signals<Scalar>> records;  ///< every `decimation`-th tick
  RunSummary summary;  ///< the run's summary (RunSummary)
  Error error{};                         ///< when the scenario was rejected (records empty)
  bool ok = false;  ///< true when the scenario was accepted and ran
};

/// Runs every scenario for its own duration on `threads` threads (0: one per core).
template <typename Scalar = double>
[[nodiscard]] std::vector<BatchRun<Scalar>> run_batch(const std::vector<Scenario>& scenarios, std::size_t decimation,
                                                      unsigned threads = 0) {
  std::vector<BatchRun<Scalar>> runs;
  runs.reserve(scenarios.size());
  for (const auto& s : scenarios) runs.push_back({{}, RunSummary(s), {}, false});
  std::atomic<std::size_t> next{0};
  const auto worker = [&] {
    for (std::size_t i = next++; i < scenarios.size(); i = next++) {
      auto robot = MobileManipulator<Scalar>::create(scenarios[i]);
      if (!robot) {
        runs[i].error = robot.error();
        continue;
      }
      const auto ticks = static_cast<std::size_t>(std::llround(scenarios[i].duration_s / scenarios[i].robot.plant.dt));
      runs[i].records.resize(Recorder<Signals<Scalar>>::capacity_for(ticks, decimation));
      Recorder<Signals<Scalar>> recorder(runs[i].records, decimation);
      auto& summary = runs[i].summary;
      robot->run(scenarios[i].duration_s, [&](const Signals<Scalar>& r) noexcept {
        recorder(r);
        summary(r);
      });
      runs[i].records.resize(recorder.size());
      runs[i].ok = true;
    }
  };
  const unsigned count = std::max(1u, threads != 0 ? threads : std::thread::hardware_concurrency());
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < count; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  return runs;
}

}  // namespace mobarm::host
