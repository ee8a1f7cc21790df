// SPDX-License-Identifier: BSD-3-Clause
#include "mobarm/robot/wheel_plant.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <random>
#include <vector>

#include "support/tolerances.hpp"

using Catch::Matchers::Contains;
using mobarm::robot::WheelPair;
using mobarm::robot::WheelPlant;
using mobarm::robot::WheelPlantParameters;
using mobarm::test::close_relative;
using mobarm::test::message_of;

namespace {
/// docs/model.md section 4: y(t) = K_s [1 - (p2 e^{-p1 t} - p1 e^{-p2 t}) / (p2 - p1)].
double analytic_step(double t) {
  const WheelPlantParameters p;
  const double p1 = 1.0 / p.slow_time_constant(), p2 = 1.0 / p.fast_time_constant();
  return p.static_gain() * (1.0 - (p2 * std::exp(-p1 * t) - p1 * std::exp(-p2 * t)) / (p2 - p1));
}
}  // namespace

TEST_CASE("wheel plant parameters: gain, frequency, damping and poles of docs/model.md section 11", "[robot][wheel]") {
  const WheelPlantParameters p;
  CHECK(close_relative(p.static_gain(), 3.240123934934, 1e-12));
  CHECK(close_relative(p.natural_frequency(), 3.593048844644, 1e-12));
  CHECK(close_relative(p.damping_ratio(), 1.210531831896, 1e-12));
  CHECK(close_relative(1.0 / p.slow_time_constant(), 1.898347158988, 1e-12));
  CHECK(close_relative(1.0 / p.fast_time_constant(), 6.800652841012, 1e-12));
}

TEST_CASE("wheel plant unit-step response equals the analytic one", "[robot][wheel]") {
  auto wheel = WheelPlant<double>::create({}, 1e-4);
  REQUIRE(wheel);
  const std::pair<int, double> samples[] = {
      {5000, 1.542216807362}, {10000, 2.568125069082}, {20000, 3.139240059657}, {50000, 3.239784697820}};
  int k = 0;
  for (const auto& [at, quoted] : samples) {
    for (; k < at; ++k) wheel->step(1.0);
    const double y = wheel->speed();
    CHECK(close_relative(y, analytic_step(at * 1e-4), 1e-9));
    CHECK(close_relative(y, quoted, 1e-9));
  }
}

TEST_CASE("wheel plant parameters are validated, naming the field", "[robot][wheel][errors]") {
  WheelPlantParameters p;
  p.a0 = -12.91;
  auto r = WheelPlant<float>::create(p, 1e-4);
  REQUIRE_FALSE(r);
  CHECK_THAT(message_of(r.error()), Contains("wheel.a0 = -12.91") && Contains("> 0"));
  p = {};
  p.b0 = std::nan("");
  CHECK_THAT(message_of(WheelPlant<double>::create(p, 1e-4).error()), Contains("wheel.b0 = nan"));
  CHECK_THAT(message_of(WheelPlant<double>::create({}, 0.0).error()), Contains("dt = 0"));
}

TEST_CASE("a wheel dead time shifts the step response by whole ticks, angle increments included", "[robot][wheel]") {
  WheelPlantParameters p;
  p.delay_s = 0.0035;  // 35 ticks
  auto delayed = WheelPlant<double>::create(p, 1e-4).value();
  auto plain = WheelPlant<double>::create({}, 1e-4).value();
  CHECK(delayed.delay().samples() == 35);
  std::vector<double> speed_plain, increment_plain;
  for (int k = 0; k < 3000; ++k) {
    const auto s = plain.step(1.0);
    speed_plain.push_back(s.speed);
    increment_plain.push_back(s.angle_increment);
  }
  for (int k = 0; k < 3000; ++k) {
    const auto s = delayed.step(1.0);
    const double want_speed = k < 35 ? 0.0 : speed_plain[k - 35];
    const double want_increment = k < 35 ? 0.0 : increment_plain[k - 35];
    REQUIRE(s.speed == want_speed);
    REQUIRE(s.angle_increment == want_increment);
  }
  delayed.reset();
  CHECK(delayed.step(1.0).angle_increment == 0.0);
}

TEST_CASE("bad wheel dead times name wheel.delay_s", "[robot][wheel][errors]") {
  for (double bad : {-1e-4, 1.5e-4, 0.06, std::nan(""), 1e300}) {
    WheelPlantParameters p;
    p.delay_s = bad;
    auto r = WheelPlant<double>::create(p, 1e-4);
    INFO(bad);
    REQUIRE_FALSE(r);
    CHECK_THAT(message_of(r.error()), Contains("wheel.delay_s"));
  }
}

TEST_CASE("WheelPair is two WheelPlants bit for bit: ZOH and Tustin, with and without a dead time, across a reset",
          "[robot][wheel]") {
  std::mt19937 rng(7u);
  std::uniform_real_distribution<double> volts(-12.0, 12.0);
  for (const auto method : {mobarm::lti::Discretization::kZeroOrderHold, mobarm::lti::Discretization::kTustin}) {
    for (const double delay_s : {0.0, 0.0035}) {
      WheelPlantParameters p;
      p.delay_s = delay_s;
      const auto model = WheelPlant<double>::create(p, 1e-4, method).value();
      WheelPlant<double> right = model, left = model;
      WheelPair<double> pair(model);
      for (int k = 0; k < 4000; ++k) {
        if (k == 2500) {  // mid-run reset: states and the dead time's contents back to zero
          right.reset(), left.reset(), pair.reset();
        }
        // Held stretches and single-tick jumps, tiny values near the flush threshold included.
        const double u_right = k % 97 == 0 ? 1e-160 : volts(rng), u_left = k % 50 < 25 ? 3.0 : volts(rng);
        const auto r = right.step(u_right), l = left.step(u_left);
        const auto turned = pair.step(u_right, u_left);
        REQUIRE(turned[0] == r.angle_increment);
        REQUIRE(turned[1] == l.angle_increment);
        const auto speeds = pair.speeds();
        REQUIRE(speeds[0] == right.speed());
        REQUIRE(speeds[1] == left.speed());
      }
      CHECK(pair.model().delay().samples() == model.delay().samples());
    }
  }
}
