// SPDX-License-Identifier: BSD-3-Clause
// The composed robot (MobileManipulator) and the fault bits.  Marshalling only: its records are
// bindings/records.cpp's, scenarios bindings/scenario.cpp's, the plant alone bindings/plant.cpp's.
#include <atomic>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "common.hpp"
#include "mobarm/host/batch.hpp"
#include "mobarm/host/realtime.hpp"
#include "mobarm/host/run_summary.hpp"
#include "mobarm/host/signal_table.hpp"
#include "mobarm/robot/command.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/scenario.hpp"
#include "mobarm/robot/scenario_schema.hpp"
#include "runs.hpp"
#include "steppers.hpp"

namespace mobarm::bindings {
namespace {

using robot::Scenario;
using Manipulator = robot::MobileManipulator<double>;
using Record = robot::Signals<double>;

/// run_scenarios' `refused`: what a refused scenario does.
constexpr std::array<std::string_view, 2> kRefusedChoices{"raise", "record"};

/// The robot with the scenario it was built from (the summary reads the targets).
struct PyRobot {
  Scenario scenario;
  Manipulator robot;
  BusyFlag busy;
  PyRobot(const Scenario& s, Manipulator&& m) : scenario(s), robot(std::move(m)) {}
  BusyFlag::Hold hold() { return {busy, "MobileManipulator"}; }
};

PyObject* step_robot(PyObject* self, PyObject* const*, size_t nargsf, PyObject* kwnames) {
  auto& s = *reinterpret_cast<Stepper*>(self);
  auto& r = *static_cast<PyRobot*>(s.target);
  if ((kwnames && PyTuple_GET_SIZE(kwnames)) || PyVectorcall_NARGS(nargsf) != 0) {
    PyErr_SetString(PyExc_TypeError, "step(): expected no arguments (set the command views, then step)");
    return nullptr;
  }
  if (!r.busy.try_acquire()) {
    PyErr_SetString(PyExc_RuntimeError, BusyFlag::in_use_message("MobileManipulator").c_str());
    return nullptr;
  }
  r.robot.step();
  r.busy.release();
  Py_RETURN_NONE;
}

}  // namespace

void bind_robot(py::module_& m) {
  init_steppers(m);

  py::class_<PyRobot>(m, "MobileManipulator",
                      "The composed closed loop at a fixed dt: waypoint base, wheel PI, servo joints, supervisor.")
      .def(py::init([](const py::object& scenario) {
             Scenario s = scenario_arg(scenario);
             return std::make_unique<PyRobot>(s, unwrap(Manipulator::create(s)));
           }),
           py::arg("scenario") = "paper", "From a preset name or a scenario dict (mobarm.load_scenario).")
      .def(
          "step",
          [](PyRobot& r) {
            const auto hold = r.hold();
            r.robot.step();
          },
          "One tick. Read the tick's record from `last` (a view, valid until the next step); step()\n"
          "itself returns nothing so that a Python loop pays only for the call.")
      .def(
          "step",
          [](PyRobot& r, const py::object& n_arg) {
            const std::int64_t n = count_arg("n", n_arg, 0, std::numeric_limits<std::int64_t>::max());
            const auto hold = r.hold();
            Interruption interruption;
            bool interrupted = false;
            {
              py::gil_scoped_release release;
              for (std::int64_t done = 0; done < n;) {
                const std::int64_t chunk = std::min<std::int64_t>(n - done, kTicksPerSignalCheck);
                r.robot.step(chunk);
                done += chunk;
                if (done < n && interruption.poll()) {
                  interrupted = true;
                  break;
                }
              }
            }
            if (interrupted) interruption.raise("step");
          },
          py::arg("n"), "n ticks in C++ (the GIL released; Ctrl-C stops it).")
      .def(
          "stepper", [](const py::object& self) { return make_stepper(self, &self.cast<PyRobot&>(), step_robot); },
          "The step as a native callable for per-step loops: step = robot.stepper(); step() costs about\n"
          "one bare call more than the C++ tick (set the `command` views between calls).")
      .def_property(
          "command_level", [](PyRobot& r) { return std::string(robot::command_level_name(r.robot.command().level)); },
          [](PyRobot& r, const std::string& name) {
            const auto level = robot::command_level_by_name(name);
            if (!level)
              throw BadArgument("command_level = '" + name +
                                "': expected 'scenario', 'plant_inputs', 'setpoints' or 'task'");
            const auto hold = r.hold();
            r.robot.command().level = *level;
          },
          "What drives the robot: 'scenario' (its own loop, default), 'plant_inputs', 'setpoints' or\n"
          "'task'; the values of the level are the writable views in `command`.")
      .def_property_readonly(
          "command",
          [](py::object self) {
            // Made per access (not cached in the object: the views own a reference to it).
            auto& c = self.cast<PyRobot&>().robot.command();
            py::dict views;
            robot::for_each_command_field<double>([&](const auto& f) {
              views[py::str(std::string(f.name))] =
                  double_view(self, (c.*(f.member)).data(), py::ssize_t(f.width), true);
            });
            return py::module_::import("types").attr("SimpleNamespace")(**views);
          },
          "Writable float64 views on the C++ command (robot/command.hpp): wheel_voltage (2) and\n"
          "servo_command (4) for 'plant_inputs'; wheel_reference (2) and joint_reference (4) for\n"
          "'setpoints'; twist (v, omega), tool_point (3, arm frame) and gripper (1) for 'task'.\n"
          "Keep the namespace (cmd = robot.command), write into its views (cmd.twist[:] = v, w) and call\n"
          "step(): no conversion per call.")
      .def(
          "reset",
          [](PyRobot& r) {
            const auto hold = r.hold();
            r.robot.reset();
          },
          "Back to t = 0.")
      .def(
          "run",
          [](PyRobot& self, const py::object& duration_s, const py::object& decimation_arg,
             const py::object& max_record_bytes_arg, const py::object& cancel) {
            const auto hold = self.hold();
            Interruption interruption(cancel);
            const auto ticks = run_ticks_arg(duration_s, self.scenario.duration_s, self.robot.dt());
            const double duration = static_cast<double>(ticks) * self.robot.dt();
            const std::int64_t decimation =
                count_arg("decimation", decimation_arg, 1, std::numeric_limits<std::int64_t>::max());
            const double max_record_bytes = real_arg("max_record_bytes", max_record_bytes_arg);
            auto out = std::make_unique<RunResult>();
            out->scenario = self.scenario;
            out->summary = std::make_unique<host::RunSummary>(out->scenario);
            out->table.reserve(unwrap(host::SignalTable<double>::plan_rows(ticks, decimation, max_record_bytes)));
            bool interrupted = false;
            {
              py::gil_scoped_release release;
              std::int64_t k = 0;
              auto& table = out->table;
              auto& summary = *out->summary;
              self.robot.run(duration, [&](const Record& r) {
                summary(r);
                if (k % decimation == 0) table.append(r);  // reserved: never reallocates
                if (++k % kTicksPerSignalCheck == 0 && interruption.poll()) {
                  interrupted = true;
                  return false;
                }
                return true;
              });
            }
            if (interrupted) interruption.raise("run");
            return out;
          },
          py::arg("duration_s") = py::none(), py::arg("decimation") = 1,
          py::arg("max_record_bytes") = host::kDefaultMaxRecordBytes, py::arg("cancel") = py::none(),
          "Runs in C++ with the GIL released, from the current state, for duration_s [s] (default: the\n"
          "scenario's); records every `decimation`-th tick. A recording above max_record_bytes is refused\n"
          "before the run. Ctrl-C stops it (KeyboardInterrupt), so does setting `cancel` (a\n"
          "threading.Event; mobarm.Cancelled), each within about 10 ms.")
      .def(
          "run_realtime",
          [](PyRobot& self, const py::object& duration_s, const py::object& decimation_arg,
             const py::object& period_arg, const py::object& overrun_arg, const py::object& priority_arg,
             const py::object& lock_arg, const py::object& cpu_arg, const py::object& max_record_bytes_arg,
             const py::object& cancel, const py::object& progress) {
            const auto hold = self.hold();
            Interruption interruption(cancel);
            const double dt = self.robot.dt();
            const auto ticks = run_ticks_arg(duration_s, self.scenario.duration_s, dt);
            const std::int64_t decimation =
                count_arg("decimation", decimation_arg, 1, std::numeric_limits<std::int64_t>::max());
            const double max_record_bytes = real_arg("max_record_bytes", max_record_bytes_arg);
            const host::RealtimeOptions options =
                pacing_arg(dt, period_arg, overrun_arg, priority_arg, lock_arg, cpu_arg);
            const auto period_ticks = static_cast<std::int64_t>(std::llround(options.period_s / dt));
            if (!progress.is_none() && !PyCallable_Check(progress.ptr()))
              reject_argument("progress", progress, "a callable taking the statistics so far (a dict)");
            auto out = std::make_unique<RunResult>();
            out->scenario = self.scenario;
            out->summary = std::make_unique<host::RunSummary>(out->scenario);
            out->table.reserve(unwrap(host::SignalTable<double>::plan_rows(ticks, decimation, max_record_bytes)));
            host::Pacer pacer(options);
            host::RealtimeSetup setup;
            host::RealtimeStats stats;
            bool interrupted = false;
            bool progress_failed = false;
            auto stats_dict = [&](const host::RealtimeStats& st) { return realtime_stats_dict(st, options, setup); };
            {
              py::gil_scoped_release release;
              setup = pacer.prepare();
              std::int64_t k = 0;
              auto& table = out->table;
              auto& summary = *out->summary;
              // Ctrl-C and `cancel` asked about every 10 ms of simulated time, progress every second.
              const std::int64_t check_every = std::max<std::int64_t>(1, std::llround(0.01 / dt));
              const std::int64_t progress_every = std::max<std::int64_t>(1, std::llround(1.0 / dt));
              pacer.start();
              self.robot.run(static_cast<double>(ticks) * dt, [&](const Record& r) {
                summary(r);
                if (k % decimation == 0) table.append(r);  // reserved: never reallocates
                ++k;
                if (k % period_ticks == 0) pacer.wait();
                if (k % check_every == 0 && interruption.poll()) {
                  interrupted = true;
                  return false;
                }
                if (!progress.is_none() && k % progress_every == 0) {
                  const auto now = pacer.stats();
                  py::gil_scoped_acquire acquire;
                  try {
                    progress(stats_dict(now));
                  } catch (py::error_already_set& e) {
                    if (e.matches(PyExc_KeyboardInterrupt)) {  // Ctrl-C while progress() ran: as any other
                      interrupted = true;
                      return false;
                    }
                    e.restore();
                    progress_failed = true;
                    return false;
                  }
                }
                return true;
              });
              stats = pacer.stats();
              pacer.release(setup);
            }
            if (progress_failed) throw py::error_already_set();
            // Ctrl-C ends a paced run as its caller asked for it to end: with what ran and the
            // statistics so far, not an exception (any other error raised while polling stays one).
            if (PyErr_Occurred()) {
              if (!PyErr_ExceptionMatches(PyExc_KeyboardInterrupt)) throw py::error_already_set();
              PyErr_Clear();
            }
            auto d = stats_dict(stats);
            d["interrupted"] = interrupted;
            return py::make_tuple(py::cast(std::move(out)), d);
          },
          py::arg("duration_s") = py::none(), py::arg("decimation") = 1, py::arg("period_s") = py::none(),
          py::arg("overrun") = "catch_up", py::arg("priority") = 0, py::arg("lock_memory") = false,
          py::arg("cpu") = py::none(), py::arg("max_record_bytes") = host::kDefaultMaxRecordBytes,
          py::arg("cancel") = py::none(), py::arg("progress") = py::none(),
          "run() paced to the wall clock (host/realtime.hpp): a deadline every period_s (default dt; whole\n"
          "ticks), absolute on CLOCK_MONOTONIC; `overrun` 'catch_up' (keep every deadline) or 'skip' (drop\n"
          "those past); SCHED_FIFO at `priority` (1..99; 0: not asked), mlockall (`lock_memory`) and CPU\n"
          "pinning (`cpu`) where the process is allowed, what was refused in the statistics' `refused`.\n"
          "Returns (RunResult, statistics: lateness percentiles, deadline misses, longest overrun,\n"
          "real-time factor, what was granted). Ctrl-C or `cancel` stops it within 10 ms of simulated time\n"
          "and returns what ran, with `interrupted` True; `progress(statistics)` is called every simulated\n"
          "second.")
      .def_property_readonly(
          "time_s",
          [](PyRobot& r) {
            const auto hold = r.hold();
            return r.robot.time_s();
          },
          "Simulated time [s] (tick x dt).")
      .def_property_readonly(
          "tick",
          [](PyRobot& r) {
            const auto hold = r.hold();
            return r.robot.tick();
          },
          "Ticks taken since reset.")
      .def_property_readonly(
          "dt", [](const PyRobot& r) { return r.robot.dt(); }, "The tick [s].")
      .def_property_readonly(
          "scenario", [](const PyRobot& r) { return scenario_to_dict(r.scenario); },
          "The scenario it was built from, as a dict.")
      .def_property_readonly(
          "last",
          [](PyRobot& r) -> const Record& {
            const auto hold = r.hold();
            return r.robot.last();
          },
          py::return_value_policy::reference_internal, "The record of the last tick.");

  m.attr("BATCH_ROBOTS") = robot::kBatchRobots;
  m.attr("REFUSED_CHOICES") = py::make_tuple(std::string(kRefusedChoices[0]), std::string(kRefusedChoices[1]));
  m.attr("ENGINES") = py::make_tuple(std::string(host::kEngineNames[0]), std::string(host::kEngineNames[1]));
  m.def(
      "run_scenarios",
      [](const py::object& scenarios, const py::object& duration_s, const py::object& decimation_arg,
         const py::object& engine_arg, const py::object& threads_arg, const py::object& max_record_bytes_arg,
         const py::object& cancel, const py::object& refused_arg) {
        if (py::isinstance<py::str>(scenarios) || py::isinstance<py::dict>(scenarios) ||
            !py::isinstance<py::sequence>(scenarios))
          reject_argument("scenarios", scenarios, "a list of scenarios (preset names or dicts)");
        const auto engine = *host::engine_by_name(choice_arg("engine", engine_arg, host::kEngineNames));
        const auto threads = static_cast<unsigned>(count_arg("threads", threads_arg, 1, 256));
        const std::int64_t decimation =
            count_arg("decimation", decimation_arg, 1, std::numeric_limits<std::int64_t>::max());
        const double max_record_bytes = real_arg("max_record_bytes", max_record_bytes_arg);
        // 'raise': every run built before any starts, the first refused raising its error (each
        // run built twice); 'record': each built once, as it starts, a refused one's entry its error.
        const bool record_refused = choice_arg("refused", refused_arg, kRefusedChoices) == "record";
        const auto list = py::reinterpret_borrow<py::sequence>(scenarios);
        std::vector<Scenario> parsed;
        parsed.reserve(py::len(list));
        for (const auto& item : list) parsed.push_back(scenario_arg(py::reinterpret_borrow<py::object>(item)));
        if (!duration_s.is_none()) {
          const double duration = real_arg("duration_s", duration_s);
          if (!(duration > 0.0)) throw ParameterError(Error{ErrorCode::kNotPositive, "duration_s", duration});
          for (auto& s : parsed) s.duration_s = duration;
        }
        std::vector<std::unique_ptr<RunResult>> results(parsed.size());
        std::vector<RunResult*> out(parsed.size());
        std::vector<std::optional<Error>> refused(parsed.size());
        std::vector<std::size_t> planned;  // the runs handed to run_each, in order
        for (std::size_t i = 0; i < parsed.size(); ++i) {
          if (!record_refused) (void)unwrap(Manipulator::create(parsed[i]));
          const auto ticks = Manipulator::run_ticks(parsed[i]);
          auto rows = ticks ? host::SignalTable<double>::plan_rows(ticks.value(), decimation, max_record_bytes)
                            : Expected<std::size_t>(ticks.error());
          if (!rows) {
            if (!record_refused) throw_error(rows.error());
            refused[i] = rows.error();
            continue;
          }
          planned.push_back(i);
          auto r = std::make_unique<RunResult>();
          r->scenario = parsed[i];
          r->summary = std::make_unique<host::RunSummary>(r->scenario);
          r->table.reserve(rows.value());
          out[i] = r.get();
          results[i] = std::move(r);
        }
        Interruption interruption(cancel);
        std::atomic<bool> interrupted{false};
        {
          py::gil_scoped_release release;
          std::vector<Scenario> runnable;
          runnable.reserve(planned.size());
          for (std::size_t i : planned) runnable.push_back(std::move(parsed[i]));
          std::vector<host::RunSummary*> summaries;
          summaries.reserve(planned.size());
          for (std::size_t i : planned) summaries.push_back(out[i]->summary.get());
          const auto errors = host::run_summarized<double>(
              runnable, engine, threads, summaries, decimation,
              [&](std::size_t k, const Record& r) {
                out[planned[k]]->table.append(r);  // every decimation-th record; reserved: never reallocates
              },
              [&, calls = std::int64_t{0}](unsigned worker) mutable {
                // Python is asked about every kTicksPerSignalCheck ticks, by the calling thread only.
                if (worker == 0 && ++calls % (kTicksPerSignalCheck / host::kTicksPerStopCheck) == 0 &&
                    interruption.poll())
                  interrupted = true;
                return interrupted.load();
              });
          for (std::size_t k = 0; k < errors.size(); ++k) refused[planned[k]] = errors[k];
        }
        if (interrupted) interruption.raise("run_scenarios");
        py::list runs;
        for (std::size_t i = 0; i < results.size(); ++i) {
          if (refused[i]) {
            if (!record_refused) throw_error(*refused[i]);  // not reached: every run was built above
            runs.append(error_object(*refused[i]));
          } else {
            runs.append(py::cast(std::move(results[i])));
          }
        }
        return runs;
      },
      py::arg("scenarios"), py::kw_only(), py::arg("duration_s") = py::none(), py::arg("decimation") = 1,
      py::arg("engine") = "exact", py::arg("threads") = 1, py::arg("max_record_bytes") = host::kDefaultMaxRecordBytes,
      py::arg("cancel") = py::none(), py::arg("refused") = "raise",
      "Runs every scenario (each for its own duration, or duration_s) in C++ with the GIL released, on\n"
      "`threads` threads, and returns a RunResult per scenario, in order. engine='exact' steps one\n"
      "MobileManipulator per run; 'batched' steps BATCH_ROBOTS runs at a time in vector lanes (the same\n"
      "results within rounding; encoder wheel feedback runs exactly). Every scenario is checked before\n"
      "any runs (refused='raise'): the first refused raises its error; with refused='record' each run is\n"
      "built once, as it starts, and a refused run's entry is its error (a ParameterError or\n"
      "UnreachableError instance) instead of a RunResult. Ctrl-C or `cancel` stops it within about 10 ms.");

  m.attr("FAULT_NON_FINITE_INPUT") = static_cast<unsigned>(robot::kFaultNonFiniteInput);
  m.attr("FAULT_TOOL_POINT_UNAVAILABLE") = static_cast<unsigned>(robot::kFaultToolPointUnavailable);
  m.attr("FAULT_NON_FINITE_STATE") = static_cast<unsigned>(robot::kFaultNonFiniteState);
  m.attr("FAULT_INTEGRATOR_FAILED") = static_cast<unsigned>(robot::kFaultIntegratorFailed);
  m.attr("FAULT_COMMAND_UNREACHABLE") = static_cast<unsigned>(robot::kFaultCommandUnreachable);
  m.attr("FAULT_NON_FINITE_COMMAND") = static_cast<unsigned>(robot::kFaultNonFiniteCommand);
  m.attr("FAULT_CONTROLLER_SILENT") = static_cast<unsigned>(robot::kFaultControllerSilent);
}

}  // namespace mobarm::bindings
