// SPDX-License-Identifier: BSD-3-Clause
// The composed robot, the plant-only robot and run results.  Marshalling only: the signals come
// from robot/signals.hpp and the column store from host/signal_table.hpp; scenarios are
// bindings/scenario.cpp's.
#include <atomic>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "common.hpp"
#include "runs.hpp"

#include <structmember.h>  // after Python.h (through pybind11)
#include "mobarm/host/batch.hpp"
#include "mobarm/host/realtime.hpp"
#include "mobarm/host/run_summary.hpp"
#include "mobarm/host/signal_table.hpp"
#include "mobarm/robot/command.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/robot_plant.hpp"
#include "mobarm/robot/scenario.hpp"
#include "mobarm/robot/scenario_schema.hpp"

namespace mobarm::bindings {
namespace {

using robot::Scenario;
using Manipulator = robot::MobileManipulator<double>;
using Record = robot::Signals<double>;
using Plant = robot::RobotPlant<double>;

// ---------------------------------------------------------------------------------------------
// Run results: the table's columns as read-only numpy views.

template <class T>
py::array view(const py::object& owner, const std::vector<T>& v, std::size_t rows, std::size_t k) {
  std::vector<py::ssize_t> shape{static_cast<py::ssize_t>(rows)};
  std::vector<py::ssize_t> strides{static_cast<py::ssize_t>(k * sizeof(T))};
  if (k > 1) {
    shape.push_back(static_cast<py::ssize_t>(k));
    strides.push_back(sizeof(T));
  }
  py::array a(py::dtype::of<T>(), shape, strides, v.data(), owner);
  // Views into the result are read-only: the C++ object owns the data.
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

/// The summary's vectors with one entry per element of a scenario list (the others have a fixed
/// length): what a sweep store's layout is worked out from, without running anything.
py::dict summary_entries() {
  py::dict d;
  host::for_each_summary_field([&](const auto& f) {
    if (f.length != host::SummaryLength::kFixed)
      d[std::string(f.name).c_str()] = std::string(host::kSummaryLengthLists[static_cast<std::size_t>(f.length)]);
  });
  return d;
}

/// The numpy dtype a summary figure is stored as (a mode as its name).
template <class Value>
const char* summary_dtype() {
  if constexpr (std::is_enum_v<Value>)
    return "<U16";
  else if constexpr (std::is_integral_v<Value>)
    return "i8";
  else
    return "f8";
}

/// Every figure of the summary as (name, unit, description, entries, dtype): entries is the
/// array's size, or the scenario list it has one entry per element of ("waypoints", "arm_targets").
py::list summary_fields() {
  py::list out;
  host::for_each_summary_field([&](const auto& f) {
    using Value = std::remove_cvref_t<decltype(std::declval<host::RunSummary>().*(f.member))>;
    py::object entries;
    if constexpr (std::is_arithmetic_v<Value> || std::is_enum_v<Value>) {
      entries = py::int_(0);
      out.append(py::make_tuple(std::string(f.name), std::string(f.unit), std::string(f.description), entries,
                                summary_dtype<Value>()));
    } else {
      if (f.length == host::SummaryLength::kFixed)
        entries = py::int_(std::tuple_size_v<Value>);
      else
        entries = py::str(std::string(host::kSummaryLengthLists[static_cast<std::size_t>(f.length)]));
      out.append(py::make_tuple(std::string(f.name), std::string(f.unit), std::string(f.description), entries,
                                summary_dtype<typename Value::value_type>()));
    }
  });
  return out;
}

/// The summary as a dict, one key per figure of host::summary_fields(): numbers as Python numbers,
/// the mode as its name, vectors as lists of their entries in use.
py::dict summary_dict(const host::RunSummary& r) {
  py::dict d;
  host::for_each_summary_field([&](const auto& f) {
    const auto& value = r.*(f.member);
    using Value = std::remove_cvref_t<decltype(value)>;
    if constexpr (std::is_enum_v<Value>) {
      d[std::string(f.name).c_str()] = control::mode_name(value);
    } else if constexpr (std::is_arithmetic_v<Value>) {
      d[std::string(f.name).c_str()] = value;
    } else {
      const std::size_t n = host::summary_entries(f, r);
      d[std::string(f.name).c_str()] = std::vector<typename Value::value_type>(value.begin(), value.begin() + n);
    }
  });
  return d;
}

/// The robot with the scenario it was built from (the summary reads the targets).
struct PyRobot {
  Scenario scenario;
  Manipulator robot;
  BusyFlag busy;
  PyRobot(const Scenario& s, Manipulator&& m) : scenario(s), robot(std::move(m)) {}
  BusyFlag::Hold hold() { return {busy, "MobileManipulator"}; }
};

struct PyPlant {
  Plant plant;
  BusyFlag busy;
  robot::PlantInputs<double> inputs;  // what step() without arguments applies (the `inputs` view)
  explicit PyPlant(Plant&& p) : plant(std::move(p)) {}
  BusyFlag::Hold hold() { return {busy, "RobotPlant"}; }
};

// The zero-copy views below read these structs as arrays of doubles, the components of their
// schemas in order (tests/robot/test_robot_plant.cpp checks the order).
constexpr py::ssize_t kInputWidth =
    py::ssize_t(plant_width<robot::PlantInputs<double>>(robot::plant_input_fields<double>()));
constexpr py::ssize_t kOutputWidth =
    py::ssize_t(plant_width<robot::PlantOutputs<double>>(robot::plant_output_fields<double>()));
static_assert(sizeof(robot::PlantInputs<double>) == std::size_t(kInputWidth) * sizeof(double));
static_assert(sizeof(robot::PlantOutputs<double>) == std::size_t(kOutputWidth) * sizeof(double));

/// A writable or read-only float64 view of `n` doubles at `data`, kept alive by `owner`.
py::array double_view(const py::object& owner, const double* data, py::ssize_t n, bool writable) {
  py::array a(py::dtype::of<double>(), {n}, {py::ssize_t(sizeof(double))}, data, owner);
  if (!writable) py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

/// Ticks between two looks at Ctrl-C while the GIL is released (about 10 ms of simulation work).
constexpr std::int64_t kTicksPerSignalCheck = 1 << 17;

// ---------------------------------------------------------------------------------------------
// Steppers: the per-step call of a Python controller loop as a native vectorcall object, so that a
// step costs about one bare call (pybind11's dispatcher, which matches overloads and converts
// arguments generically, is what a per-step loop would otherwise pay for).

struct Stepper {
  PyObject_HEAD vectorcallfunc vectorcall;
  PyObject* owner;  // the RobotPlant / MobileManipulator, kept alive
  void* target;     // its PyPlant / PyRobot
};

PyObject* parameter_error_type = nullptr;  // mobarm.ParameterError, set by bind_robot

/// args[i] as a double (int, float, numpy scalar; not bool), or a ParameterError naming it.
bool read_number(PyObject* value, const char* name, double& out) {
  if (!PyBool_Check(value)) {
    out = PyFloat_AsDouble(value);
    if (!(out == -1.0 && PyErr_Occurred())) return true;
    PyErr_Clear();
  }
  const std::string text = py::repr(py::handle(value)).cast<std::string>();
  PyErr_SetString(parameter_error_type, (std::string(name) + " = " + text + ": expected a number").c_str());
  return false;
}

/// The plant inputs component by component as the schema names them ("voltages[right]", ...,
/// "servo_commands[gripper]"), in PlantInputs' memory order (what the inputs view relies on).
const std::array<std::string, kInputWidth>& plant_input_names() {
  static const auto names = [] {
    std::array<std::string, kInputWidth> out;
    std::size_t i = 0;
    std::apply(
        [&](const auto&... f) {
          (
              [&] {
                constexpr std::size_t n = robot::plant_width_v<decltype(f), robot::PlantInputs<double>>;
                for (std::size_t k = 0; k < n; ++k)
                  out[i++] = std::string(f.name) + "[" + std::string(f.labels[k]) + "]";
              }(),
              ...);
        },
        robot::plant_input_fields<double>());
    return out;
  }();
  return names;
}

PyObject* step_plant(PyObject* self, PyObject* const* args, size_t nargsf, PyObject* kwnames) {
  auto& s = *reinterpret_cast<Stepper*>(self);
  auto& p = *static_cast<PyPlant*>(s.target);
  const Py_ssize_t n = PyVectorcall_NARGS(nargsf);
  const auto& names = plant_input_names();
  if ((kwnames && PyTuple_GET_SIZE(kwnames)) || (n != 0 && n != kInputWidth)) {
    std::string listed;
    for (const auto& name : names) listed += (listed.empty() ? "" : ", ") + name;
    PyErr_SetString(PyExc_TypeError, ("step(): expected no arguments (the inputs view) or " +
                                      std::to_string(kInputWidth) + " numbers (" + listed + ")")
                                         .c_str());
    return nullptr;
  }
  double v[kInputWidth];
  for (Py_ssize_t i = 0; i < n; ++i)
    if (!read_number(args[i], names[std::size_t(i)].c_str(), v[i])) return nullptr;
  if (!p.busy.try_acquire()) {
    PyErr_SetString(PyExc_RuntimeError, BusyFlag::in_use_message("RobotPlant").c_str());
    return nullptr;
  }
  // Written as the inputs view writes them: the record is kInputWidth doubles in schema order.
  if (n == kInputWidth) std::copy(v, v + kInputWidth, reinterpret_cast<double*>(&p.inputs));
  const std::uint32_t faults = p.plant.step(p.inputs);
  p.busy.release();
  return PyLong_FromUnsignedLong(faults);
}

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

void stepper_dealloc(PyObject* self) {
  PyTypeObject* type = Py_TYPE(self);
  Py_XDECREF(reinterpret_cast<Stepper*>(self)->owner);
  type->tp_free(self);
  Py_DECREF(type);
}

PyMemberDef stepper_members[] = {{"__vectorcalloffset__", T_PYSSIZET, offsetof(Stepper, vectorcall), READONLY, nullptr},
                                 {nullptr, 0, 0, 0, nullptr}};

PyType_Slot stepper_slots[] = {
    {Py_tp_dealloc, reinterpret_cast<void*>(stepper_dealloc)},
    {Py_tp_call, reinterpret_cast<void*>(PyVectorcall_Call)},
    {Py_tp_members, stepper_members},
    {Py_tp_doc, const_cast<char*>("The step of one object as a native callable (see RobotPlant.stepper).")},
    {0, nullptr}};

PyType_Spec stepper_spec = {"mobarm._core.Stepper", sizeof(Stepper), 0, Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_VECTORCALL,
                            stepper_slots};

PyTypeObject* stepper_type = nullptr;

py::object make_stepper(const py::object& owner, void* target, vectorcallfunc call) {
  auto* s = PyObject_New(Stepper, stepper_type);
  if (!s) throw py::error_already_set();
  s->vectorcall = call;
  s->owner = owner.inc_ref().ptr();
  s->target = target;
  return py::reinterpret_steal<py::object>(reinterpret_cast<PyObject*>(s));
}

}  // namespace

void bind_robot(py::module_& m) {
  parameter_error_type = m.attr("ParameterError").ptr();
  stepper_type = reinterpret_cast<PyTypeObject*>(PyType_FromSpec(&stepper_spec));
  if (!stepper_type) throw py::error_already_set();
  m.attr("Stepper") = py::reinterpret_borrow<py::object>(reinterpret_cast<PyObject*>(stepper_type));

  py::enum_<control::Mode> mode(m, "Mode", "Supervisor mode (the `mode` signal).");
  for (std::size_t i = 0; i < control::kModeNames.size(); ++i)
    mode.value(control::kModeNames[i], static_cast<control::Mode>(i));

  auto signals =
      py::class_<Record>(m, "Signals", "One tick of the closed loop (SI units; wheel pairs are (right, left)).");
  robot::for_each_signal<double>([&](const auto& field) {
    const auto member = field.member;
    signals.def_property_readonly(
        std::string(field.name).c_str(), [member](const Record& r) { return r.*member; },
        (std::string(field.description) + " [" + std::string(field.unit) + "]").c_str());
  });
  m.def(
      "signal_fields",
      [] {
        py::list out;
        robot::for_each_signal<double>([&](const auto& f) {
          py::list labels;
          for (std::size_t i = 0; i < robot::signal_width_v<std::remove_cvref_t<decltype(f)>>; ++i)
            labels.append(std::string(f.labels[i]));
          out.append(py::make_tuple(std::string(f.name), std::string(f.unit), std::string(f.description), labels));
        });
        return out;
      },
      "Every signal as (name, unit, description, column labels), in record order.");

  auto result = py::class_<RunResult>(m, "RunResult",
                                      "Signals of a run as read-only numpy views on C++-owned columns (no copy), one\n"
                                      "row per recorded tick; plus the run summary.");
  result
      .def_property_readonly(
          "rows", [](const RunResult& r) { return r.table.rows(); }, "Recorded ticks.")
      .def_property_readonly(
          "summary", [](const RunResult& r) { return summary_dict(*r.summary); },
          "The run summary (dict: switch, braking and done times, target errors, ...).")
      .def_property_readonly(
          "summary_text", [](const RunResult& r) { return host::format_summary(r.scenario, *r.summary); },
          "The run summary as the text `mobarm run` and the C++ demo print (one line per figure).")
      .def_property_readonly(
          "scenario", [](const RunResult& r) { return scenario_to_dict(r.scenario); },
          "The scenario that ran, as a dict (mobarm.load_scenario's form).")
      .def(
          "to_csv",
          [](const RunResult& r, const std::string& path) {
            if (auto e = r.table.write_csv(path); !e.empty()) {
              // A file that could not be written is the file system's refusal, not a bad parameter.
              PyErr_SetString(PyExc_OSError, e.c_str());
              throw py::error_already_set();
            }
          },
          py::arg("path"), "Writes the CSV (whole or not at all).");
  std::size_t index = 0;
  robot::for_each_signal<double>([&](const auto& field) {
    const std::size_t i = index++;
    result.def_property_readonly(
        std::string(field.name).c_str(),
        [i](const py::object& self) {
          const auto& table = self.cast<const RunResult&>().table;
          py::array out;
          std::size_t at = 0;
          table.for_each_column([&](const auto& f, const auto& column) {
            if (at++ == i)
              out = view(self, column, table.rows(), robot::signal_width_v<std::remove_cvref_t<decltype(f)>>);
          });
          return out;
        },
        (std::string(field.description) + " [" + std::string(field.unit) + "]").c_str());
  });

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
  m.attr("ENGINES") = py::make_tuple(std::string(host::kEngineNames[0]), std::string(host::kEngineNames[1]));
  m.def(
      "run_scenarios",
      [](const py::object& scenarios, const py::object& duration_s, const py::object& decimation_arg,
         const py::object& engine_arg, const py::object& threads_arg, const py::object& max_record_bytes_arg,
         const py::object& cancel) {
        if (py::isinstance<py::str>(scenarios) || py::isinstance<py::dict>(scenarios) ||
            !py::isinstance<py::sequence>(scenarios))
          reject_argument("scenarios", scenarios, "a list of scenarios (preset names or dicts)");
        const auto engine = *host::engine_by_name(choice_arg("engine", engine_arg, host::kEngineNames));
        const auto threads = static_cast<unsigned>(count_arg("threads", threads_arg, 1, 256));
        const std::int64_t decimation =
            count_arg("decimation", decimation_arg, 1, std::numeric_limits<std::int64_t>::max());
        const double max_record_bytes = real_arg("max_record_bytes", max_record_bytes_arg);
        const auto list = py::reinterpret_borrow<py::sequence>(scenarios);
        std::vector<Scenario> parsed;
        parsed.reserve(py::len(list));
        for (const auto& item : list) parsed.push_back(scenario_arg(py::reinterpret_borrow<py::object>(item)));
        if (!duration_s.is_none()) {
          const double duration = real_arg("duration_s", duration_s);
          if (!(duration > 0.0)) throw ParameterError(Error{ErrorCode::kNotPositive, "duration_s", duration});
          for (auto& s : parsed) s.duration_s = duration;
        }
        // Everything checked before any run starts: the first refused scenario raises its error.
        std::vector<std::unique_ptr<RunResult>> results;
        std::vector<RunResult*> out(parsed.size());
        for (std::size_t i = 0; i < parsed.size(); ++i) {
          (void)unwrap(Manipulator::create(parsed[i]));
          const auto ticks = unwrap(Manipulator::run_ticks(parsed[i]));
          auto r = std::make_unique<RunResult>();
          r->scenario = parsed[i];
          r->summary = std::make_unique<host::RunSummary>(r->scenario);
          r->table.reserve(unwrap(host::SignalTable<double>::plan_rows(ticks, decimation, max_record_bytes)));
          out[i] = r.get();
          results.push_back(std::move(r));
        }
        Interruption interruption(cancel);
        std::atomic<bool> interrupted{false};
        std::vector<std::int64_t> ticks(parsed.size(), 0);
        {
          py::gil_scoped_release release;
          const auto errors = host::run_each<double>(
              parsed, engine, threads,
              [&](std::size_t i, const Record& r) {
                out[i]->summary->operator()(r);
                if (ticks[i]++ % decimation == 0) out[i]->table.append(r);  // reserved: never reallocates
              },
              [&, calls = std::int64_t{0}](unsigned worker) mutable {
                // Python is asked about every kTicksPerSignalCheck ticks, by the calling thread only.
                if (worker == 0 && ++calls % (kTicksPerSignalCheck / host::kTicksPerStopCheck) == 0 &&
                    interruption.poll())
                  interrupted = true;
                return interrupted.load();
              });
          (void)errors;  // every scenario was accepted above
        }
        if (interrupted) interruption.raise("run_scenarios");
        py::list runs;
        for (auto& r : results) runs.append(py::cast(std::move(r)));
        return runs;
      },
      py::arg("scenarios"), py::kw_only(), py::arg("duration_s") = py::none(), py::arg("decimation") = 1,
      py::arg("engine") = "exact", py::arg("threads") = 1, py::arg("max_record_bytes") = host::kDefaultMaxRecordBytes,
      py::arg("cancel") = py::none(),
      "Runs every scenario (each for its own duration, or duration_s) in C++ with the GIL released, on\n"
      "`threads` threads, and returns a RunResult per scenario, in order. engine='exact' steps one\n"
      "MobileManipulator per run; 'batched' steps BATCH_ROBOTS runs at a time in vector lanes (the same\n"
      "results within rounding; encoder wheel feedback runs exactly). Every scenario is checked before\n"
      "any runs: the first refused raises its error. Ctrl-C or `cancel` stops it within about 10 ms.");

  using PyEncoder = robot::Encoder<double>;
  py::class_<PyEncoder>(m, "Encoder",
                        "One wheel encoder as the scenario's sensors.encoder.* fields describe it, at the\n"
                        "scenario's dt: the count from the continuous wheel angle and the speed estimate.")
      .def(py::init([](const py::object& scenario) {
             const Scenario s = scenario_arg(scenario);
             return unwrap(PyEncoder::create(s.robot.sensors.encoder, s.robot.plant.dt));
           }),
           py::arg("scenario") = "paper")
      .def(
          "run",
          [](PyEncoder& self, const py::object& wheel_angle, const py::object& voltage) {
            const auto a = column_of(wheel_angle, "wheel_angle (N,)");
            const auto u = column_of(voltage, "voltage (N,)");
            const py::ssize_t n = a.shape(0);
            if (u.shape(0) != n)
              throw ParameterError(Error{ErrorCode::kWrongSize, "voltage rows", double(u.shape(0)), double(n)});
            const double *pa = a.data(), *pu = u.data();
            // 1e12 rad is 1.6e11 turns: beyond it a double no longer resolves an edge of any disk.
            constexpr double kMaxAngle = 1e12;
            for (py::ssize_t k = 0; k < n; ++k) {
              if (!(std::abs(pa[k]) <= kMaxAngle))
                reject_argument(("wheel_angle[" + std::to_string(k) + "]").c_str(), py::float_(pa[k]),
                                "a finite angle within +-1e12 rad");
              if (!std::isfinite(pu[k]))
                reject_argument(("voltage[" + std::to_string(k) + "]").c_str(), py::float_(pu[k]), "a finite number");
            }
            py::array_t<std::int64_t> count(n);
            py::array_t<double> speed(n);
            std::int64_t* pc = count.mutable_data();
            double* ps = speed.mutable_data();
            {
              py::gil_scoped_release release;
              for (py::ssize_t k = 0; k < n; ++k) {
                pc[k] = self.update(pa[k], pu[k]);
                ps[k] = self.speed();
              }
            }
            py::dict out;
            out["count"] = count;
            out["speed"] = speed;
            return out;
          },
          py::arg("wheel_angle"), py::arg("voltage"),
          "Ticks k = 1..N: the wheel at wheel_angle[k] [rad] after voltage[k] [V] was applied over the\n"
          "tick (its sign is a single channel's direction); returns count (N,) and speed (N,) [rad/s].\n"
          "A non-finite angle, or one beyond +-1e12 rad, is refused.")
      .def(
          "reset",
          [](PyEncoder& self, const py::object& angle_arg) {
            const double angle = real_arg("angle", angle_arg);
            if (!(std::abs(angle) <= 1e12)) reject_argument("angle", angle_arg, "a finite angle within +-1e12 rad");
            self.reset(angle);
          },
          py::arg("angle") = 0.0, "At rest at `angle` [rad]: count and estimate zero.")
      .def_property_readonly("count", &PyEncoder::count, "Edges counted since reset.")
      .def_property_readonly("speed", &PyEncoder::speed, "The speed estimate in force [rad/s].")
      .def_property_readonly("resolution", &PyEncoder::resolution, "The counts-per-sample step 2 pi / (E Ts) [rad/s].")
      .def_property_readonly("edges_per_revolution", &PyEncoder::edges_per_revolution,
                             "Edges per revolution E = slots x edges_per_slot.")
      .def_property_readonly("sample_ticks", &PyEncoder::sample_ticks, "The speed estimate's sample period in ticks.");

  py::class_<PyPlant>(m, "RobotPlant",
                      "The robot without controllers: wheel voltages [V] and servo commands in; wheel speeds\n"
                      "[rad/s], servo angles [rad] and pose out. Close the loop with your own controller.")
      .def(py::init([](const py::object& scenario) {
             return std::make_unique<PyPlant>(
                 unwrap(Plant::create(Manipulator::plant_parameters(scenario_arg(scenario)))));
           }),
           py::arg("scenario") = "paper")
      .def(
          "step",
          [](PyPlant& self) {
            const auto hold = self.hold();
            return self.plant.step(self.inputs);
          },
          "One step with the values in the `inputs` view; returns the fault bits raised. The fast path\n"
          "for a Python controller: write plant.inputs[:] = u (or single entries), step(), read\n"
          "plant.outputs.")
      .def(
          "step",
          [](PyPlant& self, const py::object& voltages_arg, const py::object& servo_commands_arg) {
            const auto voltages = one_row(voltages_arg, "voltages (right, left)", 2);
            const auto servo_commands = one_row(servo_commands_arg, "servo_commands (4)", robot::kServos);
            const auto hold = self.hold();
            robot::PlantInputs<double> in;
            in.voltage_right = voltages[0];
            in.voltage_left = voltages[1];
            for (int j = 0; j < robot::kServos; ++j) in.servo_command[j] = servo_commands[std::size_t(j)];
            return self.plant.step(in);
          },
          py::arg("voltages"), py::arg("servo_commands"),
          "One step with voltages (right, left) [V] and four servo commands; returns the fault bits raised\n"
          "(1: non-finite input, held the last valid one).")
      .def(
          "reset",
          [](PyPlant& self, const py::object& pose_arg, const py::object& joints_arg) {
            const auto pose = one_row(pose_arg, "pose (x, y, heading)", 3);
            const auto joints = one_row(joints_arg, "joint_angles", 4);
            const auto hold = self.hold();
            self.plant.reset(kinematics::Pose<double>::at(pose[0], pose[1], pose[2]),
                             {joints[0], joints[1], joints[2], joints[3]});
          },
          py::arg("pose"), py::arg("joint_angles"),
          "At rest at pose (x, y, heading), servos holding joint_angles [rad]. A non-finite value\n"
          "raises FAULT_NON_FINITE_STATE and freezes the outputs.")
      .def(
          "simulate",
          [](PyPlant& self, const py::object& voltages, const py::object& servo_commands, const py::object& cancel) {
            const auto hold = self.hold();
            Interruption interruption(cancel);
            auto& plant = self.plant;
            const auto u = rows_of(voltages, "voltages (N, 2)", 2);
            const auto c = rows_of(servo_commands, "servo_commands (N, 4)", 4);
            const py::ssize_t n = u.shape(0);
            if (c.shape(0) != n)
              throw ParameterError(Error{ErrorCode::kWrongSize, "servo_commands rows", double(c.shape(0)), double(n)});
            // One (N, k) array per field of the plant's output schema, filled from each step's outputs.
            PlantColumns<robot::PlantOutputs<double>, decltype(robot::plant_output_fields<double>())> columns(
                robot::plant_output_fields<double>(), n);
            py::array_t<std::uint32_t> faults(n);
            const double* pu = u.data();
            const double* pc = c.data();
            std::uint32_t* pf = faults.mutable_data();
            bool interrupted = false;
            {
              py::gil_scoped_release release;
              robot::PlantInputs<double> in;
              for (py::ssize_t k = 0; k < n; ++k) {
                if (k % kTicksPerSignalCheck == kTicksPerSignalCheck - 1 && interruption.poll()) {
                  interrupted = true;
                  break;
                }
                in.voltage_right = pu[2 * k];
                in.voltage_left = pu[2 * k + 1];
                for (int j = 0; j < robot::kServos; ++j) in.servo_command[j] = pc[4 * k + j];
                pf[k] = plant.step(in);
                columns.write(k, plant.outputs());
              }
            }
            if (interrupted) interruption.raise("simulate");
            py::dict out = columns.dict();
            out["faults"] = faults;
            return out;
          },
          py::arg("voltages"), py::arg("servo_commands"), py::arg("cancel") = py::none(),
          ("Open-loop run (python-control's forced_response for the robot): row k of voltages (N, 2) [V]\n"
           "and servo_commands (N, 4) is applied at step k; returns the outputs after each step, one\n"
           "(N, k) array per plant output (" +
           plant_fields_text<robot::PlantOutputs<double>>(robot::plant_output_fields<double>(), "N") +
           "), and faults (N,).\nRuns in C++ with the GIL released; Ctrl-C or setting `cancel` stops it.")
              .c_str())
      .def(
          "stepper", [](const py::object& self) { return make_stepper(self, &self.cast<PyPlant&>(), step_plant); },
          "The step as a native callable for per-step loops: step = plant.stepper(); then step(vr, vl,\n"
          "c0, c1, c2, c3) with six numbers, or step() with the `inputs` view; returns the fault bits.\n"
          "Costs about one bare call more than the C++ step.")
      .def_property_readonly(
          "inputs",
          [](py::object self) {
            auto& p = self.cast<PyPlant&>();
            return double_view(self, &p.inputs.voltage_right, kInputWidth, true);
          },
          ("Writable float64 view (" + std::to_string(kInputWidth) + ",) of what step() applies: " +
           plant_fields_text<robot::PlantInputs<double>>(robot::plant_input_fields<double>(), "") + ".")
              .c_str())
      .def_property_readonly(
          "outputs",
          [](py::object self) {
            auto& p = self.cast<PyPlant&>();
            return double_view(self, &p.plant.outputs().wheel_speed_right, kOutputWidth, false);
          },
          ("Read-only float64 view (" + std::to_string(kOutputWidth) +
           ",) of the measurements, updated in place by every step: " +
           plant_fields_text<robot::PlantOutputs<double>>(robot::plant_output_fields<double>(), "") + ".")
              .c_str())
      .def_property_readonly(
          "wheel_speeds",
          [](PyPlant& self) {
            const auto hold = self.hold();
            const auto& p = self.plant;
            return Eigen::Vector2d(p.outputs().wheel_speed_right, p.outputs().wheel_speed_left);
          },
          "Wheel speeds (right, left) [rad/s].")
      .def_property_readonly(
          "joint_angles",
          [](PyPlant& self) {
            const auto hold = self.hold();
            const auto& p = self.plant;
            const auto& a = p.outputs().joint_angle;
            return Eigen::Vector4d(a[0], a[1], a[2], a[3]);
          },
          "Servo angles (theta1, theta2, theta3, gripper) [rad].")
      .def_property_readonly(
          "pose",
          [](PyPlant& self) {
            const auto hold = self.hold();
            const auto& p = self.plant;
            const auto& q = p.outputs().pose;
            return Eigen::Vector4d(q.x, q.y, q.theta, q.heading);
          },
          "Pose (x [m], y [m], theta wrapped [rad], heading continuous [rad]).")
      .def(
          "servo_command_for",
          [](PyPlant& self, const py::object& joint, const py::object& angle) {
            const auto joint_index = static_cast<int>(count_arg("joint", joint, 0, robot::kServos - 1));
            const double value = real_arg("angle", angle);
            const auto hold = self.hold();
            return self.plant.servo_command_for(joint_index, value);
          },
          py::arg("joint"), py::arg("angle"), "Steady servo command that holds `angle` [rad] on joint 0..3.")
      .def_property_readonly(
          "faults",
          [](PyPlant& self) {
            const auto hold = self.hold();
            return self.plant.faults();
          },
          "Fault bits raised so far (FAULT_*).");

  m.attr("DEFAULT_MAX_RECORD_BYTES") = host::kDefaultMaxRecordBytes;
  m.attr("SUMMARY_ENTRIES") = summary_entries();
  m.def("summary_fields", &summary_fields,
        "Every figure of the run summary as (name, unit, description, entries, dtype), in the\n"
        "summary's order: entries is 0 for a number, the size of a fixed vector, or the scenario\n"
        "list ('waypoints', 'arm_targets') it has one entry per element of.");
  const auto plant_fields = [](const auto& fields) {
    py::list out;
    robot::for_each_plant_field(fields, [&](const auto& f) {
      py::list labels;
      for (auto l : f.labels)
        if (!l.empty()) labels.append(std::string(l));
      out.append(py::make_tuple(std::string(f.name), std::string(f.signal), std::string(f.unit),
                                std::string(f.description), labels));
    });
    return out;
  };
  m.def(
      "plant_input_fields", [plant_fields] { return plant_fields(robot::plant_input_fields<double>()); },
      "The plant's inputs as (name, signal, unit, description, component labels), in the order of\n"
      "RobotPlant.inputs.");
  m.def(
      "plant_output_fields", [plant_fields] { return plant_fields(robot::plant_output_fields<double>()); },
      "The plant's outputs as (name, signal, unit, description, component labels), in the order of\n"
      "RobotPlant.outputs; RobotPlant.simulate returns one (N, k) array per field by name.");
  m.attr("FAULT_NON_FINITE_INPUT") = static_cast<unsigned>(robot::kFaultNonFiniteInput);
  m.attr("FAULT_TOOL_POINT_UNAVAILABLE") = static_cast<unsigned>(robot::kFaultToolPointUnavailable);
  m.attr("FAULT_NON_FINITE_STATE") = static_cast<unsigned>(robot::kFaultNonFiniteState);
  m.attr("FAULT_INTEGRATOR_FAILED") = static_cast<unsigned>(robot::kFaultIntegratorFailed);
  m.attr("FAULT_COMMAND_UNREACHABLE") = static_cast<unsigned>(robot::kFaultCommandUnreachable);
  m.attr("FAULT_NON_FINITE_COMMAND") = static_cast<unsigned>(robot::kFaultNonFiniteCommand);
  m.attr("FAULT_CONTROLLER_SILENT") = static_cast<unsigned>(robot::kFaultControllerSilent);
}

}  // namespace mobarm::bindings
