// SPDX-License-Identifier: BSD-3-Clause
// The link's framing (hil/cobs.hpp, hil/crc32.hpp) against published vectors, its frames against
// their schemas, and its receiver against a line that flips bits, drops, repeats and cuts frames:
// every chunk that is not a frame as sent is dropped and counted, no frame is taken twice or out
// of order, and the counts are those a model of the faulted line predicts.
#include <catch2/catch.hpp>

#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "mobarm/core/random.hpp"
#include "mobarm/hil/protocol.hpp"

using namespace mobarm::hil;

namespace {
std::vector<std::uint8_t> encode_bytes(const std::vector<std::uint8_t>& in) {
  std::vector<std::uint8_t> out(cobs_encoded_size(in.size()));
  out.resize(cobs_encode(in.data(), in.size(), out.data()));
  return out;
}
std::vector<std::uint8_t> decode_bytes(const std::vector<std::uint8_t>& in) {
  std::vector<std::uint8_t> out(in.size());
  const auto n = cobs_decode(in.data(), in.size(), out.data(), out.size());
  if (n < 0) return {0xEE, 0xEE};
  out.resize(static_cast<std::size_t>(n));
  return out;
}
}  // namespace

TEST_CASE("hil: CRC-32 gives the catalogue's check value", "[hil]") {
  const char* digits = "123456789";
  CHECK(crc32(reinterpret_cast<const std::uint8_t*>(digits), 9) == 0xCBF43926u);
  CHECK(crc32(nullptr, 0) == 0u);
}

TEST_CASE("hil: COBS encodes the published examples and round-trips any bytes", "[hil]") {
  using V = std::vector<std::uint8_t>;
  // Cheshire and Baker's examples as the COBS literature tabulates them.
  const std::vector<std::pair<V, V>> cases{
      {{0x00}, {0x01, 0x01}},
      {{0x00, 0x00}, {0x01, 0x01, 0x01}},
      {{0x00, 0x11, 0x00}, {0x01, 0x02, 0x11, 0x01}},
      {{0x11, 0x22, 0x00, 0x33}, {0x03, 0x11, 0x22, 0x02, 0x33}},
      {{0x11, 0x22, 0x33, 0x44}, {0x05, 0x11, 0x22, 0x33, 0x44}},
      {{0x11, 0x00, 0x00, 0x00}, {0x02, 0x11, 0x01, 0x01, 0x01}},
  };
  for (const auto& [raw, coded] : cases) {
    CHECK(encode_bytes(raw) == coded);
    CHECK(decode_bytes(coded) == raw);
  }
  V run(254);
  for (std::size_t i = 0; i < run.size(); ++i) run[i] = static_cast<std::uint8_t>(i + 1);
  const V coded = encode_bytes(run);
  CHECK(coded.size() == 255 + 1);  // a full block and the empty one after it
  CHECK(coded[0] == 0xFF);
  CHECK(decode_bytes(coded) == run);
  mobarm::Random rng(7);
  for (int trial = 0; trial < 2000; ++trial) {
    V bytes(rng.next() % 600);
    for (auto& b : bytes) b = rng.next() % 4 == 0 ? 0 : static_cast<std::uint8_t>(rng.next());
    const V c = encode_bytes(bytes);
    CHECK(std::find(c.begin(), c.end(), 0) == c.end());
    CHECK(c.size() <= cobs_encoded_size(bytes.size()));
    REQUIRE(decode_bytes(c) == bytes);
  }
  // No encoding: a zero inside, a code past the end, too little room.
  std::uint8_t out[8];
  const std::uint8_t zero_inside[] = {0x03, 0x11, 0x00};
  const std::uint8_t past_end[] = {0x05, 0x11, 0x22};
  const std::uint8_t long_run[] = {0x05, 0x11, 0x22, 0x33, 0x44};
  CHECK(cobs_decode(zero_inside, 3, out, 8) == -1);
  CHECK(cobs_decode(past_end, 3, out, 8) == -1);
  CHECK(cobs_decode(long_run, 5, out, 3) == -1);
}

