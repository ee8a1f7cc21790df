// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The link between the simulator (the plant) and a controller that runs elsewhere: a board on a
// serial port, or the emulated Cortex-M4F on QEMU's character device (docs/guide/hil.md).
//
// On the line, every frame is COBS(payload, CRC-32 of the payload, little-endian) and a zero byte.
// A payload is a type byte, the sender's sequence number (u32, little-endian, one more per frame
// sent; a frame sent again keeps its number) and a body of fixed length per type:
//
//   hello     magic "MBRM", protocol version (u16), the sender's tick in ns (u32), the plant's
//             steady servo commands at home (4 x f32: the controller's bumpless start)
//   sensor    the tick (u32), flags (u8: kSensorReset on a run's first tick, kSensorSafeStop once
//             the simulator holds its safe state), the encoder counts (2 x i32), then the
//             controller's measurements as binary32, in the plant outputs' schema order
//   actuator  the tick it answers (u32), the plant inputs as binary32 in their schema order, the
//             controller's mode, waypoint and target (u8 each) and its fault bits (u32)
//
// Values cross as binary32: the controller on the target computes in float, and a double plant's
// outputs are rounded once, on the way out (so a host run of the split loop sees exactly what the
// target sees).  The receiver (FrameReader) drops whatever does not decode and counts it by kind;
// the sequence numbers then count the frames lost between two good ones and the duplicates.
// Firmware-safe: header-only, noexcept, no allocation.
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>

#include "mobarm/hil/cobs.hpp"
#include "mobarm/hil/crc32.hpp"
#include "mobarm/robot/robot_plant.hpp"

