// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// What a run hands back to Python, shared by every way of running the robot (bindings/robot.cpp's
// run() and run_realtime(), bindings/hil.cpp's runs over the controller link): the recorded
// signals with their summary, the pacing options as the caller spells them, and the pacer's
// statistics as a dict.
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>

#include "common.hpp"
#include "mobarm/core/ticks.hpp"
#include "mobarm/host/realtime.hpp"
#include "mobarm/host/run_summary.hpp"
#include "mobarm/host/signal_table.hpp"
#include "mobarm/robot/scenario.hpp"

#include <sched.h>

namespace mobarm::bindings {

/// A run's scenario, its recorded signals and their summary (mobarm.Result wraps it).
struct RunResult {
  robot::Scenario scenario;
  host::SignalTable<double> table;
  std::unique_ptr<host::RunSummary> summary;
};

/// The ticks of a run of `duration_arg` seconds (None: the scenario's) at `dt`: at least one.
inline std::int64_t run_ticks_arg(const py::object& duration_arg, double scenario_duration, double dt) {
  const double duration = duration_arg.is_none() ? scenario_duration : real_arg("duration_s", duration_arg);
  if (!(duration > 0.0)) throw ParameterError(Error{ErrorCode::kNotPositive, "duration_s", duration});
  const auto ticks = unwrap(ticks_for("duration_s", duration, dt));
  if (ticks == 0)
    throw ParameterError(
        Error{ErrorCode::kOutOfRange, "duration_s", duration, dt, std::numeric_limits<double>::infinity()});
  return ticks;
}

/// The pacer's options from the caller's arguments, each checked: the period whole ticks of `dt`
/// from one tick to an hour (None: one tick), the overrun policy by name, the SCHED_FIFO priority
/// 0..99, the memory lock a bool, the CPU None or an index.
inline host::RealtimeOptions pacing_arg(double dt, const py::object& period_arg, const py::object& overrun_arg,
                                        const py::object& priority_arg, const py::object& lock_arg,
                                        const py::object& cpu_arg) {
  host::RealtimeOptions options;
  const double period = period_arg.is_none() ? dt : real_arg("period_s", period_arg);
  // The period is whole ticks (the deadlines fall on ticks), from one tick to an hour.
  const auto period_ticks = unwrap(ticks_for("period_s", period, dt));
  if (!(period > 0.0) || period_ticks < 1 || period_ticks > static_cast<std::int64_t>(std::llround(3600.0 / dt)) ||
      std::abs(static_cast<double>(period_ticks) * dt - period) > 1e-9 * period)
    reject_argument("period_s", period_arg,
                    ("a whole number of ticks of dt = " + std::to_string(dt) + " s, up to 3600 s").c_str());
  options.period_s = static_cast<double>(period_ticks) * dt;
  options.overrun = choice_arg("overrun", overrun_arg, host::kOverrunNames) == "skip" ? host::OverrunPolicy::kSkip
                                                                                      : host::OverrunPolicy::kCatchUp;
  options.priority = static_cast<int>(count_arg("priority", priority_arg, 0, 99));
  options.lock_memory = bool_arg("lock_memory", lock_arg);
  options.cpu = cpu_arg.is_none() ? -1 : static_cast<int>(count_arg("cpu", cpu_arg, 0, CPU_SETSIZE - 1));
  return options;
}

/// The pacer's statistics, with the options and what was granted, as a dict.
inline py::dict realtime_stats_dict(const host::RealtimeStats& st, const host::RealtimeOptions& options,
                                    const host::RealtimeSetup& setup) {
  py::dict d;
  d["periods"] = st.periods;
  d["misses"] = st.misses;
  d["skipped"] = st.skipped;
  d["lateness_p50_s"] = st.lateness_p50_s;
  d["lateness_p99_s"] = st.lateness_p99_s;
  d["lateness_p999_s"] = st.lateness_p999_s;
  d["lateness_max_s"] = st.lateness_max_s;
  d["longest_overrun_s"] = st.longest_overrun_s;
  d["wall_s"] = st.wall_s;
  d["simulated_s"] = st.simulated_s;
  d["real_time_factor"] = st.real_time_factor;
  d["period_s"] = options.period_s;
  d["overrun"] = std::string(host::kOverrunNames[static_cast<std::size_t>(options.overrun)]);
  d["fifo"] = setup.fifo;
  d["memory_locked"] = setup.memory_locked;
  d["pinned"] = setup.pinned;
  d["timer_slack_set"] = setup.slack_set;
  d["refused"] = setup.refused;
  return d;
}

}  // namespace mobarm::bindings
