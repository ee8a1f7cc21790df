// SPDX-License-Identifier: BSD-3-Clause
#include "mobarm/robot/encoder.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <numbers>

#include "mobarm/robot/mobile_manipulator.hpp"
#include "support/tolerances.hpp"

using Catch::Matchers::Contains;
using Catch::Matchers::StartsWith;
using mobarm::robot::Encoder;
using mobarm::robot::EncoderChannels;
using mobarm::robot::EncoderParameters;
using mobarm::robot::SpeedEstimator;
using mobarm::test::message_of;

namespace {
constexpr double kDt = 1e-4;
constexpr double kTwoPi = 2.0 * std::numbers::pi;

std::int64_t exact_index(double angle, int edges) {
  return static_cast<std::int64_t>(std::floor(angle * edges / kTwoPi));
}
}  // namespace

TEMPLATE_TEST_CASE("the count stays within one edge of floor(angle E / 2 pi) over 10 s at constant speed",
                   "[robot][encoder]", float, double) {
  for (auto channels : {EncoderChannels::kSingle, EncoderChannels::kQuadrature}) {
    for (double speed : {0.3, 7.0, 19.5, 2000.0}) {  // the last: several edges per tick
      EncoderParameters p;
      p.channels = channels;
      auto encoder = Encoder<TestType>::create(p, kDt).value();
      const int edges = p.edges_per_revolution();
      std::int64_t worst = 0;
      for (int k = 1; k <= 100000; ++k) {
        const double angle = speed * k * kDt;
        const auto count = encoder.update(static_cast<TestType>(angle), TestType(6));
        worst = std::max(worst, std::abs(count - exact_index(angle, edges)));
      }
      INFO("speed " << speed << " quadrature " << (channels == EncoderChannels::kQuadrature));
      CHECK(worst <= 1);
      if constexpr (std::is_same_v<TestType, double>) CHECK(worst == 0);
    }
  }
}

TEMPLATE_TEST_CASE("counts per sample moves in steps of exactly 2 pi / (E Ts) and averages to the speed",
                   "[robot][encoder]", float, double) {
  EncoderParameters p;  // 20 slots, both edges, Ts = 10 ms
  auto encoder = Encoder<TestType>::create(p, kDt).value();
  const double step = kTwoPi / (p.edges_per_revolution() * p.sample_period_s);
  CHECK(std::abs(double(encoder.resolution()) - step) <= 1e-6 * step);
  const double speed = 13.7;
  double sum = 0.0;
  int samples = 0;
  for (int k = 1; k <= 100000; ++k) {
    encoder.update(static_cast<TestType>(speed * k * kDt), TestType(1));
    if (k % encoder.sample_ticks() == 0) {
      const double ratio = double(encoder.speed()) / double(encoder.resolution());
      CHECK(ratio == std::round(ratio));
      sum += double(encoder.speed());
      ++samples;
    }
  }
  // The counted edges over the run differ from the exact angle by less than one edge.
  CHECK(std::abs(sum / samples - speed) <= step / samples + 1e-4);
}

TEST_CASE("edge timing at low speed matches the true speed to the timer resolution", "[robot][encoder]") {
  EncoderParameters p;
  p.estimator = SpeedEstimator::kEdgeTiming;
  p.timeout_s = 1.0;
  for (double resolution : {1e-6, 4e-6, 1e-3}) {
    p.timer_resolution_s = resolution;
    auto encoder = Encoder<double>::create(p, kDt).value();
    const double speed = 0.5;  // an edge every 0.314 s
    const double edge_angle = kTwoPi / p.edges_per_revolution();
    const double period = edge_angle / speed;
    // Two stamps floored to the timer: the interval is off by less than one timer tick.
    const double bound = edge_angle / (period - resolution) - speed;
    double worst = 0.0;
    int checked = 0;
    for (int k = 1; k <= 100000; ++k) {
      encoder.update(speed * k * kDt, 1.0);
      if (k % encoder.sample_ticks() == 0 && k * kDt > 2 * period) {
        // Until the next edge the estimate can only be held or bounded by one edge over the time since.
        const double since_edge = std::fmod(speed * k * kDt, edge_angle) / speed;
        if (since_edge > period - 0.02) continue;
        worst = std::max(worst, std::abs(encoder.speed() - speed));
        ++checked;
      }
    }
    INFO("resolution " << resolution);
    CHECK(checked > 500);
    CHECK(worst <= bound * (1 + 1e-9));
  }
}

TEST_CASE("edge timing reads a stopped wheel as slowing down, then zero after the timeout", "[robot][encoder]") {
  EncoderParameters p;
  p.estimator = SpeedEstimator::kEdgeTiming;
  p.timeout_s = 0.2;
  auto encoder = Encoder<double>::create(p, kDt).value();
  double angle = 0.0;
  int k = 0;
  for (; k < 10000; ++k) encoder.update(angle += 10.0 * kDt, 1.0);  // 1 s at 10 rad/s
  CHECK(encoder.speed() == Approx(10.0).epsilon(0.01));
  double previous = encoder.speed();
  bool decreasing = true;
  for (int j = 0; j < 2000; ++j) {  // stopped for 0.2 s
    encoder.update(angle, 0.0);
    decreasing = decreasing && encoder.speed() <= previous;
    previous = encoder.speed();
  }
  CHECK(decreasing);
  CHECK(previous < 1.0);
  for (int j = 0; j < 200; ++j) encoder.update(angle, 0.0);
  CHECK(encoder.speed() == 0.0);
}

