// SPDX-License-Identifier: BSD-3-Clause
// FMI 2.0 co-simulation: every function of fmi2Functions.h, each a shim over fmu::Instance (the same
// model, messages and states as FMI 3.0); exceptions become fmi2Error with a logged message.
#include <exception>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include "fmi2Functions.h"
#include "fmu_model.hpp"

using mobarm::fmu::Instance;
using mobarm::fmu::Status;

namespace {

struct Fmi2Instance {
  Instance model;
  fmi2CallbackFunctions callbacks;
  double start_time = 0.0;
  double last_successful_time = 0.0;
};

fmi2Status to_fmi2(Status s) {
  switch (s) {
    case Status::kOk: return fmi2OK;
    case Status::kWarning: return fmi2Warning;
    case Status::kDiscard: return fmi2Discard;
    case Status::kError: return fmi2Error;
    default: return fmi2Fatal;
  }
}

Fmi2Instance* of(fmi2Component c) { return static_cast<Fmi2Instance*>(c); }

template <class F>
fmi2Status guarded(fmi2Component c, const char* function, F&& f) {
  if (c == nullptr) return fmi2Error;
  try {
    return to_fmi2(f(*of(c)));
  } catch (const std::exception& e) {
    return to_fmi2(of(c)->model.fail(std::string(function) + ": " + e.what()));
  } catch (...) {
    return to_fmi2(of(c)->model.fail(std::string(function) + ": unknown error"));
  }
}

fmi2Status unsupported(fmi2Component c, const char* function) {
  if (c == nullptr) return fmi2Error;
  return to_fmi2(of(c)->model.unsupported(function));
}

// The FMI 2 logger is printf-like: a message goes through "%s", never as the format.
void log_to(const fmi2CallbackFunctions& cb, const std::string& name, Status s, std::string_view category,
            const std::string& message) {
  if (cb.logger)
    cb.logger(cb.componentEnvironment, name.c_str(), to_fmi2(s), std::string(category).c_str(), "%s", message.c_str());
}

}  // namespace

extern "C" {

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t, const fmi2String[]) {
  if (c == nullptr) return fmi2Error;
  of(c)->model.set_logging(loggingOn != 0);
  return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID, fmi2String,
                              const fmi2CallbackFunctions* functions, fmi2Boolean, fmi2Boolean loggingOn) {
  const fmi2CallbackFunctions cb = functions ? *functions : fmi2CallbackFunctions{};
  const std::string name = instanceName ? instanceName : "";
  auto refuse = [&](const std::string& message) -> fmi2Component {
    log_to(cb, name, Status::kError, "logStatusError", message);
    return nullptr;
  };
  try {
    if (fmuType != fmi2CoSimulation) return refuse("the mobarm FMUs are co-simulation FMUs only");
    const auto kind = mobarm::fmu::kind_of_token(fmuGUID ? fmuGUID : "");
    if (!kind)
      return refuse(std::string("fmuGUID '") + (fmuGUID ? fmuGUID : "NULL") + "' is not one of this binary's (" +
                    mobarm::fmu::token(mobarm::fmu::Kind::kPlant) + ", " +
                    mobarm::fmu::token(mobarm::fmu::Kind::kClosedLoop) + ")");
    return new (std::nothrow)
        Fmi2Instance{Instance(
                         *kind, name,
                         [cb, name](Status s, std::string_view category, const std::string& message) {
                           log_to(cb, name, s, category, message);
                         },
                         loggingOn != 0),
                     cb};
  } catch (const std::exception& e) {
    return refuse(std::string("fmi2Instantiate: ") + e.what());
  }
}

