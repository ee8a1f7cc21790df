// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Scenario files (host only; link mobarm::host, which brings toml++).  A file names its base
// preset and overrides any field of robot/scenario_schema.hpp, as dotted keys or nested tables:
//
//     preset = "paper"            # or "battery"; default "paper"
//     duration_s = 130.0
//     pushes = [[10.0, 1.0, 0.0]]
//     [base]
//     v_max = 0.3
//
// `--set key=value` assignments use the same syntax (`base.v_max=0.3`, `base.law=polar_pose`).
// An unknown key, a value of the wrong type or outside its range raises ScenarioError or
// ParameterError naming the key and the value; nothing is applied half-way.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <span>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include <toml++/toml.h>

#include "mobarm/core/error.hpp"
#include "mobarm/robot/scenario.hpp"
#include "mobarm/robot/scenario_schema.hpp"

namespace mobarm::host {

/// A scenario file or assignment is unreadable, names an unknown key or gives a value of the wrong
/// type.  (Values of the right type outside their range raise ParameterError.)
class ScenarioError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// A scenario with the name its results are filed under (the preset's, or the file's stem).
struct NamedScenario {
  std::string name;          ///< the name results are filed under
  robot::Scenario scenario;  ///< the validated scenario
};

namespace detail {

inline std::string shown(const toml::node& node) {
  if (auto s = node.as_string()) return "'" + s->get() + "'";
  std::ostringstream out;
  out << toml::toml_formatter{node, toml::format_flags::none};
  return out.str();
}

[[noreturn]] inline void reject(std::string_view key, const toml::node& value, std::string_view expected) {
  throw ScenarioError("scenario key '" + std::string(key) + "' = " + shown(value) + ": expected " +
                      std::string(expected));
}

inline double number(std::string_view key, const toml::node& value) {
  if (auto i = value.as_integer()) return static_cast<double>(i->get());
  if (auto f = value.as_floating_point()) return f->get();
  reject(key, value, "a number");
}

inline std::vector<std::string> choice_list(const robot::ScenarioField& f) {
  return {f.choices.begin(), f.choices.end()};
}

inline void apply_field(robot::Scenario& s, const robot::ScenarioField& f, const toml::node& value) {
  robot::FieldValue v;
  switch (f.type) {
    case robot::FieldType::kReal:
    case robot::FieldType::kOptionalReal:
    case robot::FieldType::kGain:
    case robot::FieldType::kInteger: v.numbers[0] = number(f.key, value); break;
    case robot::FieldType::kBool:
      if (!value.is_boolean()) reject(f.key, value, "true or false");
      v.flag = value.as_boolean()->get();
      break;
    case robot::FieldType::kChoice: {
      std::string expected = "one of";
      for (auto c : f.choices) expected += " '" + std::string(c) + "'";
      const auto* text = value.as_string();
      if (!text) reject(f.key, value, expected);
      std::size_t i = 0;
      while (i < f.choices.size() && f.choices[i] != text->get()) ++i;
      if (i == f.choices.size()) reject(f.key, value, expected);
      v.choice = i;
      break;
    }
    case robot::FieldType::kTriple: {
      const auto* a = value.as_array();
      if (!a || a->size() != 3) reject(f.key, value, "3 numbers");
      for (std::size_t i = 0; i < 3; ++i) v.numbers[i] = number(f.key, *a->get(i));
      break;
    }
  }
  throw_if(f.check(v));
  f.set(s, v);
}

inline void apply_list(robot::Scenario& s, const robot::ScenarioList& l, const toml::node& value) {
  const auto* rows = value.as_array();
  if (!rows) reject(l.key, value, "a list of rows");
  if (rows->size() > l.capacity)
    throw_error(Error{ErrorCode::kExceedsCapacity, l.key.data(), double(rows->size()), double(l.capacity)});
  std::vector<std::array<double, robot::kMaxListWidth>> parsed;
  for (std::size_t i = 0; i < rows->size(); ++i) {
    const std::string at = std::string(l.key) + "[" + std::to_string(i) + "]";
    const auto* row = rows->get(i)->as_array();
    std::array<double, robot::kMaxListWidth> r{};
    r.fill(std::numeric_limits<double>::quiet_NaN());
    std::size_t first = 0;
    std::size_t wanted = l.width;
    std::string count =
        l.last_optional ? std::to_string(l.width - 1) + " or " + std::to_string(l.width) : std::to_string(l.width);
    if (!l.kinds.empty()) {
      // The kind's name first, then its numbers.
      std::string names;
      for (const auto& k : l.kinds) names += (names.empty() ? "" : ", ") + std::string(k.name);
      const auto* name = row && !row->empty() ? row->get(0)->as_string() : nullptr;
      if (!name) reject(at, *rows->get(i), "a row starting with a kind (" + names + ")");
      std::size_t kind = l.kinds.size();
      for (std::size_t k = 0; k < l.kinds.size(); ++k)
        if (l.kinds[k].name == name->get()) kind = k;
      if (kind == l.kinds.size())
        throw ScenarioError(at + " = '" + name->get() + "': unknown kind (the kinds are " + names + ")");
      r[0] = double(kind);
      first = 1;
      wanted = 1 + l.kinds[kind].values;
      count = std::to_string(l.kinds[kind].values) + " numbers after '" + name->get() + "' (" +
              std::string(l.kinds[kind].meaning) + "), so " + std::to_string(wanted) + " elements";
    }
    const std::size_t n = row ? row->size() : 0;
    const bool fits = l.kinds.empty() ? (n == l.width || (l.last_optional && n + 1 == l.width)) : n == wanted;
    if (!row || !fits) reject(at, *rows->get(i), l.kinds.empty() ? count + " numbers" : count);
    for (std::size_t j = first; j < n; ++j) r[j] = number(at, *row->get(j));
    parsed.push_back(r);
  }
  l.clear(s);
  for (const auto& r : parsed) l.append(s, r.data());
}

[[noreturn]] inline void unknown_key(const std::string& key, const std::string& shown_value, std::string_view preset) {
  throw ScenarioError("unknown scenario key '" + key + "' = " + shown_value + " (mobarm params " + std::string(preset) +
                      " lists the keys)");
}

}  // namespace detail

/// Applies `value` to the field or list named `key` with the checks of the schema; a null
/// `value` means none (a derived value, for the fields that have one).  What the TOML loader, the
/// --set assignments and the Python dicts all go through.
inline void apply_value(robot::Scenario& s, std::string_view key, const toml::node* value,
                        std::string_view preset = "paper") {
  if (const auto* list = robot::find_list(key)) {
    if (!value) throw ScenarioError("scenario key '" + std::string(key) + "' = None: expected a list of rows");
    detail::apply_list(s, *list, *value);
  } else if (const auto* field = robot::find_field(key)) {
    if (value) return detail::apply_field(s, *field, *value);
    if (field->type != robot::FieldType::kOptionalReal && field->type != robot::FieldType::kGain)
      throw ScenarioError("scenario key '" + std::string(key) + "' = None: this field has no derived value");
    robot::FieldValue none;
    none.none = true;
    field->set(s, none);
  } else {
    detail::unknown_key(std::string(key), value ? detail::shown(*value) : "None", preset);
  }
}

namespace detail {

/// Applies every key of `table` (nested tables are dotted keys) to `s`.
inline void apply_table(robot::Scenario& s, const toml::table& table, const std::string& prefix,
                        std::string_view preset, std::span<const std::string> foreign = {}) {
  for (const auto& [k, node] : table) {
    const std::string key = prefix + std::string(k.str());
    if (prefix.empty() && key == "preset") continue;
    if (prefix.empty() && std::find(foreign.begin(), foreign.end(), key) != foreign.end()) continue;
    if (!robot::find_list(key) && !robot::find_field(key) && node.is_table()) {
      apply_table(s, *node.as_table(), key + ".", preset);
    } else {
      apply_value(s, key, &node, preset);
    }
  }
}
inline robot::Scenario preset_or_throw(std::string_view name) {
  auto preset = robot::scenario_by_name(name);
  if (!preset) {
    std::string names;
    for (auto n : robot::kScenarioNames) names += (names.empty() ? "" : ", ") + std::string(n);
    throw ScenarioError("preset = '" + std::string(name) + "': expected one of " + names);
  }
  return *preset;
}

}  // namespace detail

/// `key=value` applied to `s`: the value in TOML syntax, or a bare word taken as a string.
inline void apply_assignment(NamedScenario& s, std::string_view assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string_view::npos || eq == 0)
    throw ScenarioError("--set '" + std::string(assignment) + "': expected key=value");
  const std::string key(assignment.substr(0, eq));
  const std::string value(assignment.substr(eq + 1));
  toml::table parsed;
  try {
    parsed = toml::parse(key + " = " + value);
  } catch (const toml::parse_error&) {
    try {
      parsed = toml::parse(key + " = \"" + value + "\"");  // a bare word: a choice
    } catch (const toml::parse_error&) {
      throw ScenarioError("--set '" + std::string(assignment) + "': not a TOML value");
    }
  }
  detail::apply_table(s.scenario, parsed, "", s.name);
}