TEST_CASE("a single channel takes the direction from the voltage; quadrature sees it", "[robot][encoder]") {
  EncoderParameters single, quadrature;
  quadrature.channels = EncoderChannels::kQuadrature;
  auto a = Encoder<double>::create(single, kDt).value();
  auto b = Encoder<double>::create(quadrature, kDt).value();
  double angle = 0.0;
  for (int k = 0; k < 10000; ++k) {  // forward 1 s at 5 rad/s under +6 V, then coasting forward under -6 V
    angle += 5.0 * kDt;
    a.update(angle, k < 5000 ? 6.0 : -6.0);
    b.update(angle, k < 5000 ? 6.0 : -6.0);
  }
  const auto half = exact_index(2.5, 40);
  CHECK(b.count() == exact_index(5.0, 40));
  CHECK(a.count() == half - (exact_index(5.0, 40) - half));  // the second half counted backwards
  // Zero voltage keeps the last direction.
  a.update(angle + 1.0, 0.0);
  CHECK(a.count() < half - (exact_index(5.0, 40) - half));
  // Backwards in quadrature.
  b.update(angle - 3.0, 6.0);
  CHECK(b.count() == exact_index(angle - 3.0, 40));
}

TEST_CASE("bad encoder parameters name the key", "[robot][encoder][errors]") {
  // An encoder made from its own parameters names the keys of its table; one made from the
  // sensors names the scenario keys, annotated messages included.
  {
    mobarm::robot::SensorParameters sensors;
    sensors.encoder.slots = 0;
    auto e = Encoder<double>::create(sensors, kDt);
    REQUIRE_FALSE(e);
    CHECK_THAT(message_of(e.error()), StartsWith("sensors.encoder.slots = 0"));
    sensors.encoder.slots = 20;
    sensors.encoder.edges_per_slot = 4;
    e = Encoder<double>::create(sensors, kDt);
    REQUIRE_FALSE(e);
    CHECK_THAT(message_of(e.error()), StartsWith("sensors.encoder.edges_per_slot (one channel"));
    sensors.encoder.edges_per_slot = 2;
    sensors.encoder.sample_period_s = 1.5e-4;
    e = Encoder<double>::create(sensors, kDt);
    REQUIRE_FALSE(e);
    CHECK_THAT(message_of(e.error()), StartsWith("sensors.encoder.sample_period_s"));
    sensors.encoder.sample_period_s = 0.01;
    sensors.encoder.timeout_s = 1e-9;
    e = Encoder<double>::create(sensors, kDt);
    REQUIRE_FALSE(e);
    CHECK_THAT(message_of(e.error()), StartsWith("sensors.encoder.timeout_s (at least the timer resolution)"));
  }
  const auto error_for = [](auto change) {
    EncoderParameters p;
    change(p);
    auto e = Encoder<double>::create(p, kDt);
    REQUIRE_FALSE(e);
    return message_of(e.error());
  };
  CHECK_THAT(error_for([](auto& p) { p.slots = 0; }), Contains("encoder.slots = 0"));
  CHECK_THAT(error_for([](auto& p) { p.edges_per_slot = 4; }), Contains("encoder.edges_per_slot"));
  CHECK_THAT(error_for([](auto& p) {
               p.edges_per_slot = 3;
               p.channels = EncoderChannels::kQuadrature;
             }),
             Contains("quadrature: 1, 2 or 4"));
  CHECK_THAT(error_for([](auto& p) { p.sample_period_s = 1.5e-4; }), Contains("encoder.sample_period_s"));
  CHECK_THAT(error_for([](auto& p) { p.sample_period_s = 1e-6; }), Contains("encoder.sample_period_s"));
  CHECK_THAT(error_for([](auto& p) { p.timer_resolution_s = std::nan(""); }), Contains("encoder.timer_resolution_s"));
  CHECK_THAT(error_for([](auto& p) { p.timeout_s = -1; }), Contains("encoder.timeout_s"));
  CHECK_THAT(error_for([](auto& p) { p.timeout_s = 1e300; }), Contains("encoder.timeout_s"));
  CHECK_THAT(error_for([](auto& p) { p.timeout_s = 1e-9; }), Contains("at least the timer resolution"));
  EncoderParameters four;
  four.channels = EncoderChannels::kQuadrature;
  four.edges_per_slot = 4;
  CHECK(Encoder<double>::create(four, kDt));
}

