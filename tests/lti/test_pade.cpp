// SPDX-License-Identifier: BSD-3-Clause
#include "mobarm/lti/pade.hpp"

#include <catch2/catch.hpp>
#include <cmath>

#include "support/tolerances.hpp"

using Catch::Matchers::Contains;
using mobarm::lti::pade;
using mobarm::test::close_relative;
using mobarm::test::kClosedFormRel;
using mobarm::test::kRoundTripAbs;
using mobarm::test::message_of;

TEST_CASE("Padé coefficients equal docs/model.md section 11 for n = 1..3", "[lti][pade]") {
  const double lambda = 0.0128;
  auto p1 = pade(lambda, 1).value();
  CHECK(p1.num[0] == -1.0);
  CHECK(close_relative(p1.num[1], 156.25, 1e-15));
  CHECK(p1.den[0] == 1.0);
  CHECK(close_relative(p1.den[1], 156.25, 1e-15));
  auto p2 = pade(lambda, 2).value();
  const double den2[] = {1.0, 468.75, 73242.1875};
  const double num2[] = {1.0, -468.75, 73242.1875};
  for (int i = 0; i < 3; ++i) {
    CHECK(close_relative(p2.den[i], den2[i], 1e-14));
    CHECK(close_relative(p2.num[i], num2[i], 1e-14));
  }
  auto p3 = pade(lambda, 3).value();
  const double den3[] = {1.0, 937.5, 366210.9375, 5.7220458984e7};
  for (int i = 0; i < 4; ++i) {
    CHECK(close_relative(p3.den[i], den3[i], 1e-10));
    CHECK(close_relative(p3.num[i], (i % 2 == 0 ? -1.0 : 1.0) * den3[i], 1e-10));
  }
}

TEST_CASE("Padé coefficients for n = 1..10 follow the factorial formula", "[lti][pade]") {
  // c_k = (2n-k)! n! / ((2n)! k! (n-k)!), with lgamma as an independent evaluation.
  const double lambda = 0.37;
  for (int n = 1; n <= 10; ++n) {
    auto p = pade(lambda, n).value();
    const auto c = [n](int k) {
      return std::exp(std::lgamma(2 * n - k + 1) + std::lgamma(n + 1) - std::lgamma(2 * n + 1) - std::lgamma(k + 1) -
                      std::lgamma(n - k + 1));
    };
    const double lead = c(n) * std::pow(lambda, n);
    for (int k = 0; k <= n; ++k) {
      const double den_k = c(k) * std::pow(lambda, k) / lead;
      CHECK(close_relative(p.den[n - k], den_k, 1e-12));
      CHECK(close_relative(p.num[n - k], std::pow(-1.0, k) * den_k, 1e-12));
    }
  }
}

TEST_CASE("Padé state space has unit DC gain and the Padé frequency response", "[lti][pade]") {
  auto sys = mobarm::lti::pade_state_space<4>(0.0128).value();
  CHECK(sys.dc_gain()(0, 0) == Approx(1.0).epsilon(kClosedFormRel));
  auto p = pade(0.0128, 4).value();
  for (double w : {10.0, 100.0, 400.0}) {
    const std::complex<double> s(0.0, w);
    std::complex<double> num = 0.0, den = 0.0;
    for (int i = 0; i <= 4; ++i) {
      num = num * s + p.num[i];
      den = den * s + p.den[i];
    }
    const Eigen::Matrix4cd resolvent =
        (s * Eigen::Matrix4cd::Identity() - sys.a.cast<std::complex<double>>()).inverse();
    const auto g =
        (sys.c.cast<std::complex<double>>() * resolvent * sys.b.cast<std::complex<double>>())(0, 0) + sys.d(0, 0);
    CHECK(std::abs(g - num / den) < kRoundTripAbs);
    CHECK(std::abs(std::abs(g) - 1.0) < kRoundTripAbs);  // all-pass
  }
}

TEST_CASE("pade rejects a bad order or delay", "[lti][pade][errors]") {
  CHECK_THAT(message_of(pade(0.0128, 0).error()), Contains("order = 0") && Contains("[1, 10]"));
  CHECK_THAT(message_of(pade(0.0128, 11).error()), Contains("order = 11"));
  CHECK_THAT(message_of(pade(-0.5, 2).error()), Contains("delay_s = -0.5"));
  CHECK_THAT(message_of(mobarm::lti::pade_state_space<3>(0.0).error()), Contains("delay_s = 0"));
  // Positive and finite, but delay^n overflows or underflows: inf / NaN coefficients are refused.
  CHECK_THAT(message_of(pade(1e308, 3).error()), Contains("delay_s = 1e+308") && Contains("not representable"));
  CHECK_THAT(message_of(pade(1e-308, 3).error()), Contains("delay_s = 1e-308"));
  CHECK_THAT(message_of(mobarm::lti::pade_state_space<3>(1e-308).error()), Contains("delay_s = 1e-308"));
  CHECK(pade(1e30, 3));  // large but representable
}
