// SPDX-License-Identifier: BSD-3-Clause
// FMI 3.0 co-simulation: every function of fmi3Functions.h, each a shim over fmu::Instance that
// turns any exception into fmi3Error with a logged message (never an abort across the C boundary).
#include <cstring>
#include <exception>
#include <new>
#include <string>

#include "fmi3Functions.h"
#include "fmu_model.hpp"

using mobarm::fmu::Instance;
using mobarm::fmu::Status;

namespace {

struct Fmi3Instance {
  Instance model;
  fmi3InstanceEnvironment environment;
  fmi3LogMessageCallback log;
};

fmi3Status to_fmi3(Status s) {
  switch (s) {
    case Status::kOk: return fmi3OK;
    case Status::kWarning: return fmi3Warning;
    case Status::kDiscard: return fmi3Discard;
    case Status::kError: return fmi3Error;
    default: return fmi3Fatal;
  }
}

Instance* model_of(fmi3Instance instance) { return &static_cast<Fmi3Instance*>(instance)->model; }

template <class F>
fmi3Status guarded(fmi3Instance instance, const char* function, F&& f) {
  if (instance == nullptr) return fmi3Error;
  try {
    return to_fmi3(f(*model_of(instance)));
  } catch (const std::exception& e) {
    return to_fmi3(model_of(instance)->fail(std::string(function) + ": " + e.what()));
  } catch (...) {
    return to_fmi3(model_of(instance)->fail(std::string(function) + ": unknown error"));
  }
}

// Every variable is a scalar: one value per value reference.
template <class F>
fmi3Status scalars(fmi3Instance instance, const char* function, size_t n, size_t nValues, F&& f) {
  return guarded(instance, function, [&](Instance& m) {
    if (nValues != n) return m.fail(std::string(function) + ": nValues != nValueReferences (the FMU has no arrays)");
    return f(m);
  });
}

fmi3Status no_variables(fmi3Instance instance, const char* function, size_t n) {
  if (n == 0 || instance == nullptr) return instance == nullptr ? fmi3Error : fmi3OK;
  return to_fmi3(model_of(instance)->fail(std::string(function) + ": the FMU has no variable of this type"));
}

fmi3Status unsupported(fmi3Instance instance, const char* function) {
  if (instance == nullptr) return fmi3Error;
  return to_fmi3(model_of(instance)->unsupported(function));
}

}  // namespace

extern "C" {

const char* fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t, const fmi3String[]) {
  if (instance == nullptr) return fmi3Error;
  model_of(instance)->set_logging(loggingOn);
  return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean,
                                          fmi3InstanceEnvironment environment, fmi3LogMessageCallback log) {
  if (log) log(environment, fmi3Error, "logStatusError", "the mobarm FMUs are co-simulation FMUs only");
  return nullptr;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean,
                                               fmi3InstanceEnvironment environment, fmi3LogMessageCallback log,
                                               fmi3ClockUpdateCallback, fmi3LockPreemptionCallback,
                                               fmi3UnlockPreemptionCallback) {
  if (log) log(environment, fmi3Error, "logStatusError", "the mobarm FMUs are co-simulation FMUs only");
  return nullptr;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken, fmi3String,
                                         fmi3Boolean, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference[], size_t,
                                         fmi3InstanceEnvironment environment, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback) {
  auto refuse = [&](const std::string& message) -> fmi3Instance {
    if (log) log(environment, fmi3Error, "logStatusError", message.c_str());
    return nullptr;
  };
  try {
    const auto kind = mobarm::fmu::kind_of_token(instantiationToken ? instantiationToken : "");
    if (!kind)
      return refuse(std::string("instantiationToken '") + (instantiationToken ? instantiationToken : "NULL") +
                    "' is not one of this binary's (" + mobarm::fmu::token(mobarm::fmu::Kind::kPlant) + ", " +
                    mobarm::fmu::token(mobarm::fmu::Kind::kClosedLoop) + ")");
    if (eventModeUsed) return refuse("eventModeUsed: the FMU has no event mode");
    (void)earlyReturnAllowed;  // it never returns early
    auto* p = new (std::nothrow)
        Fmi3Instance{Instance(
                         *kind, instanceName ? instanceName : "",
                         [environment, log](Status s, std::string_view category, const std::string& message) {
                           if (log) log(environment, to_fmi3(s), std::string(category).c_str(), message.c_str());
                         },
                         loggingOn),
                     environment, log};
    return p;
  } catch (const std::exception& e) {
    return refuse(std::string("fmi3InstantiateCoSimulation: ") + e.what());
  }
}

