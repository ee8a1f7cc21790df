// SPDX-License-Identifier: BSD-3-Clause
// Run results and their records: the supervisor's modes, one tick's Signals, RunResult (the
// table's columns as read-only numpy views) and the run summary's schema.  Marshalling only: the
// signals come from robot/signals.hpp, the column store from host/signal_table.hpp, the summary
// from host/run_summary.hpp.
#include <cstddef>
#include <string>
#include <type_traits>
#include <vector>

#include "common.hpp"
#include "mobarm/host/run_summary.hpp"
#include "mobarm/host/signal_table.hpp"
#include "mobarm/robot/signals.hpp"
#include "runs.hpp"

namespace mobarm::bindings {
namespace {

using Record = robot::Signals<double>;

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

}  // namespace

void bind_records(py::module_& m) {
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

  m.attr("DEFAULT_MAX_RECORD_BYTES") = host::kDefaultMaxRecordBytes;
  m.attr("SUMMARY_ENTRIES") = summary_entries();
  m.def("summary_fields", &summary_fields,
        "Every figure of the run summary as (name, unit, description, entries, dtype), in the\n"
        "summary's order: entries is 0 for a number, the size of a fixed vector, or the scenario\n"
        "list ('waypoints', 'arm_targets') it has one entry per element of.");
}

}  // namespace mobarm::bindings
