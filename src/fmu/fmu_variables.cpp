// SPDX-License-Identifier: BSD-3-Clause
// The FMUs' variables, from the scenario schema and the signals, and their model descriptions.
#include "fmu_model.hpp"
#include "fmu_text.hpp"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <functional>
#include <limits>

#include "mobarm/host/scenario_file.hpp"
#include "mobarm/robot/command.hpp"
#include "mobarm/robot/signals.hpp"

namespace mobarm::fmu {
namespace {

using Loop = robot::MobileManipulator<double>;
using Record = robot::Signals<double>;
using detail::fnv1a;
using detail::is_plant_signal;
using detail::number_text;

std::string xml_escaped(std::string_view text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

// A unit per component where a signal lists them ("m, m, rad, rad"), else the one unit.
std::string component_unit(std::string_view unit, std::size_t i, std::size_t width) {
  std::vector<std::string_view> parts;
  std::size_t start = 0;
  while (true) {
    const auto comma = unit.find(", ", start);
    parts.push_back(unit.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
    if (comma == std::string_view::npos) break;
    start = comma + 2;
  }
  return std::string(parts.size() == width ? parts[i] : unit);
}

Variable variable_of(std::string name, std::string unit, std::string description, Causality causality, Type type,
                     std::size_t slot = 0) {
  Variable v;
  v.name = std::move(name);
  v.unit = std::move(unit);
  v.description = std::move(description);
  v.causality = causality;
  v.type = type;
  v.slot = slot;
  return v;
}

std::vector<Variable> make_variables(Kind kind) {
  std::vector<Variable> out;
  const robot::Scenario paper = robot::paper_scenario();
  out.push_back(variable_of("scenario_file", "",
                            "scenario TOML file read first (empty: the paper preset); its lists "
                            "(waypoints, arm targets, arm path, pushes) and every field not set here",
                            Causality::kParameter, Type::kString));
  if (kind == Kind::kClosedLoop) {
    Variable level = variable_of("command_level", "",
                                 "what drives the robot: scenario (the paper's controllers), "
                                 "setpoints (command.wheel_ref_*, command.ref_*), task (command.v_m_s, ..., "
                                 "command.tool_point_*), plant_inputs (command.voltage_*, command.cmd_*)",
                                 Causality::kParameter, Type::kString);
    level.start_text = "scenario";
    out.push_back(level);
  }
  for (const auto& f : robot::kScenarioFields) {
    if (f.key == "duration_s") continue;  // the master decides when a co-simulation ends
    const auto value = f.get(paper);
    const std::string description(f.description);
    if (f.type == robot::FieldType::kTriple) {
      for (int i = 0; i < 3; ++i) {
        Variable v = variable_of(std::string(f.key) + "[" + std::to_string(i) + "]", std::string(f.unit), description,
                                 Causality::kParameter, Type::kFloat64);
        v.field = &f;
        v.component = i;
        v.start = value.numbers[i];
        out.push_back(v);
      }
      continue;
    }
    Variable v =
        variable_of(std::string(f.key), std::string(f.unit), description, Causality::kParameter, Type::kFloat64);
    v.field = &f;
    switch (f.type) {
      case robot::FieldType::kBool:
        v.type = Type::kBoolean;
        v.start_flag = value.flag;
        break;
      case robot::FieldType::kChoice:
        v.type = Type::kString;
        v.start_text = std::string(f.choices[value.choice]);
        v.description += " (one of";
        for (auto c : f.choices) v.description += " " + std::string(c);
        v.description += ")";
        break;
      case robot::FieldType::kOptionalReal:
      case robot::FieldType::kGain:
        v.start = value.none ? std::numeric_limits<double>::quiet_NaN() : value.numbers[0];
        v.description += " (NaN: derived)";
        break;
      default: v.start = value.numbers[0];
    }
    out.push_back(v);
  }
  std::size_t slot = 0;
  if (kind == Kind::kClosedLoop) {
    out.push_back(variable_of("push_dx_m", "m",
                              "base pushed along world x by this much in total so far (each change "
                              "is a push)",
                              Causality::kInput, Type::kFloat64, slot++));
    out.push_back(variable_of("push_dy_m", "m", "base pushed along world y by this much in total so far",
                              Causality::kInput, Type::kFloat64, slot++));
  }
  // Start values that hold the paper preset's robot at rest in its home pose at every level.
  const robot::Command<double> rest = Loop::create(paper).value().rest_command();
  robot::for_each_command_field<double>([&](const auto& f) {
    if (kind == Kind::kPlant && f.level != robot::CommandLevel::kPlantInputs) return;
    for (std::size_t i = 0; i < f.width; ++i) {
      Variable v =
          variable_of("command." + std::string(f.labels[i]), component_unit(f.unit, i, f.width),
                      std::string(f.name) + " (command level " + std::string(robot::command_level_name(f.level)) +
                          "; unset: the scenario's value at rest in the home pose)",
                      Causality::kInput, Type::kFloat64, slot++);
      v.start = (rest.*(f.member))[i];
      out.push_back(v);
    }
  });
  slot = 0;
  robot::for_each_signal<double>([&](const auto& f) {
    using F = std::remove_cvref_t<decltype(f)>;
    if (f.name == "time" || (kind == Kind::kPlant && !is_plant_signal(f.name))) return;
    for (std::size_t i = 0; i < robot::signal_width_v<F>; ++i)
      out.push_back(variable_of(std::string(f.labels[i]), component_unit(f.unit, i, robot::signal_width_v<F>),
                                std::string(f.description), Causality::kOutput, Type::kFloat64, slot++));
  });
  return out;
}

}  // namespace

std::string_view model_identifier(Kind kind) noexcept {
  return kind == Kind::kPlant ? "mobarm_plant" : "mobarm_closed_loop";
}

const std::vector<Variable>& variables(Kind kind) {
  static const std::vector<Variable> plant = make_variables(Kind::kPlant);
  static const std::vector<Variable> loop = make_variables(Kind::kClosedLoop);
  return kind == Kind::kPlant ? plant : loop;
}

const std::string& token(Kind kind) {
  static const auto make = [](Kind k) {
    std::uint64_t h = fnv1a(model_identifier(k));
    for (const auto& v : variables(k)) h = fnv1a(v.name, fnv1a(v.unit, h ^ static_cast<std::uint64_t>(v.causality)));
    char buffer[96];
    std::snprintf(buffer, sizeof buffer, "{mobarm-%s-%s-%016llx}", MOBARM_VERSION,
                  std::string(model_identifier(k)).c_str(), static_cast<unsigned long long>(h));
    return std::string(buffer);
  };
  static const std::string plant = make(Kind::kPlant);
  static const std::string loop = make(Kind::kClosedLoop);
  return kind == Kind::kPlant ? plant : loop;
}

std::optional<Kind> kind_of_token(std::string_view text) noexcept {
  for (Kind k : {Kind::kPlant, Kind::kClosedLoop})
    if (text == token(k)) return k;
  return std::nullopt;
}

std::string model_description(Kind kind, int version) {
  const auto& vars = variables(kind);
  const std::string id(model_identifier(kind));
  const bool v3 = version == 3;
  std::string x = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  const std::string what =
      kind == Kind::kPlant ? "the mobarm plant alone: wheel voltages and servo commands in, what the plant measures out"
                           : "the mobarm closed loop: the paper's controllers, supervisor and plant; a push and "
                             "commands in, every signal out";
  x += std::string("<fmiModelDescription fmiVersion=\"") + (v3 ? "3.0" : "2.0") + "\" modelName=\"" + id + "\" " +
       (v3 ? "instantiationToken" : "guid") + "=\"" + token(kind) + "\" description=\"" + xml_escaped(what) +
       "\" generationTool=\"mobarm " MOBARM_VERSION "\" version=\"" MOBARM_VERSION
       "\" license=\"BSD-3-Clause\" variableNamingConvention=\"flat\"" +
       (v3 ? "" : " numberOfEventIndicators=\"0\"") + ">\n";
  if (v3) {
    x += "  <CoSimulation modelIdentifier=\"" + id +
         "\" canHandleVariableCommunicationStepSize=\"true\" canGetAndSetFMUState=\"true\" "
         "canSerializeFMUState=\"true\" hasEventMode=\"false\"/>\n";
  } else {
    x += "  <CoSimulation modelIdentifier=\"" + id +
         "\" canHandleVariableCommunicationStepSize=\"true\" canGetAndSetFMUstate=\"true\" "
         "canSerializeFMUstate=\"true\" canNotUseMemoryManagementFunctions=\"true\"/>\n";
  }
  std::vector<std::string> units;
  for (const auto& v : vars)
    if (v.type == Type::kFloat64 && !v.unit.empty() && std::find(units.begin(), units.end(), v.unit) == units.end())
      units.push_back(v.unit);
  x += "  <UnitDefinitions>\n";
  for (const auto& u : units) x += "    <Unit name=\"" + xml_escaped(u) + "\"/>\n";
  x += "  </UnitDefinitions>\n";
  x += "  <DefaultExperiment startTime=\"0\" stopTime=\"120\" stepSize=\"0.01\"/>\n";
  x += "  <ModelVariables>\n";
  if (v3)
    x += "    <Float64 name=\"time\" valueReference=\"0\" causality=\"independent\" variability=\"continuous\"/>\n";
  for (std::size_t i = 0; i < vars.size(); ++i) {
    const auto& v = vars[i];
    const std::string vr = std::to_string(i + 1);
    const char* causality = v.causality == Causality::kParameter ? "parameter"
                            : v.causality == Causality::kInput   ? "input"
                                                                 : "output";
    const char* variability = v.causality == Causality::kParameter ? "fixed"
                              : v.type == Type::kFloat64           ? "continuous"
                                                                   : "discrete";
    std::string start;
    if (v.causality != Causality::kOutput) {
      start = v.type == Type::kFloat64   ? number_text(v.start)
              : v.type == Type::kBoolean ? (v.start_flag ? "true" : "false")
                                         : v.start_text;
    }
    const std::string unit =
        (v.type == Type::kFloat64 && !v.unit.empty()) ? " unit=\"" + xml_escaped(v.unit) + "\"" : "";
    const std::string common = "name=\"" + xml_escaped(v.name) + "\" valueReference=\"" + vr + "\" causality=\"" +
                               causality + "\" variability=\"" + variability + "\" description=\"" +
                               xml_escaped(v.description) + "\"";
    const bool exact = v.causality == Causality::kParameter;
    if (v3) {
      const char* element = v.type == Type::kFloat64 ? "Float64" : v.type == Type::kBoolean ? "Boolean" : "String";
      x += std::string("    <") + element + " " + common;
      if (v.type == Type::kFloat64) x += unit;
      if (v.type == Type::kString) {
        x += "><Start value=\"" + xml_escaped(start) + "\"/></String>\n";
      } else if (v.causality == Causality::kOutput) {
        x += "/>\n";
      } else {
        x += " start=\"" + xml_escaped(start) + "\"/>\n";
      }
    } else {
      const char* element = v.type == Type::kFloat64 ? "Real" : v.type == Type::kBoolean ? "Boolean" : "String";
      x += "    <ScalarVariable " + common + (exact ? " initial=\"exact\"" : "") + ">";
      x += std::string("<") + element + (v.type == Type::kFloat64 ? unit : "");
      if (v.causality != Causality::kOutput) x += " start=\"" + xml_escaped(start) + "\"";
      x += "/></ScalarVariable>\n";
    }
  }
  x += "  </ModelVariables>\n  <ModelStructure>\n";
  if (v3) {
    for (std::size_t i = 0; i < vars.size(); ++i)
      if (vars[i].causality == Causality::kOutput)
        x += "    <Output valueReference=\"" + std::to_string(i + 1) + "\"/>\n";
    for (std::size_t i = 0; i < vars.size(); ++i)
      if (vars[i].causality == Causality::kOutput)
        x += "    <InitialUnknown valueReference=\"" + std::to_string(i + 1) + "\"/>\n";
  } else {
    x += "    <Outputs>\n";
    for (std::size_t i = 0; i < vars.size(); ++i)
      if (vars[i].causality == Causality::kOutput) x += "      <Unknown index=\"" + std::to_string(i + 1) + "\"/>\n";
    x += "    </Outputs>\n    <InitialUnknowns>\n";
    for (std::size_t i = 0; i < vars.size(); ++i)
      if (vars[i].causality == Causality::kOutput) x += "      <Unknown index=\"" + std::to_string(i + 1) + "\"/>\n";
    x += "    </InitialUnknowns>\n";
  }
  x += "  </ModelStructure>\n</fmiModelDescription>\n";
  return x;
}

}  // namespace mobarm::fmu
