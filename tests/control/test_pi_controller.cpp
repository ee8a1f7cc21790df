// SPDX-License-Identifier: BSD-3-Clause
#include "mobarm/control/pi_controller.hpp"

#include <algorithm>
#include <catch2/catch.hpp>
#include <vector>

#include "mobarm/robot/parameters.hpp"
#include "mobarm/robot/servo_plant.hpp"
#include "mobarm/robot/wheel_plant.hpp"
#include "support/step_metrics.hpp"
#include "support/tolerances.hpp"

using Catch::Matchers::Contains;
using mobarm::control::PiController;
using mobarm::control::PiParameters;
using mobarm::test::close_relative;
using mobarm::test::message_of;
using mobarm::test::same_two_digits;
using mobarm::test::step_metrics;

namespace {
constexpr double kDt = 1e-4;

struct WheelRun {
  std::vector<double> speed;
  double peak_voltage = 0.0;
  double peak_integral = 0.0;
};

/// Wheel-speed loop: PI on the measured speed, optional clamp, ZOH plant.
WheelRun wheel_loop(const std::vector<std::pair<double, double>>& schedule, double u_max) {
  const mobarm::robot::RobotParameters params;
  const auto gains = params.wheel_pi_gains().value();
  PiController<double> pi({gains, kDt, -u_max, u_max});
  mobarm::robot::WheelPlant<double> wheel;
  WheelRun run;
  for (const auto& [duration, reference] : schedule)
    for (long k = 0; k < std::lround(duration / kDt); ++k) {
      const double y = wheel.speed();
      run.speed.push_back(y);
      const double u = pi.step(reference - y);
      run.peak_voltage = std::max(run.peak_voltage, std::abs(u));
      run.peak_integral = std::max(run.peak_integral, std::abs(pi.integral()));
      wheel.step(u);
    }
  return run;
}
}  // namespace

TEST_CASE("tuning rules give the docs/model.md section 11 gains", "[control][pi][tuning]") {
  const mobarm::robot::RobotParameters params;
  const auto wheel = params.wheel_pi_gains().value();
  CHECK(close_relative(wheel.kc, 0.552819496, 1e-9));
  CHECK(close_relative(wheel.ti_s, 0.526774039, 1e-9));
  const auto servo = params.servo_pi_gains().value();
  CHECK(close_relative(servo.kc, 1058.59375, 1e-12));
  CHECK(close_relative(servo.ti_s, 0.0271, 1e-12));
  // The SIMC half-rule alternative of Q4: tau = T1 + Tsigma/2, theta = Tsigma/2, tau_c = theta.
  const mobarm::robot::WheelPlantParameters w;
  const double t1 = w.slow_time_constant(), ts = w.fast_time_constant();
  const auto half = mobarm::control::simc_first_order_dead_time(w.static_gain(), t1 + ts / 2, ts / 2, ts / 2).value();
  CHECK(close_relative(half.kc, 1.259954, 1e-6));
  CHECK(close_relative(half.ti_s, 0.588179, 1e-6));
}

TEST_CASE("wheel loop: a 10 rad/s step gives 4.33 % overshoot, 1.240 s settling, 6.04 V peak", "[control][pi][wheel]") {
  const auto run = wheel_loop({{6.0, 10.0}}, std::numeric_limits<double>::infinity());
  const auto m = step_metrics(run.speed, kDt, 10.0);
  INFO("overshoot " << m.overshoot << " settling " << m.settling_time << " peak " << run.peak_voltage);
  CHECK(same_two_digits(m.overshoot * 100, 4.33));
  CHECK(same_two_digits(m.settling_time, 1.240));
  CHECK(same_two_digits(run.peak_voltage, 6.04));
}

