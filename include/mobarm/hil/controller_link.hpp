// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The controller's end of the link (protocol.hpp): what a board, the emulated Cortex-M4F or a host
// process runs around a RobotController.  Feed it the bytes the line delivers; it answers
//   a hello      with its own (its version and tick), and starts only when both agree;
//   a sensor     frame new to it with one controller step and the actuator frame of that step
//                (kSensorReset first resets the controller, holding the hello's servo commands);
//   a duplicate  of the sensor frame it answered last with that answer again, unchanged: the
//                simulator sends a frame again when the answer was lost, and the controller must
//                not step twice for one tick.
// Firmware-safe: noexcept, no allocation; the port is any object with
// `bool write(const std::uint8_t*, std::size_t) noexcept` (the whole frame or false).
#include <cstddef>
#include <cstdint>

#include "mobarm/hil/protocol.hpp"

namespace mobarm::hil {

/// What a port offers the link: a whole frame written, or false when the line is gone.
template <class P>
concept FramePort = requires(P port, const std::uint8_t* data, std::size_t n) {
  { port.write(data, n) }
  noexcept->std::same_as<bool>;
};

/// The controller's end of the link (see the file's header).
template <class Controller>
class ControllerLink {
 public:
  /// Arithmetic type of the controller.
  using Scalar = typename Controller::Scalar;

  /// Around `controller`, whose tick is `tick_ns`.
  ControllerLink(Controller& controller, std::uint32_t tick_ns) noexcept : controller_(controller), tick_ns_(tick_ns) {}

  /// Takes one byte off the line, answering through `port` when it completes a frame.  Returns false
  /// when an answer could not be written (the line is gone).
  template <FramePort Port>
  bool push(std::uint8_t byte, Port& port) noexcept {
    switch (reader_.push(byte)) {
      case Received::kNothing: return true;
      case Received::kDuplicate: {
        const Frame& d = reader_.last_duplicate();
        if (d.type == FrameType::kSensor && answered_ && d.sensor.tick == answer_tick_) {
          ++resent_;
          return port.write(answer_.bytes.data(), answer_.size);
        }
        return true;
      }
      case Received::kFrame: break;
    }
    const Frame& f = reader_.frame();
    if (f.type == FrameType::kHello) {
      peer_version_ = f.hello.version;
      started_ = f.hello.version == kProtocolVersion && f.hello.tick_ns == tick_ns_;
      hold_ = f.hello.servo_hold;
      answered_ = false;
      Hello mine;
      mine.tick_ns = tick_ns_;
      mine.servo_hold = hold_;
      const WireFrame w = encode(mine, sequence_++);
      return port.write(w.bytes.data(), w.size);
    }
    if (f.type != FrameType::kSensor) return true;
    if (!started_) {
      ++refused_;
      return true;
    }
    if (f.sensor.flags & kSensorReset) {
      typename Controller::Joints hold{};
      for (std::size_t j = 0; j < hold.size(); ++j) hold[j] = Scalar(hold_[j]);
      controller_.reset(hold);
    }
    typename Controller::Measurements m;
    convert(f.sensor.measurements, m);
    const auto& in = controller_.step(m);
    answer_ = encode_actuator(f.sensor.tick, in, static_cast<std::uint8_t>(controller_.mode()),
                              static_cast<std::uint8_t>(controller_.base().waypoint_index()),
                              static_cast<std::uint8_t>(controller_.supervisor().target_index()), controller_.faults(),
                              sequence_++);
    answer_tick_ = f.sensor.tick;
    answered_ = true;
    ++steps_;
    return port.write(answer_.bytes.data(), answer_.size);
  }

  /// What the receiver counted.
  [[nodiscard]] const LinkCounters& counters() const noexcept { return reader_.counters(); }
  /// Whether a hello agreed on the version and the tick.
  [[nodiscard]] bool started() const noexcept { return started_; }
  /// The version of the last hello heard (0 before one).
  [[nodiscard]] std::uint16_t peer_version() const noexcept { return peer_version_; }
  /// Controller steps taken.
  [[nodiscard]] std::uint64_t steps() const noexcept { return steps_; }
  /// Answers sent again for a sensor frame sent again.
  [[nodiscard]] std::uint64_t resent() const noexcept { return resent_; }
  /// Sensor frames refused before an agreed hello.
  [[nodiscard]] std::uint64_t refused() const noexcept { return refused_; }

 private:
  static void convert(const robot::PlantOutputs<float>& in, robot::PlantOutputs<Scalar>& out) noexcept {
    if constexpr (std::is_same_v<Scalar, float>) {
      out = in;
    } else {
      const float* src = &in.wheel_speed_right;
      float flat[kMeasurementValues];
      std::memcpy(flat, src, sizeof flat);
      Scalar wide[kMeasurementValues];
      for (std::size_t i = 0; i < kMeasurementValues; ++i) wide[i] = Scalar(flat[i]);
      std::memcpy(&out, wide, sizeof out);
    }
  }

  Controller& controller_;
  std::uint32_t tick_ns_;
  FrameReader reader_;
  WireFrame answer_{};
  std::uint32_t answer_tick_ = 0;
  bool answered_ = false;
  bool started_ = false;
  std::uint16_t peer_version_ = 0;
  std::array<float, robot::kServos> hold_{};
  std::uint32_t sequence_ = 0;
  std::uint64_t steps_ = 0, resent_ = 0, refused_ = 0;
};

}  // namespace mobarm::hil
