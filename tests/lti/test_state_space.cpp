// SPDX-License-Identifier: BSD-3-Clause
#include "mobarm/lti/state_space.hpp"

#include <Eigen/LU>
#include <array>
#include <catch2/catch.hpp>
#include <cmath>
#include <complex>
#include <limits>

#include "support/tolerances.hpp"

using Catch::Matchers::Contains;
using mobarm::ErrorCode;
using mobarm::lti::StateSpace;
using mobarm::lti::tf2ss;
using mobarm::test::kDozensOfRoundings;
using mobarm::test::kFewRoundings;
using mobarm::test::message_of;

TEST_CASE("tf2ss gives the controllable canonical form of docs/model.md section 4", "[lti][tf2ss]") {
  const std::array<double, 1> num{41.83};
  const std::array<double, 3> den{1.0, 8.699, 12.91};
  auto sys = tf2ss<2>(num, den);
  REQUIRE(sys);
  CHECK(sys->a(0, 0) == 0.0);
  CHECK(sys->a(0, 1) == 1.0);
  CHECK(sys->a(1, 0) == -12.91);
  CHECK(sys->a(1, 1) == -8.699);
  CHECK(sys->b(0, 0) == 0.0);
  CHECK(sys->b(1, 0) == 1.0);
  CHECK(sys->c(0, 0) == 41.83);
  CHECK(sys->c(0, 1) == 0.0);
  CHECK(sys->d(0, 0) == 0.0);
  CHECK(sys->dc_gain()(0, 0) == Approx(41.83 / 12.91).epsilon(kFewRoundings));
}

TEST_CASE("tf2ss normalises the denominator and handles a proper numerator", "[lti][tf2ss]") {
  // (4s + 6) / (2s + 8) = (2s + 3) / (s + 4): D = 2, C = 3 - 4 * 2 = -5.
  const std::array<double, 2> num{4.0, 6.0};
  const std::array<double, 2> den{2.0, 8.0};
  auto sys = tf2ss<1>(num, den);
  REQUIRE(sys);
  CHECK(sys->a(0, 0) == -4.0);
  CHECK(sys->c(0, 0) == -5.0);
  CHECK(sys->d(0, 0) == 2.0);
  CHECK(sys->dc_gain()(0, 0) == Approx(6.0 / 8.0));
}

TEST_CASE("tf2ss accepts extra leading zeros in the numerator", "[lti][tf2ss]") {
  const std::array<double, 4> num{0.0, 0.0, 0.0, 5.0};
  const std::array<double, 3> den{1.0, 3.0, 2.0};
  auto sys = tf2ss<2>(std::span<const double>(num), std::span<const double>(den));
  REQUIRE(sys);
  CHECK(sys->c(0, 0) == 5.0);
}

