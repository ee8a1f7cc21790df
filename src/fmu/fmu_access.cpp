// SPDX-License-Identifier: BSD-3-Clause
// An FMU instance's variables read and written: each call checks the references, the types and
// whether the phase allows it.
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

}  // namespace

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

}  // namespace mobarm::fmu
