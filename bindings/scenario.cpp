// SPDX-License-Identifier: BSD-3-Clause
// Scenarios from and to Python: flat dicts of dotted keys over the schema (robot/scenario_schema.hpp),
// the files' loader (host/scenario_file.hpp), and the schema itself.  Marshalling only.
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "common.hpp"
#include "mobarm/host/scenario_file.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/scenario.hpp"
#include "mobarm/robot/scenario_schema.hpp"

namespace mobarm::bindings {
namespace {

using robot::FieldType;
using robot::FieldValue;
using robot::Scenario;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

/// Standard JSON has no infinity: the results files write it as "inf" / "-inf" (NaN as null).
bool is_json_infinity(const std::string& text) { return text == "inf" || text == "+inf" || text == "-inf"; }

// ---------------------------------------------------------------------------------------------
// Scenarios as flat dicts of dotted keys, both directions, over the schema.

[[noreturn]] void reject(const std::string& key, const py::handle& value, const std::string& expected) {
  throw host::ScenarioError("scenario key '" + key + "' = " + py::repr(value).cast<std::string>() + ": expected " +
                            expected);
}

/// A Python value as the TOML value the loader checks: bools, strings, numbers (int, float, numpy
/// scalars), sequences as arrays; None inside a row as NaN (an optional value left out).
void append_as_toml(toml::array& out, const std::string& key, const py::handle& value) {
  static const py::handle numpy_bool =
      py::object(py::module_::import("numpy").attr("bool_")).release();  // kept for the process
  if (py::isinstance<py::bool_>(value) || py::isinstance(value, numpy_bool)) {
    out.push_back(value.cast<bool>());
  } else if (py::isinstance<py::str>(value)) {
    out.push_back(value.cast<std::string>());
  } else if (value.is_none()) {
    out.push_back(kNaN);
  } else if (is_real_number(value)) {  // the one definition: a numpy scalar or a 0-d array is one
    try {
      out.push_back(py::float_(py::reinterpret_borrow<py::object>(value)).cast<double>());
    } catch (const py::error_already_set&) {
      reject(key, value, "a number that fits a double");
    }
  } else if (py::isinstance<py::array>(value) && py::reinterpret_borrow<py::array>(value).ndim() == 0) {
    reject(key, value,
           "a number, a bool, a string or a list (got a 0-d array of " +
               py::str(value.attr("dtype")).cast<std::string>() + ")");
  } else if (py::isinstance<py::sequence>(value) || py::isinstance<py::array>(value)) {
    toml::array inner;
    for (const auto& item : py::reinterpret_borrow<py::iterable>(value)) append_as_toml(inner, key, item);
    out.push_back(std::move(inner));
  } else {
    reject(key, value, "a number, a bool, a string or a list");
  }
}

py::object field_to_python(const robot::ScenarioField& f, const FieldValue& v) {
  switch (f.type) {
    case FieldType::kBool: return py::bool_(v.flag);
    case FieldType::kChoice: return py::str(std::string(f.choices[v.choice]));
    case FieldType::kTriple: return py::make_tuple(v.numbers[0], v.numbers[1], v.numbers[2]);
    case FieldType::kInteger: return py::int_(static_cast<long long>(v.numbers[0]));
    default: return v.none ? py::object(py::none()) : py::object(py::float_(v.numbers[0]));
  }
}

py::dict scenario_dict_of(const Scenario& s) {
  py::dict d;
  d["name"] = std::string(s.name);
  for (const auto& f : robot::kScenarioFields) d[py::str(std::string(f.key))] = field_to_python(f, f.get(s));
  for (const auto& l : robot::kScenarioLists) {
    py::list rows;
    double row[robot::kMaxListWidth];
    for (std::size_t i = 0; i < l.size(s); ++i) {
      l.row(s, i, row);
      py::list r;
      if (!l.kinds.empty()) {
        // The kind's name, then the numbers it takes.
        const auto& kind = l.kinds[static_cast<std::size_t>(row[0])];
        r.append(py::str(std::string(kind.name)));
        for (std::size_t j = 1; j <= kind.values; ++j) r.append(py::float_(row[j]));
      } else {
        for (std::size_t j = 0; j < l.width; ++j)
          r.append(l.last_optional && j + 1 == l.width && std::isnan(row[j]) ? py::object(py::none())
                                                                             : py::object(py::float_(row[j])));
      }
      rows.append(r);
    }
    d[py::str(std::string(l.key))] = rows;
  }
  return d;
}

Scenario from_dict(const py::dict& d) {
  Scenario s;
  s.name = "custom";
  if (d.contains("name")) {
    if (auto preset = robot::scenario_by_name(py::str(d["name"]).cast<std::string>())) s.name = preset->name;
  }
  for (const auto& [k, value] : d) {
    const std::string key = py::str(k);
    if (key == "name") continue;
    toml::array holder;
    const auto* field = robot::find_field(key);
    const bool real = field && (field->type == FieldType::kReal || field->type == FieldType::kOptionalReal);
    if (real && py::isinstance<py::str>(value) && is_json_infinity(value.cast<std::string>()))
      holder.push_back(value.cast<std::string>()[0] == '-' ? -kInf : kInf);  // how the JSON files carry inf
    else if (!value.is_none())
      append_as_toml(holder, key, value);
    host::apply_value(s, key, value.is_none() ? nullptr : holder.get(0));
  }
  return s;
}

}  // namespace

py::dict scenario_to_dict(const robot::Scenario& s) { return scenario_dict_of(s); }

robot::Scenario scenario_arg(const py::object& scenario) {
  if (py::isinstance<py::str>(scenario)) {
    const auto name = scenario.cast<std::string>();
    auto preset = robot::scenario_by_name(name);
    if (!preset) throw host::ScenarioError("scenario = '" + name + "': expected 'paper', 'battery' or a dict");
    return *preset;
  }
  if (!py::isinstance<py::dict>(scenario)) throw host::ScenarioError("scenario: expected a preset name or a dict");
  return from_dict(scenario.cast<py::dict>());
}

void bind_scenario(py::module_& m) {
  static py::exception<host::ScenarioError> scenario_error(m, "ScenarioError", PyExc_ValueError);
  scenario_error.attr("__doc__") = "A scenario (a preset name, a dict or a file) could not be read or is malformed.";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const host::ScenarioError& e) {
      py::set_error(scenario_error, e.what());
    }
  });

  m.def(
      "scenario_dict", [](const std::string& name) { return scenario_to_dict(scenario_arg(py::str(name))); },
      py::arg("name"), "The preset `name` ('paper', 'battery') as a flat dict of dotted keys (SI units).");
  m.def(
      "scenario_names",
      [] { return std::vector<std::string>(robot::kScenarioNames.begin(), robot::kScenarioNames.end()); },
      "The presets' names (\"paper\", \"battery\").");
  m.def(
      "scenario_fields",
      [] {
        py::list out;
        for (const auto& f : robot::kScenarioFields)
          out.append(py::make_tuple(std::string(f.key), std::string(f.unit), std::string(f.description),
                                    std::string(f.source)));
        for (const auto& l : robot::kScenarioLists)
          out.append(py::make_tuple(std::string(l.key), std::string(l.unit), std::string(l.description),
                                    std::string(l.source)));
        return out;
      },
      "Every scenario key as (key, unit, description, source).");
  m.def(
      "scenario_field_kinds",
      [] {
        static constexpr const char* kKinds[] = {"real",   "optional_real", "bool",   "choice",
                                                 "triple", "gain",          "integer"};
        py::list out;
        for (const auto& f : robot::kScenarioFields) {
          py::list choices;
          for (auto c : f.choices) choices.append(std::string(c));
          out.append(py::make_tuple(std::string(f.key), kKinds[static_cast<std::size_t>(f.type)], py::tuple(choices)));
        }
        for (const auto& l : robot::kScenarioLists) {
          py::list kinds;
          for (const auto& k : l.kinds) kinds.append(std::string(k.name));
          out.append(py::make_tuple(std::string(l.key), l.kinds.empty() ? "rows" : "kind_rows", py::tuple(kinds)));
        }
        return out;
      },
      "Every scenario key as (key, kind, choices): kind one of real, optional_real (none: derived),\n"
      "bool, choice (one of choices), triple, gain (none: the tuning rule's), integer, rows (a list of\n"
      "number rows), kind_rows (rows led by one of choices).");
  m.def(
      "normalize_scenario", [](const py::object& scenario) { return scenario_to_dict(scenario_arg(scenario)); },
      py::arg("scenario"),
      "The scenario's fields read as the loader reads them (each checked on its own, the robot not\n"
      "built), as a dict; ScenarioError naming the key otherwise.");
  m.def(
      "load_scenario_file",
      [](const std::string& source, const std::vector<std::string>& sets, const std::vector<std::string>& foreign) {
        auto named = host::load_scenario(source, sets, foreign);
        py::dict d = scenario_to_dict(named.scenario);
        return py::make_tuple(named.name, d);
      },
      py::arg("source"), py::arg("sets") = std::vector<std::string>{}, py::arg("foreign") = std::vector<std::string>{},
      "The C++ loader: a preset name or a TOML file, then `key=value` assignments; (name, dict).\n"
      "Top-level tables named in `foreign` belong to another reader of the file and are skipped.");
  m.def(
      "describe_parameters",
      [](const py::object& scenario) { return host::describe_parameters(scenario_arg(scenario)); }, py::arg("scenario"),
      "The parameter table `mobarm params` prints.");
  m.def(
      "controller_gains",
      [](const py::object& scenario) {
        const Scenario s = scenario_arg(scenario);
        const auto wheel = unwrap(s.robot.wheel_pi_gains());
        const auto servo = unwrap(s.robot.servo_pi_gains());
        py::dict d;
        d["wheel"] = py::make_tuple(wheel.kc, wheel.ti_s);
        d["servo"] = py::make_tuple(servo.kc, servo.ti_s);
        return d;
      },
      py::arg("scenario"),
      "The PI gains in force, (kc, ti_s) by loop ('wheel', 'servo'): the scenario's, or those its tuning\n"
      "rules derive (modulus optimum, SIMC). The servo's apply under servo_reading = 'outer_loop'.");
  m.def(
      "validate_scenario",
      [](const py::object& scenario) {
        const Scenario s = scenario_arg(scenario);
        (void)unwrap(robot::MobileManipulator<double>::create(s));
        return scenario_to_dict(s);
      },
      py::arg("scenario"),
      "Builds the robot once to check every parameter and target; returns the scenario as a dict.\n"
      "Raises ParameterError / UnreachableError naming the parameter and the value.");
}

}  // namespace mobarm::bindings
