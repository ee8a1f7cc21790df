// SPDX-License-Identifier: BSD-3-Clause
#include "mobarm/robot/servo_plant.hpp"

#include <catch2/catch.hpp>
#include <cmath>

#include "support/tolerances.hpp"

using Catch::Matchers::Contains;
using mobarm::robot::ServoPlant;
using mobarm::robot::ServoPlantPade;
using mobarm::robot::ServoPlantParameters;
using mobarm::test::close_relative;
using mobarm::test::message_of;

namespace {
constexpr double kDt = 1e-4;
/// y/K = 1 - e^{-(t - lambda)/tau} for t >= lambda, else 0.
double exact_step_over_gain(double t) {
  const ServoPlantParameters p;
  return t < p.delay_s ? 0.0 : 1.0 - std::exp(-(t - p.delay_s) / p.time_constant_s);
}

template <int N>
double pade_step_error() {
  const ServoPlantParameters p;
  auto pade = ServoPlantPade<double, N>::create(p, kDt);
  REQUIRE(pade);
  double worst = 0.0;
  for (int k = 0; k <= 2000; ++k) {
    const double y = pade->angle() / p.gain;
    worst = std::max(worst, std::abs(y - exact_step_over_gain(k * kDt)));
    pade->step(1.0);
  }
  return worst;
}
}  // namespace

TEST_CASE("servo: first non-zero output sample is k = 129", "[robot][servo]") {
  auto servo = ServoPlant<double>::create({}, kDt);
  REQUIRE(servo);
  CHECK(servo->delay().samples() == 128);
  int first = -1;
  for (int k = 0; k < 200 && first < 0; ++k)
    if (servo->step(1.0) != 0.0) first = k;
  CHECK(first == 129);
}

TEMPLATE_TEST_CASE("servo step values of docs/model.md section 6", "[robot][servo]", double, float) {
  const ServoPlantParameters p;
  auto servo = ServoPlant<TestType>::create(p, kDt);
  REQUIRE(servo);
  // Quoted y/K at 10, 12.8, 20, 39.9, 40.7 and 100 ms.
  const std::pair<int, double> quoted[] = {{100, 0.0},
                                           {128, 0.0},
                                           {200, 0.233317609677},
                                           {399, 0.632120558829},
                                           {407, 0.642821740396},
                                           {1000, 0.959953426998}};
  // double: the sampled response is exact; float: a stable first-order recursion in float.
  const double tol = std::is_same_v<TestType, double> ? 1e-12 : 2e-5;
  int k = 0;
  for (const auto& [at, value] : quoted) {
    TestType y = 0;
    for (; k <= at; ++k) y = servo->step(TestType(1));  // y is the output at sample `at`
    const double ratio = static_cast<double>(y) / p.gain;
    if (value == 0.0) {
      CHECK(ratio == 0.0);
    } else {
      CHECK(close_relative(ratio, value, std::max(tol, 1e-12)));
      CHECK(close_relative(ratio, exact_step_over_gain(at * kDt), std::max(tol, 1e-12)));
    }
  }
}

TEST_CASE("Padé(n) servo step error against the exact delay matches docs/model.md Q8 and decreases",
          "[robot][servo][pade]") {
  const double errors[] = {pade_step_error<1>(), pade_step_error<2>(), pade_step_error<3>(), pade_step_error<4>(),
                           pade_step_error<5>()};
  const double quoted[] = {7.46e-2, 3.85e-2, 2.60e-2, 1.96e-2, 1.57e-2};
  for (int n = 0; n < 5; ++n) {
    INFO("order " << n + 1 << ": " << errors[n]);
    // Two significant digits.
    CHECK(std::abs(errors[n] - quoted[n]) <= 0.5 * std::pow(10.0, std::floor(std::log10(quoted[n])) - 1));
    if (n > 0) CHECK(errors[n] < errors[n - 1]);
  }
}

TEST_CASE("servo parameters are validated, naming the field and value", "[robot][servo][errors]") {
  ServoPlantParameters p;
  p.delay_s = 0.01285;
  auto r = ServoPlant<double>::create(p, kDt);
  REQUIRE_FALSE(r);
  CHECK_THAT(message_of(r.error()),
             Contains("servo.delay_s = 0.01285") && Contains("dt = 0.0001") && Contains("128.5"));
  p = {};
  p.time_constant_s = 0.0;
  CHECK_THAT(message_of(ServoPlant<double>::create(p, kDt).error()), Contains("servo.time_constant_s = 0"));
  p = {};
  p.gain = std::numeric_limits<double>::infinity();
  CHECK_THAT(message_of(ServoPlant<float>::create(p, kDt).error()), Contains("servo.gain = inf"));
  p = {};
  p.delay_s = 0.03;  // 300 samples > capacity 256
  CHECK_THAT(message_of(ServoPlant<double>::create(p, kDt).error()), Contains("capacity 256"));
  p = {};
  p.delay_s = 0.0;
  CHECK_THAT(message_of(ServoPlantPade<double, 2>::create(p, kDt).error()), Contains("servo.delay_s = 0"));
}
