// SPDX-License-Identifier: BSD-3-Clause
// The split loop (host/hil_simulator.hpp): the plant in double in the simulator, the float
// controller behind its own link end (LoopbackLine), every value through the frames.  Checked:
// it drives the scenario as the one-process robot does; lockstep over a line that loses and
// corrupts frames in both directions gives the fault-free run's records bit for bit; a silent
// controller brings the safe state; a peer of another version is refused naming both; a line that
// fails ends the run with its records kept.
#include <catch2/catch.hpp>

#include <cstring>
#include <string>
#include <vector>

#include "mobarm/core/random.hpp"
#include "mobarm/host/hil_lines.hpp"
#include "mobarm/host/hil_simulator.hpp"

using namespace mobarm;
using host::HilEnd;
using host::HilOptions;
using host::HilSimulator;

namespace {

robot::Scenario short_scenario() {
  robot::Scenario s = robot::paper_scenario();
  s.waypoints.clear();
  REQUIRE(s.waypoints.push_back({0.0, 0.0}));
  REQUIRE(s.waypoints.push_back({0.3, 0.1}));
  s.pushes.clear();
  s.duration_s = 10.0;
  return s;
}

struct Trace {
  std::vector<HilSimulator::Record> records;
  void operator()(const HilSimulator::Record& r) { records.push_back(r); }
};

// The loopback with faults on both directions: each frame written or read is dropped, or has a
// bit flipped, with the given probability each.
template <class Inner>
struct FaultyLine {
  Inner& inner;
  mobarm::Random rng{5};
  double p_drop = 0.02, p_flip = 0.02;
  std::uint64_t faults = 0;
  bool maybe(double p) { return rng.uniform(0, 1) < p; }
  bool write(const std::uint8_t* data, std::size_t n) noexcept {
    if (n > 1 && maybe(p_drop)) return ++faults, true;
    std::vector<std::uint8_t> bytes(data, data + n);
    if (n > 1 && maybe(p_flip)) {
      ++faults;
      const auto bit = rng.next() % (8 * n);
      bytes[bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
    }
    return inner.write(bytes.data(), bytes.size());
  }
  std::ptrdiff_t read(std::uint8_t* buffer, std::size_t n, std::int64_t timeout_ns) noexcept {
    std::uint8_t got[256];
    const auto k = inner.read(got, sizeof got, timeout_ns);
    if (k > 1 && maybe(p_drop)) return ++faults, 0;
    if (k > 1 && maybe(p_flip)) {
      ++faults;
      got[rng.next() % static_cast<std::uint64_t>(k)] ^= 0x10;
    }
    std::memcpy(buffer, got, static_cast<std::size_t>(std::min<std::ptrdiff_t>(k, std::ptrdiff_t(n))));
    return k;
  }
};

bool same(const HilSimulator::Record& a, const HilSimulator::Record& b) {
  auto bits = [](const auto& x, const auto& y) { return std::memcmp(&x, &y, sizeof x) == 0; };
  return a.time == b.time && bits(a.pose, b.pose) && bits(a.twist, b.twist) && bits(a.wheel_speed, b.wheel_speed) &&
         bits(a.joint_angle, b.joint_angle) && bits(a.wheel_voltage, b.wheel_voltage) &&
         bits(a.servo_command, b.servo_command) && bits(a.tool_world, b.tool_world) && a.mode == b.mode &&
         a.waypoint == b.waypoint && a.target == b.target && a.faults == b.faults;
}

std::int64_t first_tick_in(const std::vector<HilSimulator::Record>& rs, control::Mode m) {
  for (std::size_t k = 0; k < rs.size(); ++k)
    if (rs[k].mode == m) return static_cast<std::int64_t>(k);
  return -1;
}

}  // namespace

TEST_CASE("hil: the split loop drives the scenario as the one-process robot does", "[hil]") {
  const robot::Scenario s = short_scenario();
  auto sim = HilSimulator::create(s);
  REQUIRE(sim);
  auto controller = robot::RobotController<float>::create(s);
  REQUIRE(controller);
  host::LoopbackLine<robot::RobotController<float>> line(controller.value(), sim.value().tick_ns());
  Trace split;
  const std::int64_t ticks = 100'000;
  const auto st = sim.value().run(line, ticks, HilOptions{}, split, [] { return false; });
  INFO(st.message);
  REQUIRE(st.end == HilEnd::kCompleted);
  CHECK(st.ticks == ticks);
  CHECK(st.received.accepted == std::uint64_t(ticks) + 1);  // every answer and the hello
  CHECK(st.resent == 0);
  CHECK(line.controller_link().steps() == std::uint64_t(ticks));

  // The one-process robot in double: the split loop's float controller and binary32 frames leave
  // the mode switches on the same ticks here and the pose within 0.05 um (the bounds: one tick, 1 um).
  auto whole = robot::MobileManipulator<double>::create(s);
  REQUIRE(whole);
  std::vector<robot::Signals<double>> reference;
  whole.value().run(s.duration_s, [&](const robot::Signals<double>& r) { reference.push_back(r); });
  REQUIRE(reference.size() == split.records.size());
  for (const auto m : {control::Mode::kBraking, control::Mode::kArm, control::Mode::kDone}) {
    INFO(control::mode_name(m));
    const auto a = first_tick_in(split.records, m), b = first_tick_in(reference, m);
    REQUIRE(b > 0);
    CHECK(std::abs(a - b) <= 1);
  }
  double worst = 0;
  for (std::size_t k = 0; k < reference.size(); ++k)
    worst = std::max(worst, std::hypot(split.records[k].pose[0] - reference[k].pose[0],
                                       split.records[k].pose[1] - reference[k].pose[1]));
  CHECK(worst < 1e-6);
  CHECK(split.records.back().faults == 0);
}

TEST_CASE("hil: lockstep over a line losing and corrupting frames gives the fault-free records", "[hil]") {
  robot::Scenario s = short_scenario();
  s.duration_s = 8.0;
  const std::int64_t ticks = 80'000;
  auto run = [&](bool faulty, std::uint64_t* faults, host::HilStats* stats) {
    auto sim = HilSimulator::create(s);
    auto controller = robot::RobotController<float>::create(s);
    host::LoopbackLine<robot::RobotController<float>> line(controller.value(), sim.value().tick_ns());
    Trace t;
    HilOptions o;
    o.retry_s = 0;  // the loopback answers at once: anything not back is lost
    if (faulty) {
      FaultyLine<decltype(line)> bad{line};
      *stats = sim.value().run(bad, ticks, o, t, [] { return false; });
      *faults = bad.faults;
    } else {
      *stats = sim.value().run(line, ticks, o, t, [] { return false; });
    }
    return t.records;
  };
  std::uint64_t injected = 0;
  host::HilStats clean{}, noisy{};
  const auto a = run(false, nullptr, &clean);
  const auto b = run(true, &injected, &noisy);
  INFO(noisy.message);
  REQUIRE(noisy.end == HilEnd::kCompleted);
  REQUIRE(a.size() == b.size());
  std::size_t differ = 0;
  for (std::size_t k = 0; k < a.size(); ++k) differ += !same(a[k], b[k]);
  CHECK(differ == 0);
  CHECK(injected > 5000);
  CHECK(noisy.resent > 2000);
  const auto& c = noisy.received;
  CHECK(c.corrupted + c.truncated + c.oversized + c.malformed > 1000);
  CHECK(first_tick_in(b, control::Mode::kDone) > 0);
}

TEST_CASE("hil: a silent controller brings the safe state; the run goes on with it", "[hil]") {
  const robot::Scenario s = short_scenario();
  auto sim = HilSimulator::create(s);
  auto controller = robot::RobotController<float>::create(s);
  host::LoopbackLine<robot::RobotController<float>> inner(controller.value(), sim.value().tick_ns());
  // Answers until tick 20000 (2 s, the base driving), then nothing.
  struct Muted {
    decltype(inner)& line;
    std::int64_t writes = 0;
    bool write(const std::uint8_t* d, std::size_t n) noexcept {
      if (++writes > 20'002) return true;  // the flush, the hello, then 20000 ticks
      return line.write(d, n);
    }
    std::ptrdiff_t read(std::uint8_t* b, std::size_t n, std::int64_t t) noexcept { return line.read(b, n, t); }
  } muted{inner};
  Trace t;
  HilOptions o;
  o.timeout_s = 0.005;
  o.retry_s = 0.001;
  const auto st = sim.value().run(muted, 50'000, o, t, [] { return false; });
  REQUIRE(st.end == HilEnd::kCompleted);
  REQUIRE(st.safe_stop_tick == 20'000);
  const auto& before = t.records[20'000 - 1];
  CHECK(before.faults == 0);
  CHECK(std::abs(before.wheel_voltage[0]) > 0.1);
  for (std::size_t k = 20'000; k < t.records.size(); ++k) {
    const auto& r = t.records[k];
    REQUIRE((r.faults & robot::kFaultControllerSilent) != 0);
    REQUIRE(r.wheel_voltage[0] == 0.0);
    REQUIRE(r.wheel_voltage[1] == 0.0);
    REQUIRE(r.servo_command == t.records[20'000].servo_command);
  }
  // Held: the servos stay where they were, the wheels run down (the slow pole, 1.9/s, over 3 s).
  CHECK(std::abs(t.records.back().wheel_speed[0]) < 0.05 * std::abs(before.wheel_speed[0]));
  for (int j = 0; j < 3; ++j) CHECK(std::abs(t.records.back().joint_angle[j] - before.joint_angle[j]) < 1e-3);
}

TEST_CASE("hil: the handshake refuses another version or tick, naming both", "[hil]") {
  const robot::Scenario s = short_scenario();
  auto sim = HilSimulator::create(s);
  // A peer that answers every hello with its own, of version 2 or of another tick.
  struct Peer {
    hil::Hello mine;
    hil::FrameReader reader;
    std::vector<std::uint8_t> out;
    bool write(const std::uint8_t* d, std::size_t n) noexcept {
      for (std::size_t i = 0; i < n; ++i)
        if (reader.push(d[i]) == hil::Received::kFrame && reader.frame().type == hil::FrameType::kHello) {
          const auto w = hil::encode(mine, 0);
          out.insert(out.end(), w.bytes.begin(), w.bytes.begin() + static_cast<std::ptrdiff_t>(w.size));
        }
      return true;
    }
    std::ptrdiff_t read(std::uint8_t* b, std::size_t n, std::int64_t) noexcept {
      const std::size_t k = std::min(n, out.size());
      std::copy(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(k), b);
      out.erase(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(k));
      return static_cast<std::ptrdiff_t>(k);
    }
  };
  Peer v2;
  v2.mine.version = 2;
  v2.mine.tick_ns = 100'000;
  Trace t;
  auto st = sim.value().run(v2, 10, HilOptions{}, t, [] { return false; });
  CHECK(st.end == HilEnd::kRefused);
  CHECK(st.message == "protocol version: the simulator speaks 1, the controller 2");
  CHECK(st.peer_version == 2);
  CHECK(t.records.empty());
  Peer slow;
  slow.mine.tick_ns = 1'000'000;
  st = sim.value().run(slow, 10, HilOptions{}, t, [] { return false; });
  CHECK(st.end == HilEnd::kRefused);
  CHECK(st.message == "tick: the simulator steps every 100000 ns, the controller every 1000000 ns");
  // Nobody there.
  struct Nobody {
    bool write(const std::uint8_t*, std::size_t) noexcept { return true; }
    std::ptrdiff_t read(std::uint8_t*, std::size_t, std::int64_t) noexcept { return 0; }
  } nobody;
  HilOptions quick;
  quick.handshake_s = 0.05;
  st = sim.value().run(nobody, 10, quick, t, [] { return false; });
  CHECK(st.end == HilEnd::kRefused);
  CHECK_THAT(st.message, Catch::Contains("no controller answered the hello within 0.05"));
  // A run too long for the frames' 32-bit tick.
  st = sim.value().run(nobody, std::int64_t(1) << 32, quick, t, [] { return false; });
  CHECK(st.end == HilEnd::kRefused);
  CHECK_THAT(st.message, Catch::Contains("at most 2^32 - 1 ticks"));
}

TEST_CASE("hil: a line that fails ends the run with its records kept; Stop interrupts", "[hil]") {
  const robot::Scenario s = short_scenario();
  auto sim = HilSimulator::create(s);
  auto controller = robot::RobotController<float>::create(s);
  host::LoopbackLine<robot::RobotController<float>> inner(controller.value(), sim.value().tick_ns());
  struct Dying {
    decltype(inner)& line;
    std::int64_t writes = 0;
    bool write(const std::uint8_t* d, std::size_t n) noexcept { return ++writes <= 502 && line.write(d, n); }
    std::ptrdiff_t read(std::uint8_t* b, std::size_t n, std::int64_t t) noexcept { return line.read(b, n, t); }
  } dying{inner};
  Trace t;
  auto st = sim.value().run(dying, 10'000, HilOptions{}, t, [] { return false; });
  CHECK(st.end == HilEnd::kPortLost);
  CHECK(st.ticks == 500);
  CHECK(t.records.size() == 500);
  Trace u;
  int asked = 0;
  st = sim.value().run(inner, 10'000, HilOptions{}, u, [&] { return ++asked == 3; });
  CHECK(st.end == HilEnd::kInterrupted);
  CHECK(u.records.size() == 300);
}
