// SPDX-License-Identifier: BSD-3-Clause
// The paper scenario as firmware runs it, for the emulated Cortex-M4F (QEMU mps2-an386) and, from
// the same source, for the host: static storage, no heap once the loop starts, a fixed-rate step.
//
// Prints (every float as the hex of its bits, so that nothing is lost in formatting):
//   scalar float|double
//   trace K x y heading wheel_R wheel_L theta1 theta2 theta3 tool_x tool_y tool_z   every 0.1 s
//   switch_tick N            the first tick in the arm mode
//   target I ERROR           closest approach of the tool to arm target I [m]
//   checksum H               FNV-1a 64 over the trace's bits
// and on the target, measured with SysTick under QEMU's -icount shift=0 (one instruction per
// virtual nanosecond; calibrated against a loop of known length):
//   insn_per_tick C, insn closed_loop|closed_loop_worst|plant|encoders|double_closed_loop N (per step),
//   worst_window_end_tick K (where the worst 1000-step window ends),
//   stack_bytes_startup S (construction included), stack_bytes_loop L (the loop's, measured from
//   its first step), ram_bytes R (.data + .bss), robot_bytes B, heap_calls_in_loop 0
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <optional>

#include "mobarm/hil/protocol.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#if defined(__arm__)
#include "mps2_an386/board.hpp"
#endif

#ifndef MOBARM_TRACE_SCALAR
#define MOBARM_TRACE_SCALAR float
#endif

namespace {

using Scalar = MOBARM_TRACE_SCALAR;
using Robot = mobarm::robot::MobileManipulator<Scalar>;
constexpr long kTraceEvery = 1000;  // ticks: 0.1 s
constexpr int kTraceColumns = 11;
constexpr long kMaxTraceRows = 1300;

std::optional<Robot> g_robot;
std::array<std::array<Scalar, kTraceColumns>, kMaxTraceRows> g_trace;

std::uint64_t fnv1a(std::uint64_t h, const void* data, std::size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 0x100000001b3ull;
  return h;
}

[[maybe_unused]] void print_bits(float v) {
  std::uint32_t b;
  std::memcpy(&b, &v, sizeof b);
  std::printf(" %08lx", static_cast<unsigned long>(b));
}
void print_bits(double v) {
  std::uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  std::printf(" %08lx%08lx", static_cast<unsigned long>(b >> 32), static_cast<unsigned long>(b & 0xffffffffu));
}

#if defined(__arm__)
// --- the target: SysTick as the instruction counter, the stack painted, malloc watched ---------
volatile std::uint32_t& syst_csr = *reinterpret_cast<volatile std::uint32_t*>(0xE000E010u);
volatile std::uint32_t& syst_rvr = *reinterpret_cast<volatile std::uint32_t*>(0xE000E014u);
volatile std::uint32_t& syst_cvr = *reinterpret_cast<volatile std::uint32_t*>(0xE000E018u);
constexpr std::uint32_t kSysTickMask = 0xFFFFFFu;

void systick_start() {
  syst_rvr = kSysTickMask;
  syst_cvr = 0;
  syst_csr = 5;  // enabled, processor clock, no interrupt
}
std::uint32_t systick() { return syst_cvr; }
/// Ticks from `before` to now (a 24-bit down counter: windows must stay below 2^24 ticks).
std::uint32_t ticks_since(std::uint32_t before) { return (before - systick()) & kSysTickMask; }

/// Instructions per SysTick tick: a loop of exactly 2 instructions per turn.
double calibrate() {
  constexpr std::uint32_t kTurns = 1000000;
  const std::uint32_t before = systick();
  std::uint32_t n = kTurns;
  __asm__ volatile("1: subs %0, %0, #1\n bne 1b" : "+r"(n) : : "cc");
  const std::uint32_t ticks = ticks_since(before);
  return 2.0 * kTurns / ticks;
}

extern "C" std::uint32_t __data_start__, __bss_end__;
using board::address;
using board::stack_used;

bool g_in_loop = false;
unsigned g_heap_calls_in_loop = 0;
}  // namespace