namespace mobarm::hil {

/// The protocol's version: a change of any frame's layout is a new version.
inline constexpr std::uint16_t kProtocolVersion = 1;
/// The hello's first four bytes.
inline constexpr std::array<std::uint8_t, 4> kMagic{'M', 'B', 'R', 'M'};

/// What a frame carries (its payload's first byte).
enum class FrameType : std::uint8_t { kHello = 1, kSensor = 2, kActuator = 3 };

/// Sensor flags.
enum SensorFlags : std::uint8_t {
  kSensorReset = 1u << 0,     ///< the run's first tick: the controller starts from its reset state
  kSensorSafeStop = 1u << 1,  ///< the simulator holds its safe state (the controller fell silent)
};

/// A hello: who speaks which version at which tick.
struct Hello {
  std::uint16_t version = kProtocolVersion;        ///< the sender's protocol version
  std::uint32_t tick_ns = 0;                       ///< the sender's tick [ns]
  std::array<float, robot::kServos> servo_hold{};  ///< the plant's steady servo commands at home
};

/// A sensor frame: what the controller reads at one tick.
struct SensorFrame {
  std::uint32_t tick = 0;                       ///< the simulator's tick
  std::uint8_t flags = 0;                       ///< SensorFlags
  std::array<std::int32_t, 2> encoder_count{};  ///< right, left
  robot::PlantOutputs<float> measurements;      ///< as the scenario's sensors deliver them
};

/// An actuator frame: what the controller commands in answer to a sensor frame.
struct ActuatorFrame {
  std::uint32_t tick = 0;            ///< the tick of the sensor frame it answers
  robot::PlantInputs<float> inputs;  ///< wheel voltages, servo commands
  std::uint8_t mode = 0;             ///< the controller's control::Mode
  std::uint8_t waypoint = 0;         ///< the base controller's waypoint
  std::uint8_t target = 0;           ///< the supervisor's arm target
  std::uint32_t faults = 0;          ///< the controller's fault bits (robot::Fault)
};

namespace detail {

/// The number of binary32 values of a plant schema (plant_input_fields / plant_output_fields).
template <class Fields, class Record>
constexpr std::size_t schema_values(const Fields& fields) noexcept {
  std::size_t n = 0;
  robot::for_each_plant_field(fields, [&](const auto& field) { n += field.get(Record{}).size(); });
  return n;
}

inline void put_u8(std::uint8_t*& p, std::uint8_t v) noexcept { *p++ = v; }
inline void put_u16(std::uint8_t*& p, std::uint16_t v) noexcept {
  for (int k = 0; k < 2; ++k) *p++ = static_cast<std::uint8_t>(v >> (8 * k));
}
inline void put_u32(std::uint8_t*& p, std::uint32_t v) noexcept {
  for (int k = 0; k < 4; ++k) *p++ = static_cast<std::uint8_t>(v >> (8 * k));
}
inline void put_f32(std::uint8_t*& p, float v) noexcept {
  std::uint32_t bits;
  std::memcpy(&bits, &v, sizeof bits);
  put_u32(p, bits);
}
inline std::uint8_t get_u8(const std::uint8_t*& p) noexcept { return *p++; }
inline std::uint16_t get_u16(const std::uint8_t*& p) noexcept {
  const auto v = static_cast<std::uint16_t>(p[0] | (p[1] << 8));
  p += 2;
  return v;
}
inline std::uint32_t get_u32(const std::uint8_t*& p) noexcept {
  const std::uint32_t v =
      std::uint32_t(p[0]) | (std::uint32_t(p[1]) << 8) | (std::uint32_t(p[2]) << 16) | (std::uint32_t(p[3]) << 24);
  p += 4;
  return v;
}
inline float get_f32(const std::uint8_t*& p) noexcept {
  const std::uint32_t bits = get_u32(p);
  float v;
  std::memcpy(&v, &bits, sizeof v);
  return v;
}

/// Writes every component of `record`'s schema fields as binary32.
template <class Fields, class Record>
void put_schema(std::uint8_t*& p, const Fields& fields, const Record& record) noexcept {
  robot::for_each_plant_field(fields, [&](const auto& field) {
    for (const auto v : field.get(record)) put_f32(p, static_cast<float>(v));
  });
}

/// Reads a float record written by put_schema.  The schema lists each record's components in their
/// memory order and the record holds nothing else (asserted), so the values are its bytes.
template <class Record>
void get_record(const std::uint8_t*& p, Record& record, std::size_t values) noexcept {
  float flat[sizeof(Record) / sizeof(float)];
  for (std::size_t i = 0; i < values; ++i) flat[i] = get_f32(p);
  std::memcpy(&record, flat, sizeof record);
}

}  // namespace detail

/// Bytes of every payload's header: the type byte and the sequence number.
inline constexpr std::size_t kHeaderBytes = 1 + 4;
/// The measurements' binary32 values: the plant outputs' schema components.
inline constexpr std::size_t kMeasurementValues =
    detail::schema_values<decltype(robot::plant_output_fields<float>()), robot::PlantOutputs<float>>(
        robot::plant_output_fields<float>());
/// The plant inputs' binary32 values: their schema's components.
inline constexpr std::size_t kInputValues =
    detail::schema_values<decltype(robot::plant_input_fields<float>()), robot::PlantInputs<float>>(
        robot::plant_input_fields<float>());
/// Bytes of a hello's payload (header included, the CRC excluded).
inline constexpr std::size_t kHelloBytes = kHeaderBytes + 4 + 2 + 4 + 4 * robot::kServos;
/// Bytes of a sensor frame's payload (header included, the CRC excluded).
inline constexpr std::size_t kSensorBytes = kHeaderBytes + 4 + 1 + 8 + 4 * kMeasurementValues;
/// Bytes of an actuator frame's payload (header included, the CRC excluded).
inline constexpr std::size_t kActuatorBytes = kHeaderBytes + 4 + 4 * kInputValues + 3 + 4;
/// The longest payload.
inline constexpr std::size_t kMaxPayloadBytes = kSensorBytes > kHelloBytes ? kSensorBytes : kHelloBytes;
/// The longest frame on the line (CRC, COBS overhead and delimiter included).
inline constexpr std::size_t kMaxFrameBytes = cobs_encoded_size(kMaxPayloadBytes + 4) + 1;

/// The payload length of frame type byte `type`, 0 for no type.
[[nodiscard]] constexpr std::size_t payload_bytes(std::uint8_t type) noexcept {
  switch (static_cast<FrameType>(type)) {
    case FrameType::kHello: return kHelloBytes;
    case FrameType::kSensor: return kSensorBytes;
    case FrameType::kActuator: return kActuatorBytes;
  }
  return 0;
}

/// One frame ready for the line.
struct WireFrame {
  std::array<std::uint8_t, kMaxFrameBytes> bytes;  ///< COBS, then the zero delimiter (size of them written)
  std::size_t size = 0;                            ///< bytes used
};

static_assert(sizeof(robot::PlantOutputs<float>) == kMeasurementValues * sizeof(float) &&
                  std::is_trivially_copyable_v<robot::PlantOutputs<float>>,
              "the measurements are their schema's floats and nothing else");
static_assert(sizeof(robot::PlantInputs<float>) == kInputValues * sizeof(float) &&
                  std::is_trivially_copyable_v<robot::PlantInputs<float>>,
              "the plant inputs are their schema's floats and nothing else");

namespace detail {
/// Appends the CRC, COBS-encodes and delimits the payload `payload[0, n)`.
inline WireFrame seal(std::uint8_t* payload, std::size_t n) noexcept {
  std::uint8_t* p = payload + n;
  put_u32(p, crc32(payload, n));
  WireFrame f;
  f.size = cobs_encode(payload, n + 4, f.bytes.data());
  f.bytes[f.size++] = 0;
  return f;
}
inline void put_header(std::uint8_t*& p, FrameType type, std::uint32_t sequence) noexcept {
  put_u8(p, static_cast<std::uint8_t>(type));
  put_u32(p, sequence);
}
}  // namespace detail

/// The hello `h` as frame number `sequence`.
[[nodiscard]] inline WireFrame encode(const Hello& h, std::uint32_t sequence) noexcept {
  std::uint8_t payload[kMaxPayloadBytes + 4];
  std::uint8_t* p = payload;
  detail::put_header(p, FrameType::kHello, sequence);
  for (const auto b : kMagic) detail::put_u8(p, b);
  detail::put_u16(p, h.version);
  detail::put_u32(p, h.tick_ns);
  for (const float v : h.servo_hold) detail::put_f32(p, v);
  return detail::seal(payload, kHelloBytes);
}

/// The sensor frame `s` as frame number `sequence`; a double plant's measurements are rounded to
/// binary32 here.
template <class Scalar>
[[nodiscard]] WireFrame encode_sensor(std::uint32_t tick, std::uint8_t flags, const std::array<std::int32_t, 2>& counts,
                                      const robot::PlantOutputs<Scalar>& measurements,
                                      std::uint32_t sequence) noexcept {
  std::uint8_t payload[kMaxPayloadBytes + 4];
  std::uint8_t* p = payload;
  detail::put_header(p, FrameType::kSensor, sequence);
  detail::put_u32(p, tick);
  detail::put_u8(p, flags);
  for (const auto c : counts) detail::put_u32(p, static_cast<std::uint32_t>(c));
  detail::put_schema(p, robot::plant_output_fields<Scalar>(), measurements);
  return detail::seal(payload, kSensorBytes);
}

/// The actuator frame answering `tick` as frame number `sequence`.
template <class Scalar>
[[nodiscard]] WireFrame encode_actuator(std::uint32_t tick, const robot::PlantInputs<Scalar>& inputs, std::uint8_t mode,
                                        std::uint8_t waypoint, std::uint8_t target, std::uint32_t faults,
                                        std::uint32_t sequence) noexcept {
  std::uint8_t payload[kMaxPayloadBytes + 4];
  std::uint8_t* p = payload;
  detail::put_header(p, FrameType::kActuator, sequence);
  detail::put_u32(p, tick);
  detail::put_schema(p, robot::plant_input_fields<Scalar>(), inputs);
  detail::put_u8(p, mode);
  detail::put_u8(p, waypoint);
  detail::put_u8(p, target);
  detail::put_u32(p, faults);
  return detail::seal(payload, kActuatorBytes);
}

/// What a receiver counts, by kind.  A chunk is the bytes between two delimiters.
struct LinkCounters {
  std::uint64_t accepted = 0;    ///< frames decoded, checked and new
  std::uint64_t corrupted = 0;   ///< chunks of their type's length whose COBS or CRC is wrong
  std::uint64_t truncated = 0;   ///< chunks shorter than their type's frame (or than any frame)
  std::uint64_t oversized = 0;   ///< chunks longer than their type's frame (two run together: a delimiter lost)
  std::uint64_t malformed = 0;   ///< chunks with a valid CRC but an unknown type, a wrong length or magic
  std::uint64_t duplicated = 0;  ///< good frames whose sequence number was already seen
  std::uint64_t missing = 0;     ///< sequence numbers skipped between two good frames: frames lost
};

/// One decoded, checked frame.
struct Frame {
  FrameType type{};            ///< which of the bodies below holds the frame
  std::uint32_t sequence = 0;  ///< the sender's number
  Hello hello;                 ///< a hello's body
  SensorFrame sensor;          ///< a sensor frame's body
  ActuatorFrame actuator;      ///< an actuator frame's body
};

/// What a byte completed.
enum class Received : std::uint8_t {
  kNothing,    ///< no frame, or one dropped and counted
  kFrame,      ///< a new good frame: frame()
  kDuplicate,  ///< a good frame already seen (counted): last_duplicate()
};

/// The receiving end of one direction of the link: bytes in, checked frames out.  Feed it what the
/// line delivers, in any pieces; push() returns kFrame when the byte completed a frame that
/// decoded, passed its CRC, has its type's length and is newer than every frame before it (then
/// frame() holds it).  Everything else is dropped and counted (counters()).  A hello restarts the
/// sequence: the peer started again.
class FrameReader {
 public:
  /// Takes one byte off the line.
  Received push(std::uint8_t byte) noexcept {
    if (byte != 0) {
      if (size_ < chunk_.size()) chunk_[size_] = byte;
      if (size_ < SIZE_MAX) ++size_;
      return Received::kNothing;
    }
    const std::size_t n = size_;
    size_ = 0;
    if (n == 0) return Received::kNothing;  // consecutive delimiters: a sender flushing the line
    return accept(n);
  }

