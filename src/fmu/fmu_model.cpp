// SPDX-License-Identifier: BSD-3-Clause
#include "fmu_model.hpp"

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

// The plant FMU's outputs (the closed loop outputs every signal): the plant's own outputs
// (robot::plant_output_fields, as the signals that record them), and what the FMU works out from
// them, the tool point in the arm frame and the world, and the fault bits.
constexpr std::array<std::string_view, 3> kPlantDerivedSignals{"tool_arm", "tool_world", "faults"};

bool is_plant_signal(std::string_view name) {
  bool found = false;
  robot::for_each_plant_field(robot::plant_output_fields<double>(), [&](const auto& f) { found |= f.signal == name; });
  for (auto s : kPlantDerivedSignals) found |= s == name;
  return found;
}

std::string number_text(double x) {
  if (std::isnan(x)) return "NaN";
  if (std::isinf(x)) return x > 0 ? "INF" : "-INF";
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", x);
  return buffer;
}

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

std::uint64_t fnv1a(std::string_view text, std::uint64_t h = 1469598103934665603ull) {
  for (unsigned char c : text) h = (h ^ c) * 1099511628211ull;
  return h;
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

// ---------------------------------------------------------------------------------------------

Instance::Instance(Kind kind, std::string name, Logger logger, bool logging_on)
    : kind_(kind),
      name_(std::move(name)),
      logger_(std::move(logger)),
      logging_on_(logging_on),
      variables_(variables(kind)) {
  numbers_.resize(variables_.size());
  flags_.resize(variables_.size());
  texts_.resize(variables_.size());
  is_set_.assign(variables_.size(), 0);
  returned_strings_.resize(variables_.size());
  for (std::size_t i = 0; i < variables_.size(); ++i) {
    numbers_[i] = variables_[i].start;
    flags_[i] = variables_[i].start_flag;
    texts_[i] = variables_[i].start_text;
    if (variables_[i].causality == Causality::kInput) state_.inputs[variables_[i].slot] = variables_[i].start;
  }
}

namespace {
// The states in which each call is allowed, from the state machines of FMI 2.0 (co-simulation,
// section 4.2.4) and FMI 3.0 (section 4.2), as the Modelica Reference-FMUs keep them: one bit per
// Phase.  A call outside its states is an illegal call sequence: error status, nothing changed.
constexpr unsigned bit(unsigned phase) noexcept { return 1u << phase; }
constexpr unsigned kInstantiatedBit = bit(0), kInitializationBit = bit(1), kStepBit = bit(2), kTerminatedBit = bit(3),
                   kErrorBit = bit(4);
constexpr unsigned kAnyLive = kInstantiatedBit | kInitializationBit | kStepBit | kTerminatedBit | kErrorBit;
constexpr std::array<unsigned, 10> kAllowed{
    kInstantiatedBit,                                            // SetupExperiment
    kInstantiatedBit,                                            // EnterInitializationMode
    kInitializationBit,                                          // ExitInitializationMode
    kStepBit,                                                    // DoStep
    kStepBit,                                                    // Terminate
    kAnyLive,                                                    // Reset
    kInitializationBit | kStepBit | kTerminatedBit | kErrorBit,  // Get<Type>
    kInstantiatedBit | kInitializationBit,                       // Set<Type> of a fixed parameter
    kInstantiatedBit | kInitializationBit | kStepBit,            // Set<Type> of an input
    kAnyLive,                                                    // Get/Set/Free/(De)Serialize FMU state
};
}  // namespace

std::string_view Instance::phase_name(Phase p) noexcept {
  switch (p) {
    case Phase::kInstantiated: return "Instantiated";
    case Phase::kInitialization: return "Initialization Mode";
    case Phase::kStep: return "Step Mode (stepComplete)";
    case Phase::kTerminated: return "Terminated";
    case Phase::kError: return "Error";
  }
  return "?";
}

Status Instance::admit(Call call, std::string_view function) {
  static_assert(kAllowed.size() == static_cast<std::size_t>(Call::kCount));
  if (kAllowed[static_cast<std::size_t>(call)] & bit(static_cast<unsigned>(phase_))) return Status::kOk;
  std::string allowed;
  for (unsigned p = 0; p <= static_cast<unsigned>(Phase::kError); ++p)
    if (kAllowed[static_cast<std::size_t>(call)] & bit(p))
      allowed += (allowed.empty() ? "" : ", ") + std::string(phase_name(static_cast<Phase>(p)));
  return fail(std::string(function) + ": illegal call sequence: not allowed in " + std::string(phase_name(phase_)) +
              " (only in " + allowed + ")");
}

Status Instance::fail(const std::string& message, std::string_view category) {
  // Errors are logged whatever the debug-logging setting: the master needs to know why.
  if (logger_) logger_(Status::kError, category, message);
  return Status::kError;
}

Status Instance::unsupported(std::string_view function) {
  return fail(std::string(function) + ": not supported by " + std::string(model_identifier(kind_)) +
              " (a co-simulation FMU)");
}

double Instance::time() const noexcept {
  // One tick ahead in the closed loop (see exit_initialization): its record of tick n is time n dt.
  const std::int64_t n = kind_ == Kind::kClosedLoop && state_.tick > 0 ? state_.tick - 1 : state_.tick;
  return start_time_ + static_cast<double>(n) * dt_;
}

const Variable* Instance::variable(std::uint32_t vr, std::string_view function) {
  if (vr == 0 || vr > variables_.size()) {
    fail(std::string(function) + ": value reference " + std::to_string(vr) + " is not a variable of " +
         std::string(model_identifier(kind_)) + (vr == 0 ? " (0 is time, read it from the master)" : ""));
    return nullptr;
  }
  return &variables_[vr - 1];
}

bool Instance::settable(const Variable& v) {
  if (v.causality == Causality::kOutput) {
    fail(v.name + " is an output: it cannot be set");
    return false;
  }
  if (v.causality == Causality::kParameter && (phase_ == Phase::kStep)) {
    fail(v.name + " is a fixed parameter: set it before fmiExitInitializationMode");
    return false;
  }
  return admit(v.causality == Causality::kParameter ? Call::kSetParameter : Call::kSetInput, "set " + v.name) ==
         Status::kOk;
}

Status Instance::get_float64(const std::uint32_t* vr, std::size_t n, double* values) {
  if (admit(Call::kGetValue, "GetFloat64") != Status::kOk) return Status::kError;
  for (std::size_t k = 0; k < n; ++k) {
    if (vr[k] == 0) {
      values[k] = time();
      continue;
    }
    const Variable* v = variable(vr[k], "GetFloat64");
    if (!v) return Status::kError;
    if (v->type != Type::kFloat64) return fail(v->name + " is not a Float64 / Real variable");
    const std::size_t i = vr[k] - 1;
    values[k] = v->causality == Causality::kParameter ? numbers_[i]
                : v->causality == Causality::kInput   ? state_.inputs[v->slot]
                                                      : state_.outputs[v->slot];
  }
  return Status::kOk;
}

Status Instance::get_boolean(const std::uint32_t* vr, std::size_t n, bool* values) {
  if (admit(Call::kGetValue, "GetBoolean") != Status::kOk) return Status::kError;
  for (std::size_t k = 0; k < n; ++k) {
    const Variable* v = variable(vr[k], "GetBoolean");
    if (!v) return Status::kError;
    if (v->type != Type::kBoolean) return fail(v->name + " is not a Boolean variable");
    values[k] = flags_[vr[k] - 1] != 0;
  }
  return Status::kOk;
}

Status Instance::get_string(const std::uint32_t* vr, std::size_t n, const char** values) {
  if (admit(Call::kGetValue, "GetString") != Status::kOk) return Status::kError;
  for (std::size_t k = 0; k < n; ++k) {
    const Variable* v = variable(vr[k], "GetString");
    if (!v) return Status::kError;
    if (v->type != Type::kString) return fail(v->name + " is not a String variable");
    values[k] = texts_[vr[k] - 1].c_str();
  }
  return Status::kOk;
}

Status Instance::set_float64(const std::uint32_t* vr, std::size_t n, const double* values) {
  for (std::size_t k = 0; k < n; ++k) {
    const Variable* v = variable(vr[k], "SetFloat64");
    if (!v) return Status::kError;
    if (v->type != Type::kFloat64) return fail(v->name + " is not a Float64 / Real variable");
    if (!settable(*v)) return Status::kError;
    const double x = values[k];
    if (v->causality == Causality::kInput) {
      if (!std::isfinite(x)) return fail(v->name + " = " + number_text(x) + ": an input must be finite");
      state_.inputs[v->slot] = x;
      input_set_[v->slot] = 1;
      continue;
    }
    // A parameter is checked against its field's range now, with the library's message.
    const auto& f = *v->field;
    robot::FieldValue value = f.get(robot::paper_scenario());
    value.none = std::isnan(x) && (f.type == robot::FieldType::kOptionalReal || f.type == robot::FieldType::kGain);
    value.numbers[v->component] = x;
    if (!value.none) {
      if (auto e = f.check(value)) return fail(describe(*e));
    }
    numbers_[vr[k] - 1] = x;
    is_set_[vr[k] - 1] = 1;
  }
  return Status::kOk;
}

Status Instance::set_boolean(const std::uint32_t* vr, std::size_t n, const bool* values) {
  for (std::size_t k = 0; k < n; ++k) {
    const Variable* v = variable(vr[k], "SetBoolean");
    if (!v) return Status::kError;
    if (v->type != Type::kBoolean) return fail(v->name + " is not a Boolean variable");
    if (!settable(*v)) return Status::kError;
    flags_[vr[k] - 1] = values[k];
    is_set_[vr[k] - 1] = 1;
  }
  return Status::kOk;
}

Status Instance::set_string(const std::uint32_t* vr, std::size_t n, const char* const* values) {
  for (std::size_t k = 0; k < n; ++k) {
    const Variable* v = variable(vr[k], "SetString");
    if (!v) return Status::kError;
    if (v->type != Type::kString) return fail(v->name + " is not a String variable");
    if (!settable(*v)) return Status::kError;
    if (values[k] == nullptr) return fail(v->name + " = NULL: expected a string");
    const std::string text(values[k]);
    if (v->field) {
      const auto& f = *v->field;
      bool known = false;
      for (auto c : f.choices) known = known || c == text;
      if (!known) {
        std::string choices;
        for (auto c : f.choices) choices += (choices.empty() ? "" : ", ") + std::string(c);
        return fail(v->name + " = '" + text + "': expected one of " + choices);
      }
    } else if (v->name == "command_level" && !robot::command_level_by_name(text)) {
      return fail("command_level = '" + text + "': expected one of scenario, plant_inputs, setpoints, task");
    }
    texts_[vr[k] - 1] = text;
    is_set_[vr[k] - 1] = 1;
  }
  return Status::kOk;
}

Status Instance::setup_experiment(double start_time, bool stop_time_defined, double stop_time) {
  if (admit(Call::kSetupExperiment, "SetupExperiment") != Status::kOk) return Status::kError;
  if (!std::isfinite(start_time)) return fail("startTime = " + number_text(start_time) + ": must be finite");
  if (stop_time_defined && !(stop_time >= start_time))
    return fail("stopTime = " + number_text(stop_time) +
                ": must be finite and >= startTime = " + number_text(start_time));
  start_time_ = start_time;
  stop_time_defined_ = stop_time_defined;
  stop_time_ = stop_time;
  return Status::kOk;
}

Status Instance::enter_initialization(double start_time, bool stop_time_defined, double stop_time) {
  if (admit(Call::kEnterInitialization, "EnterInitializationMode") != Status::kOk) return Status::kError;
  if (!std::isfinite(start_time)) return fail("startTime = " + number_text(start_time) + ": must be finite");
  if (stop_time_defined && !(stop_time >= start_time && std::isfinite(stop_time)))
    return fail("stopTime = " + number_text(stop_time) +
                ": must be finite and >= startTime = " + number_text(start_time));
  start_time_ = start_time;
  if (stop_time_defined) {  // FMI 3.0 gives the stop time here; FMI 2.0 gave it to SetupExperiment
    stop_time_defined_ = true;
    stop_time_ = stop_time;
  }
  phase_ = Phase::kInitialization;
  return Status::kOk;
}

Status Instance::build() {
  robot::Scenario s;
  try {
    const std::string file = texts_[0];
    s = host::load_scenario(file.empty() ? std::string_view("paper") : std::string_view(file)).scenario;
  } catch (const std::exception& e) {
    return fail(std::string("scenario_file: ") + e.what());
  }
  for (std::size_t i = 0; i < variables_.size(); ++i) {
    const Variable& v = variables_[i];
    if (!v.field || !is_set_[i]) continue;
    const auto& f = *v.field;
    robot::FieldValue value = f.get(s);
    if (v.type == Type::kBoolean) {
      value.flag = flags_[i] != 0;
    } else if (v.type == Type::kString) {
      for (std::size_t c = 0; c < f.choices.size(); ++c)
        if (f.choices[c] == texts_[i]) value.choice = c;
    } else {
      value.none =
          std::isnan(numbers_[i]) && (f.type == robot::FieldType::kOptionalReal || f.type == robot::FieldType::kGain);
      value.numbers[v.component] = numbers_[i];
    }
    if (auto e = f.check(value)) return fail(describe(*e));
    f.set(s, value);
  }
  dt_ = s.robot.plant.dt;
  robot::Command<double> rest;
  const auto inputs = state_.inputs;
  state_ = Dynamic{};
  state_.inputs = inputs;
  if (kind_ == Kind::kClosedLoop) {
    auto loop = Loop::create(s);
    if (!loop) return fail(describe(loop.error()));
    state_.loop.emplace(std::move(loop).value());
    rest = state_.loop->rest_command();
    const std::string& level = texts_[1];
    level_ = robot::command_level_by_name(level).value_or(robot::CommandLevel::kScenario);
  } else {
    if (auto e = s.validate()) return fail(describe(*e));
    auto plant = robot::RobotPlant<double>::create(Loop::plant_parameters(s));
    if (!plant) return fail(describe(plant.error()));
    auto arm = kinematics::ArmKinematics<double>::create(s.robot.arm);
    if (!arm) return fail(describe(arm.error()));
    arm_.emplace(std::move(arm).value());
    mount_ = {s.robot.mount_m[0], s.robot.mount_m[1], s.robot.mount_m[2]};
    state_.plant.emplace(std::move(plant).value());
    // At rest where the closed loop starts: the first waypoint, the initial heading, the servos at
    // the home pose's angles (arm.home holds joint angles: the elbow servo's comes from the four-bar).
    const auto& home = s.robot.arm.home;
    auto elbow_servo = arm_->servo_from_elbow(home[1], home[2]);
    if (!elbow_servo) return fail(describe(elbow_servo.error()));
    const std::array<double, robot::kServos> servos{home[0], home[1], elbow_servo.value(), s.robot.gripper_home_rad};
    state_.plant->reset(kinematics::Pose<double>::at(s.waypoints[0].x, s.waypoints[0].y, s.initial_heading_rad),
                        servos);
    rest.wheel_voltage = {0.0, 0.0};
    for (int j = 0; j < robot::kServos; ++j) rest.servo_command[j] = state_.plant->servo_command_for(j, servos[j]);
  }
  // Inputs the master never set hold the robot at rest in its home pose (this scenario's rest
  // command; the start values in modelDescription.xml are the paper preset's).
  std::size_t slot = kind_ == Kind::kClosedLoop ? 2 : 0;
  robot::for_each_command_field<double>([&](const auto& f) {
    if (kind_ == Kind::kPlant && f.level != robot::CommandLevel::kPlantInputs) return;
    for (std::size_t i = 0; i < f.width; ++i, ++slot)
      if (!input_set_[slot]) state_.inputs[slot] = (rest.*(f.member))[i];
  });
  return Status::kOk;
}

void Instance::update_outputs(const Record* record) {
  std::size_t slot = 0;
  if (record) {
    robot::for_each_signal<double>([&](const auto& f) {
      using F = std::remove_cvref_t<decltype(f)>;
      if (f.name == "time") return;
      for (std::size_t i = 0; i < robot::signal_width_v<F>; ++i)
        state_.outputs[slot++] = static_cast<double>(robot::signal_component(f, *record, i));
    });
    return;
  }
  const auto& p = *state_.plant;
  const auto& o = p.outputs();
  Eigen::Vector3d tool = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  std::uint32_t faults = p.faults();
  if (auto t = arm_->forward(o.joint_angle[0], o.joint_angle[1], o.joint_angle[2])) {
    tool = t.value();
  } else {
    faults |= robot::kFaultToolPointUnavailable;
  }
  const Eigen::Vector3d world = kinematics::tool_in_world(o.pose, mount_, tool);
  // In the signal list's order, as variables() lays the outputs out.
  robot::for_each_signal<double>([&](const auto& signal) {
    if (signal.name == "time" || !is_plant_signal(signal.name)) return;
    if (signal.name == "tool_arm" || signal.name == "tool_world") {
      const Eigen::Vector3d& point = signal.name == "tool_arm" ? tool : world;
      for (int c = 0; c < 3; ++c) state_.outputs[slot++] = point[c];
    } else if (signal.name == "faults") {
      state_.outputs[slot++] = static_cast<double>(faults);
    } else {
      robot::for_each_plant_field(robot::plant_output_fields<double>(), [&](const auto& f) {
        if (f.signal != signal.name) return;
        for (double v : f.get(o)) state_.outputs[slot++] = v;
      });
    }
  });
}

Status Instance::exit_initialization() {
  if (admit(Call::kExitInitialization, "ExitInitializationMode") != Status::kOk) return Status::kError;
  if (build() != Status::kOk) {
    phase_ = Phase::kError;
    return Status::kError;
  }
  if (kind_ == Kind::kClosedLoop) {
    // One tick ahead: the record of tick n (what the native run records at n dt) is made by the
    // step from n dt, so the outputs at a communication point are that tick's record.  An input
    // set at a communication point therefore acts from the next tick on.
    auto& m = *state_.loop;
    m.command().level = level_;
    update_outputs(&m.step());
  } else {
    update_outputs(nullptr);
  }
  state_.tick = kind_ == Kind::kClosedLoop ? 1 : 0;
  phase_ = Phase::kStep;
  return Status::kOk;
}

Status Instance::do_step(double current_time, double step) {
  if (admit(Call::kDoStep, "DoStep") != Status::kOk) return Status::kError;
  if (!std::isfinite(step) || !(step > 0))
    return fail("communicationStepSize = " + number_text(step) + ": must be > 0");
  if (stop_time_defined_ && current_time + step > stop_time_ + 1e-3 * dt_ + 1e-12 * std::abs(stop_time_))
    return fail("communicationStepSize = " + number_text(step) + ": the step would end at " +
                number_text(current_time + step) + " s, past the stopTime " + number_text(stop_time_) +
                " s the master set (an FMU is not simulated beyond its stop time)");
  const double ratio = step / dt_;
  const double ticks = std::round(ratio);
  if (!(std::abs(ratio - ticks) <= 1e-6 * std::max(1.0, ticks)) || !(ticks >= 1.0) || !(ticks < 9007199254740992.0))
    return fail("communicationStepSize = " + number_text(step) +
                ": must be a whole number of the internal step dt = " + number_text(dt_) + " s");
  if (!(std::abs(current_time - time()) <= 1e-3 * dt_ + 1e-12 * std::abs(current_time)))
    return fail("currentCommunicationPoint = " + number_text(current_time) + ": the FMU is at " + number_text(time()) +
                " s (a rolled-back master must restore a state first)");
  const auto n = static_cast<std::int64_t>(ticks);
  if (kind_ == Kind::kClosedLoop) {
    auto& m = *state_.loop;
    const double dx = state_.inputs[0] - state_.push_applied[0], dy = state_.inputs[1] - state_.push_applied[1];
    if (dx != 0.0 || dy != 0.0) {
      m.push(dx, dy);
      state_.push_applied = {state_.inputs[0], state_.inputs[1]};
    }
    auto& c = m.command();
    c.level = level_;
    std::size_t slot = 2;
    robot::for_each_command_field<double>([&](const auto& f) {
      for (std::size_t i = 0; i < f.width; ++i) (c.*(f.member))[i] = state_.inputs[slot++];
    });
    const Record* last = nullptr;
    for (std::int64_t k = 0; k < n; ++k) last = &m.step();
    update_outputs(last);
  } else {
    robot::PlantInputs<double> in;
    in.voltage_right = state_.inputs[0];
    in.voltage_left = state_.inputs[1];
    for (int j = 0; j < robot::kServos; ++j) in.servo_command[j] = state_.inputs[2 + j];
    auto& p = *state_.plant;
    for (std::int64_t k = 0; k < n; ++k) p.step(in);
    update_outputs(nullptr);
  }
  state_.tick += n;
  return Status::kOk;
}

Status Instance::terminate() {
  if (admit(Call::kTerminate, "Terminate") != Status::kOk) return Status::kError;
  phase_ = Phase::kTerminated;
  return Status::kOk;
}

Status Instance::reset() {
  if (admit(Call::kReset, "Reset") != Status::kOk) return Status::kError;
  phase_ = Phase::kInstantiated;
  stop_time_defined_ = false;
  stop_time_ = 0.0;
  for (std::size_t i = 0; i < variables_.size(); ++i) {
    numbers_[i] = variables_[i].start;
    flags_[i] = variables_[i].start_flag;
    texts_[i] = variables_[i].start_text;
    is_set_[i] = 0;
  }
  state_ = Dynamic{};
  input_set_.fill(0);
  for (const auto& v : variables_)
    if (v.causality == Causality::kInput) state_.inputs[v.slot] = v.start;
  start_time_ = 0.0;
  return Status::kOk;
}

Status Instance::get_state(void** handle) {
  if (admit(Call::kFmuState, "GetFMUState") != Status::kOk) return Status::kError;
  if (handle == nullptr) return fail("GetFMUState: FMUState is NULL");
  if (*handle != nullptr) {
    *static_cast<Dynamic*>(*handle) = state_;
  } else {
    *handle = new Dynamic(state_);
  }
  return Status::kOk;
}

Status Instance::set_state(const void* handle) {
  if (handle == nullptr) return fail("SetFMUState: FMUState is NULL");
  if (phase_ != Phase::kStep && phase_ != Phase::kInitialization)
    return fail("SetFMUState: the instance must be initialised (the state holds the model, not its parameters)");
  const auto& state = *static_cast<const Dynamic*>(handle);
  if (state.loop.has_value() != state_.loop.has_value() || state.plant.has_value() != state_.plant.has_value())
    return fail("SetFMUState: the state is of another model or was taken before initialisation");
  state_ = state;
  return Status::kOk;
}

void Instance::free_state(void** handle) noexcept {
  if (handle == nullptr) return;
  delete static_cast<Dynamic*>(*handle);
  *handle = nullptr;
}

namespace {
struct StateHeader {
  char magic[8];
  std::uint64_t size;
  std::uint64_t token_hash;
};
constexpr std::size_t kSerializedSize = sizeof(StateHeader) + sizeof(Dynamic);
}  // namespace

Status Instance::serialized_size(std::size_t* size) {
  if (size == nullptr) return fail("SerializedFMUStateSize: size is NULL");
  *size = kSerializedSize;
  return Status::kOk;
}

Status Instance::serialize(const void* handle, unsigned char* out, std::size_t size) {
  if (handle == nullptr || out == nullptr) return fail("SerializeFMUState: a NULL argument");
  if (size < kSerializedSize)
    return fail("SerializeFMUState: size = " + std::to_string(size) + ", the state takes " +
                std::to_string(kSerializedSize) + " bytes");
  StateHeader h{{'m', 'o', 'b', 'a', 'r', 'm', 'S', '1'}, sizeof(Dynamic), fnv1a(token(kind_))};
  std::memcpy(out, &h, sizeof h);
  std::memcpy(out + sizeof h, handle, sizeof(Dynamic));
  return Status::kOk;
}

Status Instance::deserialize(const unsigned char* in, std::size_t size, void** handle) {
  if (in == nullptr || handle == nullptr) return fail("DeserializeFMUState: a NULL argument");
  if (phase_ != Phase::kStep && phase_ != Phase::kInitialization)
    return fail("DeserializeFMUState: initialise the instance first (a state holds the model, not its parameters)");
  if (size != kSerializedSize)
    return fail("DeserializeFMUState: " + std::to_string(size) + " bytes, expected " + std::to_string(kSerializedSize));
  StateHeader h{};
  std::memcpy(&h, in, sizeof h);
  if (std::memcmp(h.magic, "mobarmS1", 8) != 0 || h.size != sizeof(Dynamic) || h.token_hash != fnv1a(token(kind_)))
    return fail("DeserializeFMUState: not a state of this FMU (" + std::string(model_identifier(kind_)) + ", " +
                token(kind_) + ")");
  // The bytes overwrite a live copy of this instance's state, so every member is already an object
  // of the right type (and of this model: the token says so).  No member owns heap memory.
  auto* state = new Dynamic(state_);
  std::memcpy(static_cast<void*>(state), in + sizeof h, sizeof(Dynamic));
  free_state(handle);
  *handle = state;
  return Status::kOk;
}

}  // namespace mobarm::fmu
