// SPDX-License-Identifier: BSD-3-Clause
// Counts every heap allocation in this process by replacing the global allocation functions, then
// proves that the step path allocates nothing.
// The replacements below are a matched pair (operator new -> malloc, operator delete -> free); GCC
// cannot see that through inlining at -O1 and would warn.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

#include <atomic>
#include <catch2/catch.hpp>
#include <cstdlib>
#include <new>

#include <array>
#include <memory>

#include "mobarm/robot/batched/batched_manipulator.hpp"
#include "mobarm/robot/servo_plant.hpp"
#include "mobarm/robot/wheel_plant.hpp"

namespace {
std::atomic<long> g_allocations{0};
}

void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void* operator new(std::size_t size, std::align_val_t align) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  const auto a = static_cast<std::size_t>(align);
  if (void* p = std::aligned_alloc(a, (size + a - 1) / a * a)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size, std::align_val_t align) { return operator new(size, align); }
// The nothrow forms too: left to the runtime (AddressSanitizer's, say) they would allocate with its
// allocator and be freed by the free() below.
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(size == 0 ? 1 : size);
}
void* operator new[](std::size_t size, const std::nothrow_t& tag) noexcept { return operator new(size, tag); }
void* operator new(std::size_t size, std::align_val_t align, const std::nothrow_t&) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  const auto a = static_cast<std::size_t>(align);
  return std::aligned_alloc(a, (size + a - 1) / a * a);
}
void* operator new[](std::size_t size, std::align_val_t align, const std::nothrow_t& tag) noexcept {
  return operator new(size, align, tag);
}
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

/// Allocations made while running f.
template <class F>
long allocations_during(F&& f) {
  const long before = g_allocations.load();
  f();
  return g_allocations.load() - before;
}

TEST_CASE("the counter sees allocations", "[realtime][allocation]") {
  CHECK(allocations_during([] {
          int* p = new int(3);
          asm volatile("" : : "g"(p) : "memory");  // keep the compiler from eliding the pair
          delete p;
        }) == 1);
}

TEST_CASE("plant steps allocate nothing over 1e6 steps", "[realtime][allocation]") {
  auto wheel = mobarm::robot::WheelPlant<double>::create({}, 1e-4);
  auto servo = mobarm::robot::ServoPlant<float>::create({}, 1e-4);
  auto pade = mobarm::robot::ServoPlantPade<double, 5>::create({}, 1e-4);
  REQUIRE(wheel);
  REQUIRE(servo);
  REQUIRE(pade);
  double sink = 0.0;
  const long count = allocations_during([&] {
    for (int k = 0; k < 1'000'000; ++k) {
      sink += wheel->step(1.0).speed;
      sink += servo->step(1000.0f);
      sink += pade->step(1000.0);
    }
  });
  CHECK(count == 0);
  CHECK(std::isfinite(sink));
}

#include "mobarm/robot/mobile_manipulator.hpp"

TEST_CASE("the closed loop allocates nothing over the whole paper scenario", "[realtime][allocation]") {
  const auto scenario = mobarm::robot::paper_scenario();
  mobarm::robot::MobileManipulator<double> robot(scenario);
  mobarm::robot::MobileManipulator<float, mobarm::robot::ServoPlantPade<float, 3>> pade(scenario);
  const auto ticks = std::llround(scenario.duration_s / scenario.robot.plant.dt);
  double sink = 0.0;
  const long count = allocations_during([&] {
    for (long long k = 0; k < ticks; ++k) {
      sink += robot.step().pose[0];
      sink += static_cast<double>(pade.step().pose[0]);
    }
  });
  CHECK(count == 0);
  CHECK(robot.last().mode == mobarm::control::Mode::kDone);
  CHECK(std::isfinite(sink));
}

TEST_CASE("the closed loop along an arm path allocates nothing (one IK per step)", "[realtime][allocation]") {
  using mobarm::control::PathSegment;
  using mobarm::control::PathSegmentKind;
  auto scenario = mobarm::robot::paper_scenario();
  scenario.waypoints = {{0, 0}, {0.3, 0.1}};
  scenario.pushes.clear();
  scenario.duration_s = 20.0;
  // Every kind: the servo-limited line exercises the smoothed timing.
  scenario.robot.path.speed_m_s = 2.0;
  scenario.robot.path.acceleration_m_s2 = 5.0;
  scenario.arm_path = {PathSegment{PathSegmentKind::kMove, {0.100, 0.050, 0.100}},
                       PathSegment{PathSegmentKind::kLine, {0.100, -0.050, 0.100}},
                       PathSegment{PathSegmentKind::kArc, {0.110, 0.0, 0.100, 0.100, 0.050, 0.100}},
                       PathSegment{PathSegmentKind::kVia, {0.100, 0.050, 0.060, 0.005}},
                       PathSegment{PathSegmentKind::kLine, {0.080, 0.020, 0.060}},
                       PathSegment{PathSegmentKind::kArcCentre, {0.100, 0.0, 0.0, 0.0, 0.0, 1.0, 0.4}},
                       PathSegment{PathSegmentKind::kDwell, {0.2}},
                       PathSegment{PathSegmentKind::kGripWidth, {0.03}},
                       PathSegment{PathSegmentKind::kGrip, {0.5}}};
  mobarm::robot::MobileManipulator<float> robot(scenario);
  const auto ticks = std::llround(scenario.duration_s / scenario.robot.plant.dt);
  double sink = 0.0;
  const long count = allocations_during([&] {
    for (long long k = 0; k < ticks; ++k) sink += static_cast<double>(robot.step().joint_reference[0]);
  });
  CHECK(count == 0);
  CHECK(robot.last().mode == mobarm::control::Mode::kDone);
  CHECK(robot.last().joint_reference[3] == 0.5f);
  CHECK(std::isfinite(sink));
}

TEST_CASE("the closed loop on encoder feedback allocates nothing", "[realtime][allocation]") {
  auto scenario = mobarm::robot::paper_scenario();
  scenario.robot.sensors.wheel_feedback = mobarm::robot::WheelFeedback::kEncoder;
  scenario.robot.sensors.encoder.estimator = mobarm::robot::SpeedEstimator::kEdgeTiming;
  mobarm::robot::MobileManipulator<float> robot(scenario);
  const auto ticks = std::llround(scenario.duration_s / scenario.robot.plant.dt);
  double sink = 0.0;
  const long count = allocations_during([&] {
    for (long long k = 0; k < ticks; ++k) sink += static_cast<double>(robot.step().wheel_speed_estimate[0]);
  });
  CHECK(count == 0);
  CHECK(std::isfinite(sink));
}

TEST_CASE("16 closed loops in one BatchedManipulator allocate nothing per step", "[realtime][allocation]") {
  std::array<mobarm::robot::Scenario, 16> scenarios;
  scenarios.fill(mobarm::robot::paper_scenario());
  for (std::size_t i = 0; i < scenarios.size(); ++i) {
    scenarios[i].robot.base.v_max = 0.3 + 0.01 * double(i);
    scenarios[i].duration_s = 20.0;
  }
  auto batch = std::make_unique<mobarm::robot::BatchedManipulator<double, 16>>();
  REQUIRE_FALSE(batch->configure(scenarios));
  double sink = 0.0;
  const long count = allocations_during([&] {
    for (long k = 0; k < 200'000; ++k) {
      batch->step();
      sink += batch->record(15).pose[0];
    }
  });
  CHECK(count == 0);
  CHECK(std::isfinite(sink));
}