TEST_CASE("servo loop: unit step with the 128-sample delay gives 4.20 % overshoot, 78.2 ms settling",
          "[control][pi][servo]") {
  const mobarm::robot::RobotParameters params;
  PiController<double> pi({params.servo_pi_gains().value(), kDt});
  auto servo = mobarm::robot::ServoPlant<double>::create({}, kDt).value();
  std::vector<double> y;
  double at_100ms = 0.0;
  for (int k = 0; k < 3000; ++k) {
    const double angle = servo.angle();
    if (k == 1000) at_100ms = angle;
    y.push_back(angle);
    servo.step(pi.step(1.0 - angle));
  }
  const auto m = step_metrics(y, kDt, 1.0);
  INFO("overshoot " << m.overshoot << " settling " << m.settling_time << " y(100 ms) " << at_100ms);
  CHECK(same_two_digits(m.overshoot * 100, 4.20));
  CHECK(same_two_digits(m.settling_time * 1e3, 78.2));
  CHECK(std::abs(at_100ms - 1.000225) < 5e-6);
}

TEST_CASE("conditional integration: a long saturation does not wind the integrator up", "[control][pi][antiwindup]") {
  // 0 -> 25 rad/s asks Kc * 25 = 13.8 V at first, so the 8.4 V clamp holds for about a second;
  // the steady 7.7 V is inside the limit.  With conditional integration the overshoot stays
  // within the unclamped design's 4.33 %; a plain clamp (integrating throughout) overshoots far
  // more, which the second half shows, so the check can fail.
  const auto clamped = wheel_loop({{8.0, 25.0}}, 8.4);
  const auto m = step_metrics(clamped.speed, kDt, 25.0);
  INFO("overshoot with conditional integration " << m.overshoot);
  CHECK(clamped.peak_voltage <= 8.4);
  CHECK(clamped.peak_integral <= 8.4 + 1e-9);
  CHECK(m.overshoot <= 0.0433);

  const mobarm::robot::RobotParameters params;
  const auto gains = params.wheel_pi_gains().value();
  mobarm::robot::WheelPlant<double> wheel;
  double integral = 0.0;
  std::vector<double> naive;
  for (int k = 0; k < 80000; ++k) {
    const double y = wheel.speed();
    naive.push_back(y);
    const double e = 25.0 - y;
    wheel.step(std::clamp(gains.kc * e + integral, -8.4, 8.4));
    integral += gains.kc * kDt / gains.ti_s * e;
  }
  const auto wound = step_metrics(naive, kDt, 25.0);
  INFO("overshoot with a plain clamp " << wound.overshoot);
  CHECK(wound.overshoot > 2 * 0.0433);
}

TEST_CASE("PI validates its parameters and is noexcept", "[control][pi][errors]") {
  static_assert(noexcept(std::declval<PiController<float>&>().step(1.0f)));
  CHECK_THAT(message_of(PiController<double>::create({{-1.0, 1.0}, kDt}).error()), Contains("kc = -1"));
  CHECK_THAT(message_of(PiController<double>::create({{1.0, 0.0}, kDt}).error()), Contains("ti_s = 0"));
  CHECK_THAT(message_of(PiController<double>::create({{1.0, 1.0}, 0.0}).error()), Contains("dt = 0"));
  CHECK_THAT(message_of(PiController<double>::create({{1.0, 1.0}, kDt, 2.0, 1.0}).error()), Contains("output_limits"));
  CHECK_THAT(message_of(mobarm::control::modulus_optimum(0.0, 1.0, 0.1).error()), Contains("gain = 0"));
  CHECK_THAT(message_of(mobarm::control::modulus_optimum(1.0, 1e308, 1e-308).error()),
             Contains("kc (modulus optimum) = inf") && Contains("not representable"));
  CHECK_THAT(message_of(mobarm::control::simc_first_order_dead_time(1e-308, 1e308, 0.0, 1e-308).error()),
             Contains("kc (SIMC) = inf"));
  CHECK_THAT(message_of(mobarm::control::simc_first_order_dead_time(1.0, 1.0, -0.1, 0.1).error()),
             Contains("dead_time_s = -0.1"));
}