  /// The last frame push() returned true for.
  [[nodiscard]] const Frame& frame() const noexcept { return slots_[current_]; }
  /// The counts so far.
  [[nodiscard]] const LinkCounters& counters() const noexcept { return counters_; }
  /// The last good frame refused as a duplicate (a frame sent again: its sender lost the answer).
  /// Valid until the next push().
  [[nodiscard]] const Frame& last_duplicate() const noexcept { return slots_[duplicate_]; }
  /// Forgets the partial chunk and the sequence (the counts stay).
  void restart() noexcept {
    size_ = 0;
    have_sequence_ = false;
  }

 private:
  // Classified by length first: below 254 bytes COBS adds exactly one, so a chunk's length tells a
  // truncated frame (or two run together) before any decoding; the type is the chunk's second byte
  // unless the first (a COBS code of 1) says it is zero, which no type is.
  Received accept(std::size_t n) noexcept {
    const std::uint8_t type = n >= 2 && chunk_[0] > 1 ? chunk_[1] : 0;
    const std::size_t expected = payload_bytes(type);
    const std::size_t expected_chunk = expected + 4 + 1;
    if (n > chunk_.size() || (expected != 0 && n > expected_chunk)) {
      ++counters_.oversized;
      return Received::kNothing;
    }
    if (n < kHeaderBytes + 4 + 1 || (expected != 0 && n < expected_chunk)) {
      ++counters_.truncated;
      return Received::kNothing;
    }
    // Decoded in place (COBS never writes ahead of what it reads), into the frame slot not in
    // force: a frame refused leaves frame() as it was, and a duplicate stays readable.
    std::uint8_t* payload = chunk_.data();
    const std::ptrdiff_t decoded = cobs_decode(chunk_.data(), n, payload, chunk_.size());
    if (decoded < 0 || decoded < static_cast<std::ptrdiff_t>(kHeaderBytes + 4)) {
      ++counters_.corrupted;
      return Received::kNothing;
    }
    const auto m = static_cast<std::size_t>(decoded);
    const std::uint8_t* c = payload + m - 4;
    if (detail::get_u32(c) != crc32(payload, m - 4)) {
      ++counters_.corrupted;
      return Received::kNothing;
    }
    if (expected == 0 || m != expected + 4) {
      ++counters_.malformed;
      return Received::kNothing;
    }
    const std::uint8_t* p = payload;
    Frame& f = slots_[1 - current_];
    f.type = static_cast<FrameType>(detail::get_u8(p));
    f.sequence = detail::get_u32(p);
    switch (f.type) {
      case FrameType::kHello: {
        std::array<std::uint8_t, 4> magic{};
        for (auto& b : magic) b = detail::get_u8(p);
        if (magic != kMagic) {
          ++counters_.malformed;
          return Received::kNothing;
        }
        f.hello.version = detail::get_u16(p);
        f.hello.tick_ns = detail::get_u32(p);
        for (auto& v : f.hello.servo_hold) v = detail::get_f32(p);
        have_sequence_ = false;  // the peer (re)starts its numbering
        break;
      }
      case FrameType::kSensor:
        f.sensor.tick = detail::get_u32(p);
        f.sensor.flags = detail::get_u8(p);
        for (auto& count : f.sensor.encoder_count) count = static_cast<std::int32_t>(detail::get_u32(p));
        detail::get_record(p, f.sensor.measurements, kMeasurementValues);
        break;
      case FrameType::kActuator:
        f.actuator.tick = detail::get_u32(p);
        detail::get_record(p, f.actuator.inputs, kInputValues);
        f.actuator.mode = detail::get_u8(p);
        f.actuator.waypoint = detail::get_u8(p);
        f.actuator.target = detail::get_u8(p);
        f.actuator.faults = detail::get_u32(p);
        break;
    }
    if (have_sequence_) {
      // Modular: the numbers wrap after 2^32 frames (five days at 10 kHz) and stay ordered.
      const auto ahead = static_cast<std::int32_t>(f.sequence - last_sequence_);
      if (ahead <= 0) {
        ++counters_.duplicated;
        duplicate_ = 1 - current_;
        return Received::kDuplicate;
      }
      counters_.missing += static_cast<std::uint64_t>(ahead - 1);
    }
    have_sequence_ = true;
    last_sequence_ = f.sequence;
    current_ = 1 - current_;
    ++counters_.accepted;
    return Received::kFrame;
  }

  std::array<std::uint8_t, kMaxFrameBytes - 1> chunk_{};
  std::size_t size_ = 0;
  std::array<Frame, 2> slots_{};  // the frame in force, and the one being decoded
  int current_ = 0, duplicate_ = 1;
  LinkCounters counters_{};
  std::uint32_t last_sequence_ = 0;
  bool have_sequence_ = false;
};

}  // namespace mobarm::hil