extern "C" void* __real_malloc(std::size_t);
extern "C" void* __wrap_malloc(std::size_t n) {
  if (g_in_loop) ++g_heap_calls_in_loop;
  return __real_malloc(n);
}

namespace {
/// The plant alone, inputs held (W of the benchmarks): instructions per step.
[[gnu::noinline]] double plant_cost(const mobarm::robot::Scenario& scenario, double insn_per_tick) {
  static std::optional<mobarm::robot::RobotPlant<float>> plant;
  plant.emplace(mobarm::robot::RobotPlant<float>::parts(Robot::plant_parameters(scenario)).value());
  const mobarm::robot::PlantInputs<float> in{1.0f, 0.8f, {1000.0f, 1000.0f, 1000.0f, 1000.0f}};
  std::uint64_t total = 0;
  for (int w = 0; w < 100; ++w) {
    const std::uint32_t before = systick();
    for (int k = 0; k < 1000; ++k) plant->step(in);
    total += ticks_since(before);
  }
  return double(total) * insn_per_tick / 100000.0;
}

/// The two wheel encoders' updates of one step (part of the closed loop's cost), wheels at 20 rad/s.
[[gnu::noinline]] double encoder_cost(const mobarm::robot::Scenario& scenario, double insn_per_tick) {
  static std::optional<mobarm::robot::Encoder<float>> encoders[2];
  for (auto& e : encoders)
    e.emplace(mobarm::robot::Encoder<float>::create(scenario.robot.sensors.encoder, scenario.robot.plant.dt).value());
  std::uint64_t total = 0;
  float angle = 0.0f;
  for (int w = 0; w < 100; ++w) {
    const std::uint32_t before = systick();
    for (int k = 0; k < 1000; ++k) {
      angle += 2e-3f;
      encoders[0]->update(angle, 6.0f);
      encoders[1]->update(angle, 6.0f);
    }
    total += ticks_since(before);
  }
  return double(total) * insn_per_tick / 100000.0;
}

/// Software double: the same closed loop over its first 2 s (the driving phase).
[[gnu::noinline]] double double_cost(const mobarm::robot::Scenario& scenario, double insn_per_tick) {
  static std::optional<mobarm::robot::MobileManipulator<double>> robot;
  if (mobarm::robot::MobileManipulator<double>::create_in(robot, scenario)) return -1.0;
  std::uint64_t total = 0;
  for (int w = 0; w < 20; ++w) {
    const std::uint32_t before = systick();
    for (int k = 0; k < 1000; ++k) robot->step();
    total += ticks_since(before);
  }
  return double(total) * insn_per_tick / 20000.0;
}

/// The closed loop with an arm path in force (one IK per step): a 0.3 m drive, then a joint-space
/// move to the paper's first target and a 100 mm line at 50 mm/s; mean over 10,000 steps of the line.
[[gnu::noinline]] double path_cost(double insn_per_tick) {
  using mobarm::control::PathSegment;
  using mobarm::control::PathSegmentKind;
  static mobarm::robot::Scenario scenario = [] {
    auto s = mobarm::robot::paper_scenario();
    s.waypoints = {{0, 0}, {0.3, 0}};
    s.pushes.clear();
    s.arm_targets.clear();
    s.arm_path = {PathSegment{PathSegmentKind::kMove, {0.100, 0.050, 0.100}},
                  PathSegment{PathSegmentKind::kLine, {0.100, -0.050, 0.100}}};
    return s;
  }();
  static std::optional<Robot> robot;
  if (Robot::create_in(robot, scenario)) return -1.0;
  // To the line: the drive, the switch, the move.
  while (
      !(robot->controller().on_path() && robot->controller().path_time() > robot->controller().path().motion_start(1)))
    robot->step();
  std::uint64_t total = 0;
  for (int w = 0; w < 10; ++w) {
    const std::uint32_t before = systick();
    for (int k = 0; k < 1000; ++k) robot->step();
    total += ticks_since(before);
  }
  return double(total) * insn_per_tick / 10000.0;
}

/// The link's work on the board per tick (hil/protocol.hpp), the controller's step apart: a sensor
/// frame's bytes through the receiver (COBS, CRC, checks) and the actuator frame encoded.  Mean
/// over 1000 frames: 100 numbered ones, ten times over (the receiver restarted between).
[[gnu::noinline]] double link_cost(double insn_per_tick) {
  static std::array<mobarm::hil::WireFrame, 100> frames;
  mobarm::robot::PlantOutputs<float> m{};
  for (std::size_t i = 0; i < frames.size(); ++i) {
    m.pose.x = 0.001f * static_cast<float>(i);
    m.joint_angle = {0.1f, 1.2f, 0.9f, 1.5f};
    frames[i] = mobarm::hil::encode_sensor<float>(static_cast<std::uint32_t>(i), 0, {0, 0}, m,
                                                  static_cast<std::uint32_t>(i + 1));
  }
  static mobarm::hil::FrameReader reader;
  const mobarm::robot::PlantInputs<float> in{1.5f, -0.5f, {1.0f, 1.2f, 0.9f, 1.5f}};
  volatile std::size_t sink = 0;
  const std::uint32_t before = systick();
  for (int round = 0; round < 10; ++round) {
    reader.restart();
    for (const auto& f : frames)
      for (std::size_t b = 0; b < f.size; ++b)
        if (reader.push(f.bytes[b]) == mobarm::hil::Received::kFrame)
          sink = mobarm::hil::encode_actuator<float>(reader.frame().sensor.tick, in, 0, 0, 0, 0, 1).size;
  }
  const std::uint32_t ticks = ticks_since(before);
  (void)sink;
  return reader.counters().accepted == 10 * frames.size() ? double(ticks) * insn_per_tick / 1000.0 : -1.0;
}

struct Cost {
  double closed_loop = 0, closed_loop_worst = 0, plant = 0, double_closed_loop = 0, float_first_2s = 0, encoders = 0,
         on_path = 0, link = 0;
};
#endif

/// Construction in a frame of its own, in place into the static robot: its stack (the robot's
/// parts and the planning's frames) is the start-up's, and is gone when the loop runs.
[[gnu::noinline]] bool construct(const mobarm::robot::Scenario& scenario) {
  if (auto refused = Robot::create_in(g_robot, scenario)) {
    char message[192];
    mobarm::describe(*refused, message, sizeof message);
    std::printf("configuration rejected: %s\n", message);
    return false;
  }
  return true;
}

}  // namespace