/// A scenario from TOML text (the contents of a file named `name`).  Top-level keys listed in
/// `foreign` belong to another reader of the same file (a sweep file's `[sweep]` table) and are
/// left alone; every other key must be a scenario key.
inline NamedScenario scenario_from_toml(std::string_view text, std::string name,
                                        std::span<const std::string> foreign = {}) {
  toml::table table;
  try {
    table = toml::parse(text);
  } catch (const toml::parse_error& e) {
    throw ScenarioError("scenario file '" + name + "' is not valid TOML: " + std::string(e.description()) + " (line " +
                        std::to_string(e.source().begin.line) + ")");
  }
  std::string preset = "paper";
  if (const auto* node = table.get("preset")) {
    if (!node->is_string()) detail::reject("preset", *node, "a preset name");
    preset = node->as_string()->get();
  }
  NamedScenario out{std::move(name), detail::preset_or_throw(preset)};
  out.scenario.name = "custom";
  detail::apply_table(out.scenario, table, "", preset, foreign);
  return out;
}

/// The scenario `source`: a preset name ("paper", "battery") or a TOML file, then each of `sets`;
/// `foreign` as for scenario_from_toml.
inline NamedScenario load_scenario(std::string_view source, std::span<const std::string> sets = {},
                                   std::span<const std::string> foreign = {}) {
  NamedScenario out;
  const std::filesystem::path path(source);
  if (path.extension() == ".toml") {
    if (!std::filesystem::is_regular_file(path))
      throw ScenarioError("cannot read scenario file '" + path.string() + "': not a readable file");
    std::ifstream in(path);
    std::stringstream text;
    text << in.rdbuf();
    if (!in && !in.eof()) throw ScenarioError("cannot read scenario file '" + path.string() + "'");
    out = scenario_from_toml(text.str(), path.stem().string(), foreign);
  } else {
    out.scenario = detail::preset_or_throw(source);
    out.name = std::string(source);
  }
  for (const auto& assignment : sets) {
    apply_assignment(out, assignment);
    out.scenario.name = "custom";
  }
  return out;
}