namespace {
mobarm::robot::PlantOutputs<float> distinct_outputs(float base) {
  mobarm::robot::PlantOutputs<float> o;
  float v = base;
  o.wheel_speed_right = v += 1.25f;
  o.wheel_speed_left = v += 1.25f;
  o.wheel_angle = {v += 1.25f, v += 1.25f};
  for (auto& q : o.joint_angle) q = v += 1.25f;
  o.pose = {v += 1.25f, v += 1.25f, v += 1.25f, v += 1.25f};
  o.twist = {v += 1.25f, v += 1.25f};
  return o;
}
Frame read_one(const WireFrame& w) {
  FrameReader r;
  Received got = Received::kNothing;
  for (std::size_t i = 0; i < w.size; ++i) got = r.push(w.bytes[i]);
  REQUIRE(got == Received::kFrame);
  REQUIRE(r.counters().accepted == 1);
  return r.frame();
}
}  // namespace

TEST_CASE("hil: every frame type carries its fields through the line unchanged", "[hil]") {
  const auto o = distinct_outputs(-3.0f);
  const Frame s = read_one(encode_sensor<float>(4'000'000'123u, kSensorReset, {-7, 2'000'000'000}, o, 77));
  CHECK(s.type == FrameType::kSensor);
  CHECK(s.sequence == 77);
  CHECK(s.sensor.tick == 4'000'000'123u);
  CHECK(s.sensor.flags == kSensorReset);
  CHECK(s.sensor.encoder_count == std::array<std::int32_t, 2>{-7, 2'000'000'000});
  // Field by field through the schema: each component in its place.
  mobarm::robot::for_each_plant_field(mobarm::robot::plant_output_fields<float>(), [&](const auto& field) {
    INFO(field.name);
    CHECK(field.get(s.sensor.measurements) == field.get(o));
  });
  // A double plant's outputs are rounded to binary32 once.
  mobarm::robot::PlantOutputs<double> wide;
  wide.pose.x = 0.1;
  CHECK(read_one(encode_sensor<double>(0, 0, {}, wide, 1)).sensor.measurements.pose.x == 0.1f);

  mobarm::robot::PlantInputs<float> in;
  in.voltage_right = -12.5f;
  in.voltage_left = 3.0e-39f;  // subnormal
  in.servo_command = {0.5f, -0.25f, 1e30f, -0.0f};
  const Frame a = read_one(encode_actuator<float>(99, in, 2, 1, 3, 0x21u, 5));
  CHECK(a.type == FrameType::kActuator);
  CHECK(a.actuator.tick == 99);
  CHECK(a.actuator.inputs.voltage_right == in.voltage_right);
  CHECK(a.actuator.inputs.voltage_left == in.voltage_left);
  CHECK(a.actuator.inputs.servo_command == in.servo_command);
  CHECK(std::signbit(a.actuator.inputs.servo_command[3]));
  CHECK(a.actuator.mode == 2);
  CHECK(a.actuator.waypoint == 1);
  CHECK(a.actuator.target == 3);
  CHECK(a.actuator.faults == 0x21u);

  Hello h;
  h.version = 0xBEEF;
  h.tick_ns = 100'000;
  h.servo_hold = {1, 2, 3, 4};
  const Frame hf = read_one(encode(h, 0));
  CHECK(hf.hello.version == 0xBEEF);
  CHECK(hf.hello.tick_ns == 100'000);
  CHECK(hf.hello.servo_hold == h.servo_hold);
  CHECK(encode_sensor<float>(0, 0, {}, o, 0).size <= kMaxFrameBytes);
}

TEST_CASE("hil: sequence numbers count duplicates and gaps, across the 32-bit wrap", "[hil]") {
  FrameReader r;
  const auto o = distinct_outputs(0);
  auto feed = [&](std::uint32_t seq) {
    const WireFrame w = encode_sensor<float>(seq, 0, {}, o, seq);
    Received got = Received::kNothing;
    for (std::size_t i = 0; i < w.size; ++i) got = r.push(w.bytes[i]);
    return got;
  };
  CHECK(feed(0xFFFFFFFEu) == Received::kFrame);
  CHECK(feed(0xFFFFFFFFu) == Received::kFrame);
  CHECK(feed(0xFFFFFFFFu) == Received::kDuplicate);
  CHECK(feed(2) == Received::kFrame);      // 0 and 1 lost over the wrap
  CHECK(feed(1) == Received::kDuplicate);  // late: older than one taken
  CHECK(r.counters().accepted == 3);
  CHECK(r.counters().duplicated == 2);
  CHECK(r.counters().missing == 2);
  // A hello restarts the numbering: the peer began again.
  const WireFrame h = encode(Hello{}, 0);
  for (std::size_t i = 0; i < h.size; ++i) r.push(h.bytes[i]);
  CHECK(feed(1) == Received::kFrame);
  CHECK(r.counters().missing == 2);
}

TEST_CASE("hil: a faulty line: 10^5 frames, bit flips, drops, duplicates and cuts; nothing bad taken", "[hil]") {
  // The line: 1 % of frames get a bit flipped (anywhere, the delimiter included), 1 % are dropped,
  // 1 % sent twice, 1 % cut short.  The model: split the faulted byte stream at its zeros; a chunk
  // that equals a frame as sent is that frame, any other chunk must be dropped.
  mobarm::Random rng(36);
  std::vector<std::uint8_t> line;
  std::vector<std::vector<std::uint8_t>> sent;
  constexpr std::uint32_t kFrames = 100'000;
  for (std::uint32_t seq = 1; seq <= kFrames; ++seq) {
    auto o = distinct_outputs(static_cast<float>(seq));
    WireFrame w = seq % 3 == 0 ? encode_actuator<float>(seq, {}, 1, 0, 0, seq, seq)
                               : encode_sensor<float>(seq, 0, {1, -1}, o, seq);
    std::vector<std::uint8_t> bytes(w.bytes.begin(), w.bytes.begin() + static_cast<std::ptrdiff_t>(w.size));
    sent.push_back(bytes);
    const auto fault = rng.next() % 100;
    if (fault == 0) {  // flip one bit
      const auto bit = rng.next() % (8 * bytes.size());
      bytes[bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
    } else if (fault == 1) {  // drop
      continue;
    } else if (fault == 2) {  // twice
      line.insert(line.end(), bytes.begin(), bytes.end());
    } else if (fault == 3) {  // cut: keep 1 .. size - 2 bytes and the delimiter
      const auto keep = 1 + rng.next() % (bytes.size() - 2);
      bytes.erase(bytes.begin() + static_cast<std::ptrdiff_t>(keep), bytes.end() - 1);
    }
    line.insert(line.end(), bytes.begin(), bytes.end());
  }
  // The model's expectations.
  // Keyed by the bytes as a string (GCC 12 warns falsely on a map of byte vectors).
  auto key = [](const std::vector<std::uint8_t>& v) { return std::string(v.begin(), v.end()); };
  std::map<std::string, std::uint32_t> frame_of;
  for (std::uint32_t i = 0; i < kFrames; ++i) frame_of[key(sent[i])] = i + 1;
  std::uint64_t bad_chunks = 0, duplicates = 0;
  std::vector<std::uint32_t> expected;
  {
    std::vector<std::uint8_t> chunk;
    std::uint32_t last = 0;
    for (const auto b : line) {
      chunk.push_back(b);
      if (b != 0) continue;
      if (chunk.size() > 1) {
        const auto it = frame_of.find(key(chunk));
        if (it == frame_of.end()) {
          ++bad_chunks;
        } else if (it->second <= last) {
          ++duplicates;
        } else {
          expected.push_back(it->second);
          last = it->second;
        }
      }
      chunk.clear();
    }
  }
  FrameReader r;
  std::vector<std::uint32_t> taken;
  for (const auto b : line) {
    if (r.push(b) != Received::kFrame) continue;
    const Frame& f = r.frame();
    taken.push_back(f.sequence);
    // What is taken is what was sent under that number, field for field.
    if (f.type == FrameType::kSensor) {
      REQUIRE(f.sensor.tick == f.sequence);
      REQUIRE(f.sensor.measurements.twist.omega == distinct_outputs(static_cast<float>(f.sequence)).twist.omega);
      REQUIRE(f.sensor.measurements.wheel_speed_right ==
              distinct_outputs(static_cast<float>(f.sequence)).wheel_speed_right);
    } else {
      REQUIRE(f.type == FrameType::kActuator);
      REQUIRE(f.actuator.faults == f.sequence);
    }
  }
  const LinkCounters& c = r.counters();
  CHECK(taken == expected);
  CHECK(c.accepted == expected.size());
  CHECK(c.corrupted + c.truncated + c.oversized + c.malformed == bad_chunks);
  CHECK(c.duplicated == duplicates);
  CHECK(c.missing == expected.back() - expected.front() + 1 - expected.size());
  // Every fault kind occurred and was seen.
  CHECK(c.corrupted > 500);
  CHECK(c.truncated > 500);
  CHECK(c.duplicated > 500);
  CHECK(c.missing > 2000);
  CHECK(c.oversized > 0);  // a flipped delimiter runs two frames together
}