void fmi2FreeInstance(fmi2Component c) { delete of(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean, fmi2Real, fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
  return guarded(c, "fmi2SetupExperiment", [&](Fmi2Instance& i) {
    const Status s = i.model.setup_experiment(startTime, stopTimeDefined != fmi2False, stopTime);
    if (s == Status::kOk) i.start_time = startTime;
    return s;
  });
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
  return guarded(c, "fmi2EnterInitializationMode",
                 [&](Fmi2Instance& i) { return i.model.enter_initialization(i.start_time); });
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  return guarded(c, "fmi2ExitInitializationMode", [&](Fmi2Instance& i) { return i.model.exit_initialization(); });
}
fmi2Status fmi2Terminate(fmi2Component c) {
  return guarded(c, "fmi2Terminate", [&](Fmi2Instance& i) { return i.model.terminate(); });
}
fmi2Status fmi2Reset(fmi2Component c) {
  return guarded(c, "fmi2Reset", [&](Fmi2Instance& i) {
    i.start_time = 0.0;
    return i.model.reset();
  });
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
  return guarded(c, "fmi2GetReal", [&](Fmi2Instance& i) { return i.model.get_float64(vr, n, value); });
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
  return guarded(c, "fmi2SetReal", [&](Fmi2Instance& i) { return i.model.set_float64(vr, n, value); });
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference[], size_t n, fmi2Integer[]) {
  if (c == nullptr) return fmi2Error;
  return n == 0 ? fmi2OK : to_fmi2(of(c)->model.fail("fmi2GetInteger: the FMU has no Integer variable"));
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference[], size_t n, const fmi2Integer[]) {
  if (c == nullptr) return fmi2Error;
  return n == 0 ? fmi2OK : to_fmi2(of(c)->model.fail("fmi2SetInteger: the FMU has no Integer variable"));
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]) {
  return guarded(c, "fmi2GetBoolean", [&](Fmi2Instance& i) {
    std::unique_ptr<bool[]> b(new bool[n > 0 ? n : 1]);
    const Status s = i.model.get_boolean(vr, n, b.get());
    for (size_t k = 0; s == Status::kOk && k < n; ++k) value[k] = b[k] ? fmi2True : fmi2False;
    return s;
  });
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]) {
  return guarded(c, "fmi2SetBoolean", [&](Fmi2Instance& i) {
    std::unique_ptr<bool[]> b(new bool[n > 0 ? n : 1]);
    for (size_t k = 0; k < n; ++k) b[k] = value[k] != 0;
    return i.model.set_boolean(vr, n, b.get());
  });
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]) {
  return guarded(c, "fmi2GetString", [&](Fmi2Instance& i) { return i.model.get_string(vr, n, value); });
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]) {
  return guarded(c, "fmi2SetString", [&](Fmi2Instance& i) { return i.model.set_string(vr, n, value); });
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* state) {
  return guarded(c, "fmi2GetFMUstate", [&](Fmi2Instance& i) { return i.model.get_state(state); });
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
  return guarded(c, "fmi2SetFMUstate", [&](Fmi2Instance& i) { return i.model.set_state(state); });
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* state) {
  if (c == nullptr) return fmi2Error;
  Instance::free_state(state);
  return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate, size_t* size) {
  return guarded(c, "fmi2SerializedFMUstateSize", [&](Fmi2Instance& i) { return i.model.serialized_size(size); });
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serialized[], size_t size) {
  return guarded(c, "fmi2SerializeFMUstate", [&](Fmi2Instance& i) {
    return i.model.serialize(state, reinterpret_cast<unsigned char*>(serialized), size);
  });
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serialized[], size_t size, fmi2FMUstate* state) {
  return guarded(c, "fmi2DeSerializeFMUstate", [&](Fmi2Instance& i) {
    return i.model.deserialize(reinterpret_cast<const unsigned char*>(serialized), size, state);
  });
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference[], size_t, const fmi2ValueReference[],
                                        size_t, const fmi2Real[], fmi2Real[]) {
  return unsupported(c, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2EnterEventMode(fmi2Component c) { return unsupported(c, "fmi2EnterEventMode"); }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo*) { return unsupported(c, "fmi2NewDiscreteStates"); }
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { return unsupported(c, "fmi2EnterContinuousTimeMode"); }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean, fmi2Boolean*, fmi2Boolean*) {
  return unsupported(c, "fmi2CompletedIntegratorStep");
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real) { return unsupported(c, "fmi2SetTime"); }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real[], size_t) {
  return unsupported(c, "fmi2SetContinuousStates");
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real[], size_t) { return unsupported(c, "fmi2GetDerivatives"); }
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real[], size_t) {
  return unsupported(c, "fmi2GetEventIndicators");
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real[], size_t) {
  return unsupported(c, "fmi2GetContinuousStates");
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real[], size_t) {
  return unsupported(c, "fmi2GetNominalsOfContinuousStates");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference[], size_t, const fmi2Integer[],
                                       const fmi2Real[]) {
  return unsupported(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference[], size_t, const fmi2Integer[],
                                        fmi2Real[]) {
  return unsupported(c, "fmi2GetRealOutputDerivatives");
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean) {
  return guarded(c, "fmi2DoStep", [&](Fmi2Instance& i) {
    const Status s = i.model.do_step(currentCommunicationPoint, communicationStepSize);
    i.last_successful_time = i.model.time();
    return s;
  });
}
fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep (doStep never returns pending)"); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind, fmi2Status*) {
  return unsupported(c, "fmi2GetStatus (doStep never returns pending)");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) {
  return guarded(c, "fmi2GetRealStatus", [&](Fmi2Instance& i) {
    if (s != fmi2LastSuccessfulTime || value == nullptr)
      return i.model.fail("fmi2GetRealStatus: only fmi2LastSuccessfulTime is available");
    *value = i.last_successful_time;
    return Status::kOk;
  });
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind, fmi2Integer*) {
  return unsupported(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value) {
  return guarded(c, "fmi2GetBooleanStatus", [&](Fmi2Instance& i) {
    if (s != fmi2Terminated || value == nullptr)
      return i.model.fail("fmi2GetBooleanStatus: only fmi2Terminated is available");
    *value = fmi2False;
    return Status::kOk;
  });
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind, fmi2String*) {
  return unsupported(c, "fmi2GetStringStatus");
}

}  // extern "C"
