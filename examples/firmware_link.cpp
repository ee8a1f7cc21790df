// SPDX-License-Identifier: BSD-3-Clause
// The link's controller end compiled alone (hil/controller_link.hpp: the receiver, COBS, the CRC
// table, the frames), around a controller whose functions are only declared: the object's size
// is the protocol's code on the target, the controller's step apart (firmware_step.cpp's object).
#include "mobarm/control/supervisor.hpp"
#include "mobarm/hil/controller_link.hpp"

namespace {
struct NullPort {
  bool write(const std::uint8_t*, std::size_t) noexcept { return true; }
};
}  // namespace

/// The controller's interface the link uses; defined elsewhere (nowhere: the object is not linked).
struct ExternalController {
  using Scalar = float;
  using Joints = std::array<float, mobarm::robot::kServos>;
  using Measurements = mobarm::robot::PlantOutputs<float>;
  struct Index {
    std::size_t waypoint_index() const noexcept;
    std::size_t target_index() const noexcept;
  };
  void reset(const Joints& hold) noexcept;
  const mobarm::robot::PlantInputs<float>& step(const Measurements& m) noexcept;
  mobarm::control::Mode mode() const noexcept;
  const Index& base() const noexcept;
  const Index& supervisor() const noexcept;
  std::uint32_t faults() const noexcept;
};

using Link = mobarm::hil::ControllerLink<ExternalController>;
bool link_push(Link& link, std::uint8_t byte) noexcept {
  NullPort port;
  return link.push(byte, port);
}