TEST_CASE("tf2ss rejects bad transfer functions, naming the argument and value", "[lti][tf2ss][errors]") {
  const std::array<double, 3> den{1.0, 3.0, 2.0};
  SECTION("leading denominator coefficient zero") {
    const std::array<double, 3> bad{0.0, 3.0, 2.0};
    const std::array<double, 1> num{1.0};
    auto r = tf2ss<2>(num, bad);
    REQUIRE_FALSE(r);
    CHECK(r.error().code == ErrorCode::kLeadingCoefficientZero);
    CHECK_THAT(message_of(r.error()), Contains("den[0]") && Contains("= 0"));
  }
  SECTION("improper") {
    const std::array<double, 4> num{1.0, 0.0, 0.0, 1.0};
    auto r = tf2ss<2>(std::span<const double>(num), std::span<const double>(den));
    REQUIRE_FALSE(r);
    CHECK(r.error().code == ErrorCode::kImproper);
    CHECK_THAT(message_of(r.error()), Contains("num") && Contains("degree 3") && Contains("improper"));
  }
  SECTION("wrong denominator size") {
    const std::array<double, 1> num{1.0};
    auto r = tf2ss<3>(std::span<const double>(num), std::span<const double>(den));
    REQUIRE_FALSE(r);
    CHECK(r.error().code == ErrorCode::kWrongSize);
    CHECK_THAT(message_of(r.error()), Contains("den has size 3, expected 4"));
  }
  SECTION("non-finite coefficients") {
    const std::array<double, 1> num{std::numeric_limits<double>::quiet_NaN()};
    auto r = tf2ss<2>(num, den);
    REQUIRE_FALSE(r);
    CHECK(r.error().code == ErrorCode::kNonFinite);
    CHECK_THAT(message_of(r.error()), Contains("num") && Contains("nan"));
    const std::array<double, 3> inf_den{1.0, std::numeric_limits<double>::infinity(), 2.0};
    const std::array<double, 1> one{1.0};
    auto r2 = tf2ss<2>(one, inf_den);
    REQUIRE_FALSE(r2);
    CHECK_THAT(message_of(r2.error()), Contains("den") && Contains("inf"));
  }
  SECTION("finite coefficients whose normalisation overflows") {
    // 1 / 5e-324 is inf: the companion row would be inf and NaN, so the input is refused.
    const std::array<double, 2> tiny{5e-324, 1.0};
    const std::array<double, 1> one{1.0};
    auto r = tf2ss<1>(one, tiny);
    REQUIRE_FALSE(r);
    CHECK(r.error().code == ErrorCode::kOverflow);
    CHECK_THAT(message_of(r.error()), Contains("den[0] = 4.94") && Contains("not representable"));
  }
  SECTION("empty numerator") {
    auto r = tf2ss<2>(std::span<const double>(), std::span<const double>(den));
    REQUIRE_FALSE(r);
    CHECK_THAT(message_of(r.error()), Contains("num has size 0"));
  }
}

TEST_CASE("make_state_space rejects non-finite matrices, naming the matrix", "[lti][errors]") {
  using Sys = StateSpace<2, 1, 1>;
  Sys::StateMatrix a = Sys::StateMatrix::Identity();
  a(1, 0) = std::numeric_limits<double>::infinity();
  auto r = mobarm::lti::make_state_space<2, 1, 1>(a, Sys::InputMatrix::Ones(), Sys::OutputMatrix::Ones(),
                                                  Sys::FeedthroughMatrix::Zero());
  REQUIRE_FALSE(r);
  CHECK_THAT(message_of(r.error()), Contains("A = inf"));
  auto ok = mobarm::lti::make_state_space<2, 1, 1>(Sys::StateMatrix::Identity(), Sys::InputMatrix::Ones(),
                                                   Sys::OutputMatrix::Ones(), Sys::FeedthroughMatrix::Zero());
  CHECK(ok);
}

TEST_CASE("series multiplies the transfer functions", "[lti][series]") {
  const std::array<double, 1> n1{2.0};
  const std::array<double, 2> d1{1.0, 3.0};
  const std::array<double, 2> n2{1.0, 1.0};
  const std::array<double, 3> d2{1.0, 2.0, 5.0};
  auto g1 = tf2ss<1>(n1, d1);
  auto g2 = tf2ss<2>(n2, d2);
  REQUIRE(g1);
  REQUIRE(g2);
  const auto s = mobarm::lti::series(g1.value(), g2.value());
  // Compare G(jw) = G2(jw) G1(jw) at a few frequencies.
  for (double w : {0.0, 0.3, 1.0, 7.0}) {
    const std::complex<double> jw(0.0, w);
    const auto g1w = 2.0 / (jw + 3.0);
    const auto g2w = (jw + 1.0) / (jw * jw + 2.0 * jw + 5.0);
    const Eigen::Matrix3cd resolvent = (jw * Eigen::Matrix3cd::Identity() - s.a.cast<std::complex<double>>()).inverse();
    const std::complex<double> gw =
        (s.c.cast<std::complex<double>>() * resolvent * s.b.cast<std::complex<double>>())(0, 0) + s.d(0, 0);
    CHECK(std::abs(gw - g1w * g2w) < kDozensOfRoundings);
  }
}