/// Every field and list with its value, unit, description and source: what `params` prints.
inline std::string describe_parameters(const robot::Scenario& s) {
  std::string out;
  char line[512];
  std::snprintf(line, sizeof line, "%-36s %24s  %-12s %s\n", "key", "value", "unit", "description (source)");
  out += line;
  for (const auto& f : robot::kScenarioFields) {
    const auto v = f.get(s);
    char value[96];
    switch (f.type) {
      case robot::FieldType::kBool: std::snprintf(value, sizeof value, "%s", v.flag ? "true" : "false"); break;
      case robot::FieldType::kChoice:
        std::snprintf(value, sizeof value, "%s", std::string(f.choices[v.choice]).c_str());
        break;
      case robot::FieldType::kTriple:
        std::snprintf(value, sizeof value, "[%.6g, %.6g, %.6g]", v.numbers[0], v.numbers[1], v.numbers[2]);
        break;
      default:
        if (v.none)
          std::snprintf(value, sizeof value, "none");
        else
          std::snprintf(value, sizeof value, "%.9g", v.numbers[0]);
    }
    std::snprintf(line, sizeof line, "%-36s %24s  %-12s %s (%s)\n", std::string(f.key).c_str(), value,
                  std::string(f.unit).c_str(), std::string(f.description).c_str(), std::string(f.source).c_str());
    out += line;
  }
  for (const auto& l : robot::kScenarioLists) {
    char value[64];
    std::snprintf(value, sizeof value, "%zu rows", l.size(s));
    std::snprintf(line, sizeof line, "%-36s %24s  %-12s %s (%s)\n", std::string(l.key).c_str(), value,
                  std::string(l.unit).c_str(), std::string(l.description).c_str(), std::string(l.source).c_str());
    out += line;
  }
  return out;
}

}  // namespace mobarm::host