int main() {
#if defined(__arm__)
  systick_start();
  const double insn_per_tick = calibrate();
  std::uint64_t window_ticks = 0, first_2s_ticks = 0, worst_window = 0, window = 0;
  long worst_window_end = 0;
#endif
  static const mobarm::robot::Scenario scenario = mobarm::robot::paper_scenario();
  if (!construct(scenario)) return 1;
  std::printf("scalar %s\n", sizeof(Scalar) == 4 ? "float" : "double");
#if defined(__arm__)
  // Start-up (painted by the reset handler) so far; the loop's own use is measured below its caller's frame.
  const std::uint32_t stack_startup = stack_used();
  board::paint_stack();
  const std::uintptr_t loop_frame = board::stack_pointer();
#endif

  const long ticks = static_cast<long>(scenario.duration_s / scenario.robot.plant.dt + 0.5);
  long switch_tick = -1, rows = 0;
  std::array<double, mobarm::robot::kMaxArmTargets> closest;
  closest.fill(1e9);
#if defined(__arm__)
  g_in_loop = true;
#endif
  for (long k = 0; k < ticks; ++k) {
#if defined(__arm__)
    const std::uint32_t before = systick();
#endif
    const auto& s = g_robot->step();
#if defined(__arm__)
    // The step alone is timed: this program's own bookkeeping below (the closest approach in
    // double, which the M4F computes in software) is no part of the loop's cost.  A step's time is
    // read to one SysTick tick (40 instructions); over a window of 1000 the reading errors average
    // out, and the two reads around the call add a few instructions per step.
    window += ticks_since(before);
    if ((k + 1) % kTraceEvery == 0) {
      window_ticks += window;
      if (k < 20000) first_2s_ticks += window;
      if (window > worst_window) {
        worst_window = window;
        worst_window_end = k + 1;
      }
      window = 0;
    }
#endif
    if (switch_tick < 0 && s.mode == mobarm::control::Mode::kArm) switch_tick = k;
    if (s.target < scenario.arm_targets.size() && switch_tick >= 0) {
      const auto& t = scenario.arm_targets[s.target];
      const double dx = double(s.tool_arm[0]) - t.x, dy = double(s.tool_arm[1]) - t.y, dz = double(s.tool_arm[2]) - t.z;
      closest[s.target] = std::fmin(closest[s.target], std::sqrt(dx * dx + dy * dy + dz * dz));
    }
    if (k % kTraceEvery == 0 && rows < kMaxTraceRows) {
      g_trace[rows++] = {s.pose[0],        s.pose[1],        s.pose[3],        s.wheel_speed[0],
                         s.wheel_speed[1], s.joint_angle[0], s.joint_angle[1], s.joint_angle[2],
                         s.tool_arm[0],    s.tool_arm[1],    s.tool_arm[2]};
    }
  }
#if defined(__arm__)
  g_in_loop = false;
  const std::uint32_t stack_loop =
      stack_used() - static_cast<std::uint32_t>(address(&__StackTop) - loop_frame);  // below main's frame
  Cost cost;
  cost.closed_loop = double(window_ticks) * insn_per_tick / double(ticks);
  cost.closed_loop_worst = double(worst_window) * insn_per_tick / double(kTraceEvery);
  cost.float_first_2s = double(first_2s_ticks) * insn_per_tick / 20000.0;
  cost.plant = plant_cost(scenario, insn_per_tick);
  cost.double_closed_loop = double_cost(scenario, insn_per_tick);
  cost.encoders = encoder_cost(scenario, insn_per_tick);
  cost.on_path = path_cost(insn_per_tick);
  g_in_loop = true;  // the link allocates nothing either
  cost.link = link_cost(insn_per_tick);
  g_in_loop = false;
#endif

  std::uint64_t checksum = 0xcbf29ce484222325ull;
  for (long r = 0; r < rows; ++r) {
    std::printf("trace %ld", r * kTraceEvery);
    for (Scalar v : g_trace[r]) print_bits(v);
    std::printf("\n");
    checksum = fnv1a(checksum, g_trace[r].data(), sizeof(Scalar) * kTraceColumns);
  }
  std::printf("switch_tick %ld\n", switch_tick);
  for (std::size_t i = 0; i < scenario.arm_targets.size(); ++i) {
    std::printf("target %u", static_cast<unsigned>(i));
    print_bits(closest[i]);
    std::printf("\n");
  }
  std::printf("checksum %08lx%08lx\n", static_cast<unsigned long>(checksum >> 32),
              static_cast<unsigned long>(checksum & 0xffffffffu));
#if defined(__arm__)
  std::printf("insn_per_tick");
  print_bits(insn_per_tick);
  std::printf("\n");
  const std::pair<const char*, double> costs[] = {{"closed_loop", cost.closed_loop},
                                                  {"closed_loop_worst", cost.closed_loop_worst},
                                                  {"closed_loop_first_2s", cost.float_first_2s},
                                                  {"plant", cost.plant},
                                                  {"encoders", cost.encoders},
                                                  {"closed_loop_on_path", cost.on_path},
                                                  {"link_frame", cost.link},
                                                  {"double_closed_loop_first_2s", cost.double_closed_loop}};
  for (const auto& [name, value] : costs) {
    std::printf("insn %s", name);
    print_bits(value);
    std::printf("\n");
  }
  const auto ram = address(&__bss_end__) - address(&__data_start__);
  std::printf("worst_window_end_tick %ld\n", worst_window_end);
  std::printf("stack_bytes_startup %lu\nstack_bytes_loop %lu\nram_bytes %lu\nrobot_bytes %lu\nheap_calls_in_loop %u\n",
              static_cast<unsigned long>(stack_startup), static_cast<unsigned long>(stack_loop),
              static_cast<unsigned long>(ram), static_cast<unsigned long>(sizeof(Robot)), g_heap_calls_in_loop);
#endif
  return g_robot->last().faults == 0 ? 0 : 1;
}
