// SPDX-License-Identifier: BSD-3-Clause
// An FMU instance's states: saved, restored, freed, serialised and read back (checked by a hash).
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