TEST_CASE("the closed loop records the encoders and runs on their feedback", "[robot][encoder]") {
  using mobarm::robot::MobileManipulator;
  auto exact = mobarm::robot::paper_scenario();
  exact.robot.sensors.encoder.channels = EncoderChannels::kQuadrature;
  MobileManipulator<double> reference(exact);
  const int edges = exact.robot.sensors.encoder.edges_per_revolution();
  std::int64_t worst = 0;
  reference.run(exact.duration_s, [&](const auto& r) {
    for (int side = 0; side < 2; ++side)
      worst = std::max(worst, std::abs(r.encoder_count[side] - exact_index(r.wheel_angle[side], edges)));
  });
  CHECK(worst == 0);

  for (auto estimator : {SpeedEstimator::kCountsPerSample, SpeedEstimator::kEdgeTiming}) {
    auto s = mobarm::robot::paper_scenario();
    s.robot.sensors.wheel_feedback = mobarm::robot::WheelFeedback::kEncoder;
    s.robot.sensors.encoder.estimator = estimator;
    MobileManipulator<double> robot(s);
    double switch_s = -1.0, worst_speed_error = 0.0;
    robot.run(s.duration_s, [&](const auto& r) {
      if (switch_s < 0 && r.mode == mobarm::control::Mode::kArm) switch_s = r.time;
      worst_speed_error = std::max(worst_speed_error, std::abs(r.wheel_speed_estimate[0] - r.wheel_speed[0]));
    });
    INFO("estimator " << int(estimator));
    CHECK(robot.last().mode == mobarm::control::Mode::kDone);
    // Quantised feedback delays the standstill (docs/model.md s14 has the numbers); it still arrives.
    CHECK(switch_s > 90.0);
    CHECK(switch_s < s.duration_s);
    CHECK(worst_speed_error > 0.1);  // the loop really ran on the quantised estimate
  }
}

TEST_CASE("absurd angles neither overflow the count nor hang", "[robot][encoder][errors]") {
  for (auto channels : {EncoderChannels::kSingle, EncoderChannels::kQuadrature}) {
    EncoderParameters p;
    p.channels = channels;
    auto encoder = Encoder<double>::create(p, kDt).value();
    for (auto estimator : {SpeedEstimator::kCountsPerSample, SpeedEstimator::kEdgeTiming}) {
      p.estimator = estimator;
      encoder = Encoder<double>::create(p, kDt).value();
      for (int k = 0; k < 2000; ++k) encoder.update(k % 2 ? 1e300 : -1e300, k % 3 ? 1.0 : -1.0);
      CHECK(std::isfinite(encoder.speed()));
    }
    encoder.update(std::nan(""), 1.0);
    CHECK(std::abs(encoder.count()) <= std::numeric_limits<std::int64_t>::max() / 2);
  }
}

TEMPLATE_TEST_CASE("quiet ticks handed over at once leave the encoder as update() on each would", "[robot][encoder]",
                   float, double) {
  // What a batch does (batched_encoders.hpp): a tick inside the edge interval and before the
  // sample is only noted (its angle, its voltage's sign); the next tick that counts or samples
  // hands them over with pass_quiet() first.  The wheel accelerates, reverses and dithers about an
  // edge, under each channel and estimator; count and speed must equal those of an encoder updated
  // every tick, on every tick.
  using Scalar = TestType;
  for (auto channels : {EncoderChannels::kSingle, EncoderChannels::kQuadrature}) {
    for (auto estimator : {SpeedEstimator::kCountsPerSample, SpeedEstimator::kEdgeTiming}) {
      EncoderParameters p;
      p.channels = channels;
      p.estimator = estimator;
      Encoder<Scalar> every(p, kDt), batched(p, kDt);
      std::int64_t pending = 0, quiet = 0;
      Scalar last_angle = 0;
      int direction = 0;
      auto window = batched.quiet_window();
      for (int k = 1; k <= 40000; ++k) {
        const double t = k * kDt;
        const double angle = 3.0 * std::sin(0.7 * t) * t + (t > 3.0 ? 1e-3 * std::sin(900.0 * t) : 0.0);
        // The voltage's sign is not always the motion's: a single channel miscounts as it would.
        const Scalar a = Scalar(angle), u = Scalar(std::cos(0.7 * t) - 0.2);
        const Scalar voltage = k % 53 == 0 ? Scalar(0) : u;  // now and then no sign at all
        every.update(a, voltage);
        const bool inside = Encoder<Scalar>::within_edge(a, window.edges_per_radian, window.lower, window.upper);
        if (inside && window.quiet_ticks - pending >= 1) {
          ++pending, ++quiet;
          last_angle = a;
          if (voltage > 0) direction = 1;
          if (voltage < 0) direction = -1;
        } else {
          batched.pass_quiet(pending, last_angle, direction);
          batched.update(a, voltage);
          pending = 0, direction = 0;
          window = batched.quiet_window();
        }
        REQUIRE(batched.count() == every.count());
        REQUIRE(batched.speed() == every.speed());
      }
      CHECK(quiet > 30000);  // most ticks are quiet: the lanes' fast path is the common one
    }
  }
}
