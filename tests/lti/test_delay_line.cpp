// SPDX-License-Identifier: BSD-3-Clause
#include "mobarm/lti/delay_line.hpp"

#include <catch2/catch.hpp>
#include <deque>
#include <random>

#include "support/tolerances.hpp"

using Catch::Matchers::Contains;
using mobarm::ErrorCode;
using mobarm::lti::delay_samples;
using mobarm::lti::DelayLine;
using mobarm::test::message_of;

TEST_CASE("delay_samples rounds exact ratios and refuses the others", "[lti][delay]") {
  CHECK(delay_samples(0.0128, 1e-4).value() == 128);
  CHECK(delay_samples(0.0127, 1e-4).value() == 127);  // 126.99999999999999 as a raw ratio
  CHECK(delay_samples(0.0, 1e-4).value() == 0);
  auto r = delay_samples(0.01285, 1e-4);
  REQUIRE_FALSE(r);
  CHECK(r.error().code == ErrorCode::kNotIntegerSamples);
  CHECK_THAT(message_of(r.error()), Contains("delay_s = 0.01285") && Contains("dt = 0.0001") && Contains("128.5"));
  CHECK_THAT(message_of(delay_samples(-0.001, 1e-4).error()), Contains("delay_s = -0.001"));
  CHECK_THAT(message_of(delay_samples(0.01, 0.0).error()), Contains("dt = 0"));
  CHECK_THAT(message_of(delay_samples(std::numeric_limits<double>::infinity(), 1e-4).error()),
             Contains("delay_s = inf"));
  // Regression (fuzz_scenario): a ratio beyond any buffer is refused, not converted with overflow.
  auto huge = delay_samples(8.2e62, 1e-4);
  REQUIRE_FALSE(huge);
  CHECK(huge.error().code == ErrorCode::kExceedsCapacity);
  // Regression: at dt = 1e8 s the 12.8 ms delay rounded to 0 samples and vanished without a word.
  auto vanished = delay_samples(0.0128, 1e8);
  REQUIRE_FALSE(vanished);
  CHECK(vanished.error().code == ErrorCode::kNotIntegerSamples);
  CHECK(delay_samples(5e-324, 1e-4).error().code == ErrorCode::kNotIntegerSamples);
}

TEMPLATE_TEST_CASE("DelayLine delays by exactly N samples on a ring buffer", "[lti][delay]", float, double) {
  static_assert(noexcept(std::declval<DelayLine<TestType, 16>&>().step(TestType(0))));
  std::mt19937 rng(11u);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  for (std::size_t n : {0u, 1u, 2u, 7u, 15u, 16u}) {
    auto line = DelayLine<TestType, 16>::create(n);
    REQUIRE(line);
    std::deque<TestType> reference(n, TestType(0));
    for (int k = 0; k < 100; ++k) {
      const auto u = static_cast<TestType>(uniform(rng));
      reference.push_back(u);
      const TestType expected = reference.front();
      reference.pop_front();
      REQUIRE(line->front() == (n == 0 ? TestType(0) : expected));
      REQUIRE(line->step(u) == expected);
    }
  }
}

TEST_CASE("DelayLine: an impulse comes out at sample N, and capacity is enforced", "[lti][delay]") {
  auto line = DelayLine<double, 256>::create(0.0128, 1e-4);
  REQUIRE(line);
  CHECK(line->samples() == 128);
  int first = -1;
  for (int k = 0; k < 300; ++k)
    if (line->step(k == 0 ? 1.0 : 0.0) != 0.0 && first < 0) first = k;
  CHECK(first == 128);

  auto too_long = DelayLine<double, 100>::create(0.0128, 1e-4);
  REQUIRE_FALSE(too_long);
  CHECK(too_long.error().code == ErrorCode::kExceedsCapacity);
  CHECK_THAT(message_of(too_long.error()), Contains("128 samples") && Contains("capacity 100"));
  CHECK_THROWS_AS((DelayLine<double, 256>(0.01285, 1e-4)), mobarm::ParameterError);
}