void fmi3FreeInstance(fmi3Instance instance) { delete static_cast<Fmi3Instance*>(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean, fmi3Float64, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
  return guarded(instance, "fmi3EnterInitializationMode", [&](Instance& m) {
    return m.enter_initialization(startTime, stopTimeDefined != fmi3False, stopTime);
  });
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
  return guarded(instance, "fmi3ExitInitializationMode", [&](Instance& m) { return m.exit_initialization(); });
}
fmi3Status fmi3EnterEventMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterEventMode"); }
fmi3Status fmi3Terminate(fmi3Instance instance) {
  return guarded(instance, "fmi3Terminate", [&](Instance& m) { return m.terminate(); });
}
fmi3Status fmi3Reset(fmi3Instance instance) {
  return guarded(instance, "fmi3Reset", [&](Instance& m) { return m.reset(); });
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 values[],
                          size_t nValues) {
  return scalars(instance, "fmi3GetFloat64", n, nValues, [&](Instance& m) { return m.get_float64(vr, n, values); });
}
fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Float64 values[],
                          size_t nValues) {
  return scalars(instance, "fmi3SetFloat64", n, nValues, [&](Instance& m) { return m.set_float64(vr, n, values); });
}
fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Boolean values[],
                          size_t nValues) {
  return scalars(instance, "fmi3GetBoolean", n, nValues, [&](Instance& m) { return m.get_boolean(vr, n, values); });
}
fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Boolean values[],
                          size_t nValues) {
  return scalars(instance, "fmi3SetBoolean", n, nValues, [&](Instance& m) { return m.set_boolean(vr, n, values); });
}
fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3String values[],
                         size_t nValues) {
  return scalars(instance, "fmi3GetString", n, nValues, [&](Instance& m) { return m.get_string(vr, n, values); });
}
fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3String values[],
                         size_t nValues) {
  return scalars(instance, "fmi3SetString", n, nValues, [&](Instance& m) { return m.set_string(vr, n, values); });
}

#define MOBARM_NO_TYPE(Name, T)                                                                              \
  fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference[], size_t n, T[], size_t) {       \
    return no_variables(instance, "fmi3Get" #Name, n);                                                       \
  }                                                                                                          \
  fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference[], size_t n, const T[], size_t) { \
    return no_variables(instance, "fmi3Set" #Name, n);                                                       \
  }
MOBARM_NO_TYPE(Float32, fmi3Float32)
MOBARM_NO_TYPE(Int8, fmi3Int8)
MOBARM_NO_TYPE(UInt8, fmi3UInt8)
MOBARM_NO_TYPE(Int16, fmi3Int16)
MOBARM_NO_TYPE(UInt16, fmi3UInt16)
MOBARM_NO_TYPE(Int32, fmi3Int32)
MOBARM_NO_TYPE(UInt32, fmi3UInt32)
MOBARM_NO_TYPE(Int64, fmi3Int64)
MOBARM_NO_TYPE(UInt64, fmi3UInt64)
#undef MOBARM_NO_TYPE

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference[], size_t n, size_t[], fmi3Binary[], size_t) {
  return no_variables(instance, "fmi3GetBinary", n);
}
fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference[], size_t n, const size_t[],
                         const fmi3Binary[], size_t) {
  return no_variables(instance, "fmi3SetBinary", n);
}
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference[], size_t n, fmi3Clock[]) {
  return no_variables(instance, "fmi3GetClock", n);
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference[], size_t n, const fmi3Clock[]) {
  return no_variables(instance, "fmi3SetClock", n);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference, size_t*) {
  return unsupported(instance, "fmi3GetNumberOfVariableDependencies");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference, size_t[], fmi3ValueReference[],
                                       size_t[], fmi3DependencyKind[], size_t) {
  return unsupported(instance, "fmi3GetVariableDependencies");
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState* state) {
  return guarded(instance, "fmi3GetFMUState", [&](Instance& m) { return m.get_state(state); });
}
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state) {
  return guarded(instance, "fmi3SetFMUState", [&](Instance& m) { return m.set_state(state); });
}
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState* state) {
  if (instance == nullptr) return fmi3Error;
  Instance::free_state(state);
  return fmi3OK;
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState, size_t* size) {
  return guarded(instance, "fmi3SerializedFMUStateSize", [&](Instance& m) { return m.serialized_size(size); });
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state, fmi3Byte serialized[], size_t size) {
  return guarded(instance, "fmi3SerializeFMUState", [&](Instance& m) { return m.serialize(state, serialized, size); });
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serialized[], size_t size,
                                   fmi3FMUState* state) {
  return guarded(instance, "fmi3DeserializeFMUState",
                 [&](Instance& m) { return m.deserialize(serialized, size, state); });
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference[], size_t,
                                        const fmi3ValueReference[], size_t, const fmi3Float64[], size_t, fmi3Float64[],
                                        size_t) {
  return unsupported(instance, "fmi3GetDirectionalDerivative");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference[], size_t,
                                    const fmi3ValueReference[], size_t, const fmi3Float64[], size_t, fmi3Float64[],
                                    size_t) {
  return unsupported(instance, "fmi3GetAdjointDerivative");
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
  return unsupported(instance, "fmi3EnterConfigurationMode");
}
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
  return unsupported(instance, "fmi3ExitConfigurationMode");
}
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference[], size_t, fmi3Float64[],
                                  fmi3IntervalQualifier[]) {
  return unsupported(instance, "fmi3GetIntervalDecimal");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference[], size_t, fmi3UInt64[],
                                   fmi3UInt64[], fmi3IntervalQualifier[]) {
  return unsupported(instance, "fmi3GetIntervalFraction");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference[], size_t, fmi3Float64[]) {
  return unsupported(instance, "fmi3GetShiftDecimal");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference[], size_t, fmi3UInt64[], fmi3UInt64[]) {
  return unsupported(instance, "fmi3GetShiftFraction");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference[], size_t, const fmi3Float64[]) {
  return unsupported(instance, "fmi3SetIntervalDecimal");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference[], size_t, const fmi3UInt64[],
                                   const fmi3UInt64[]) {
  return unsupported(instance, "fmi3SetIntervalFraction");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference[], size_t, const fmi3Float64[]) {
  return unsupported(instance, "fmi3SetShiftDecimal");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference[], size_t, const fmi3UInt64[],
                                const fmi3UInt64[]) {
  return unsupported(instance, "fmi3SetShiftFraction");
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
  return unsupported(instance, "fmi3EvaluateDiscreteStates");
}
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean*, fmi3Boolean*, fmi3Boolean*, fmi3Boolean*,
                                    fmi3Boolean*, fmi3Float64*) {
  return unsupported(instance, "fmi3UpdateDiscreteStates");
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
  return unsupported(instance, "fmi3EnterContinuousTimeMode");
}
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean, fmi3Boolean*, fmi3Boolean*) {
  return unsupported(instance, "fmi3CompletedIntegratorStep");
}
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64) { return unsupported(instance, "fmi3SetTime"); }
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64[], size_t) {
  return unsupported(instance, "fmi3SetContinuousStates");
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64[], size_t) {
  return unsupported(instance, "fmi3GetContinuousStateDerivatives");
}
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64[], size_t) {
  return unsupported(instance, "fmi3GetEventIndicators");
}
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64[], size_t) {
  return unsupported(instance, "fmi3GetContinuousStates");
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64[], size_t) {
  return unsupported(instance, "fmi3GetNominalsOfContinuousStates");
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t*) {
  return unsupported(instance, "fmi3GetNumberOfEventIndicators");
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t*) {
  return unsupported(instance, "fmi3GetNumberOfContinuousStates");
}
fmi3Status fmi3EnterStepMode(fmi3Instance instance) { return unsupported(instance, "fmi3EnterStepMode"); }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference[], size_t, const fmi3Int32[],
                                    fmi3Float64[], size_t) {
  return unsupported(instance, "fmi3GetOutputDerivatives");
}
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean, fmi3Boolean* eventHandlingNeeded, fmi3Boolean* terminateSimulation,
                      fmi3Boolean* earlyReturn, fmi3Float64* lastSuccessfulTime) {
  return guarded(instance, "fmi3DoStep", [&](Instance& m) {
    const Status s = m.do_step(currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = m.time();
    return s;
  });
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference, fmi3Float64) {
  return unsupported(instance, "fmi3ActivateModelPartition");
}

/// modelDescription.xml of model `kind` (0 plant, 1 closed loop) for FMI `version` (2 or 3), for the
/// packer and `mobarm fmu`; NULL for an unknown pair.  The text lives as long as the library.
__attribute__((visibility("default"))) const char* mobarm_fmu_model_description(int kind, int version) {
  static std::string texts[2][2];
  if ((kind != 0 && kind != 1) || (version != 2 && version != 3)) return nullptr;
  try {
    auto& t = texts[kind][version - 2];
    if (t.empty()) t = mobarm::fmu::model_description(static_cast<mobarm::fmu::Kind>(kind), version);
    return t.c_str();
  } catch (...) {
    return nullptr;
  }
}

}  // extern "C"
