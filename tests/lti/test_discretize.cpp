// SPDX-License-Identifier: BSD-3-Clause
#include "mobarm/lti/discretize.hpp"

#include <Eigen/LU>
#include <array>
#include <catch2/catch.hpp>
#include <complex>
#include <limits>
#include <numbers>
#include <random>

#include "support/tolerances.hpp"

using Catch::Matchers::Contains;
using mobarm::ErrorCode;
using mobarm::lti::c2d;
using mobarm::lti::Discretization;
using mobarm::lti::StateSpace;
using mobarm::test::kClosedFormRel;
using mobarm::test::kFewRoundings;
using mobarm::test::kMatrixTol;
using mobarm::test::message_of;

namespace {

StateSpace<2, 1, 1> wheel() {
  StateSpace<2, 1, 1> s;
  s.a << 0.0, 1.0, -12.91, -8.699;
  s.b << 0.0, 1.0;
  s.c << 41.83, 0.0;
  return s;
}

/// A random stable system: A = R - (||R|| + margin) I has every eigenvalue left of -margin.
template <int N>
StateSpace<N, 1, 1> random_stable(std::mt19937& rng) {
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  StateSpace<N, 1, 1> s;
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) s.a(i, j) = uniform(rng);
    s.b(i, 0) = uniform(rng);
    s.c(0, i) = uniform(rng);
  }
  s.d(0, 0) = uniform(rng);
  s.a -= (s.a.norm() + 0.2) * StateSpace<N, 1, 1>::StateMatrix::Identity();
  return s;
}

/// Classical RK4 over one sample with the input held, in `substeps` substeps: the reference.
template <int N>
Eigen::Matrix<double, N, 1> rk4_hold(const StateSpace<N, 1, 1>& s, Eigen::Matrix<double, N, 1> x, double u, double dt,
                                     int substeps) {
  const double h = dt / substeps;
  const Eigen::Matrix<double, 1, 1> uu(u);
  for (int i = 0; i < substeps; ++i) {
    const auto k1 = s.derivative(x, uu);
    const auto k2 = s.derivative(x + 0.5 * h * k1, uu);
    const auto k3 = s.derivative(x + 0.5 * h * k2, uu);
    const auto k4 = s.derivative(x + h * k3, uu);
    x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  return x;
}

template <int N>
std::complex<double> frequency_response(const mobarm::lti::DiscreteStateSpace<N, 1, 1>& d, std::complex<double> z) {
  using C = std::complex<double>;
  const Eigen::Matrix<C, N, N> resolvent = (z * Eigen::Matrix<C, N, N>::Identity() - d.a.template cast<C>()).inverse();
  return (d.c.template cast<C>() * resolvent * d.b.template cast<C>())(0, 0) + d.d(0, 0);
}

}  // namespace

TEST_CASE("ZOH of the wheel plant at 0.1 ms equals docs/model.md section 4", "[lti][c2d][zoh]") {
  auto d = c2d(wheel(), 1e-4, Discretization::kZeroOrderHold);
  REQUIRE(d);
  CHECK(std::abs(d->a(0, 0) - 0.999999935468714) <= kMatrixTol);
  CHECK(std::abs(d->a(0, 1) - 9.995651545862682e-05) <= kMatrixTol);
  CHECK(std::abs(d->a(1, 0) - -0.001290438614570872) <= kMatrixTol);
  CHECK(std::abs(d->a(1, 1) - 0.9991304137407394) <= kMatrixTol);
  CHECK(std::abs(d->b(0, 0) - 4.99855042814137e-09) <= kMatrixTol);
  CHECK(std::abs(d->b(1, 0) - 9.99565154586268e-05) <= kMatrixTol);
  CHECK(d->c == wheel().c);
  CHECK(d->dt == 1e-4);
}

TEMPLATE_TEST_CASE_SIG("ZOH of random stable systems matches a fine-step integration", "[lti][c2d][zoh]", ((int N), N),
                       1, 2, 3, 4, 5, 6) {
  std::mt19937 rng(20261212u + N);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  constexpr double kDt = 0.05;
  // RK4 at dt/2000: local error ~ (|A| h)^5, far below the 1e-11 asserted here.
  constexpr double kTol = 1e-11;
  for (int trial = 0; trial < 3; ++trial) {
    const auto sys = random_stable<N>(rng);
    auto d = c2d(sys, kDt, Discretization::kZeroOrderHold);
    REQUIRE(d);
    Eigen::Matrix<double, N, 1> x_zoh = Eigen::Matrix<double, N, 1>::Zero();
    Eigen::Matrix<double, N, 1> x_ref = x_zoh;
    for (int k = 0; k < 40; ++k) {
      const double u = uniform(rng);
      x_zoh = d->a * x_zoh + d->b * u;
      x_ref = rk4_hold<N>(sys, x_ref, u, kDt, 2000);
    }
    CHECK((x_zoh - x_ref).norm() <= kTol * std::max(1.0, x_ref.norm()));
  }
}

TEST_CASE("ZOH handles a pure integrator (A singular)", "[lti][c2d][zoh]") {
  StateSpace<1, 1, 1> integrator;
  integrator.b << 1.0;
  integrator.c << 1.0;
  auto d = c2d(integrator, 0.01, Discretization::kZeroOrderHold);
  REQUIRE(d);
  CHECK(d->a(0, 0) == 1.0);
  CHECK(d->b(0, 0) == Approx(0.01).epsilon(kFewRoundings));
}

TEST_CASE("Tustin of a first-order lag equals its bilinear closed form", "[lti][c2d][tustin]") {
  // G(s) = k / (tau s + 1) with s = (2/T)(z - 1)/(z + 1):
  //   (2 tau + T) y[k] + (T - 2 tau) y[k-1] = k T (u[k] + u[k-1])
  const double k = 2.5, tau = 0.2, T = 0.01;
  StateSpace<1, 1, 1> s;
  s.a << -1.0 / tau;
  s.b << 1.0;
  s.c << k / tau;
  auto d = c2d(s, T, Discretization::kTustin);
  REQUIRE(d);
  std::mt19937 rng(7u);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  double x = 0.0, y_prev = 0.0, u_prev = 0.0;
  double worst = 0.0;
  for (int i = 0; i < 500; ++i) {
    const double u = uniform(rng);
    const double y = d->c(0, 0) * x + d->d(0, 0) * u;
    x = d->a(0, 0) * x + d->b(0, 0) * u;
    const double y_closed = (k * T * (u + u_prev) - (T - 2.0 * tau) * y_prev) / (2.0 * tau + T);
    worst = std::max(worst, std::abs(y - y_closed));
    y_prev = y_closed;
    u_prev = u;
  }
  CHECK(worst < 1e-13);
}

TEST_CASE("Tustin with prewarp matches the continuous response at the prewarp frequency", "[lti][c2d][tustin]") {
  StateSpace<2, 1, 1> s = wheel();
  const double dt = 0.05, w = 20.0;
  auto warped = c2d(s, dt, Discretization::kTustin, w);
  auto plain = c2d(s, dt, Discretization::kTustin);
  REQUIRE(warped);
  REQUIRE(plain);
  const std::complex<double> jw(0.0, w);
  const std::complex<double> g = 41.83 / (jw * jw + 8.699 * jw + 12.91);
  const std::complex<double> z = std::exp(jw * dt);
  CHECK(std::abs(frequency_response<2>(warped.value(), z) - g) < kClosedFormRel * std::abs(g));
  CHECK(std::abs(frequency_response<2>(plain.value(), z) - g) > 1e-3 * std::abs(g));
}

TEST_CASE("c2d rejects bad dt and matrices, naming them", "[lti][c2d][errors]") {
  const auto s = wheel();
  for (double dt : {0.0, -1e-4}) {
    auto r = c2d(s, dt, Discretization::kZeroOrderHold);
    REQUIRE_FALSE(r);
    CHECK(r.error().code == ErrorCode::kNotPositive);
    CHECK_THAT(message_of(r.error()), Contains("dt =") && Contains("must be > 0"));
  }
  auto nan_dt = c2d(s, std::numeric_limits<double>::quiet_NaN(), Discretization::kTustin);
  REQUIRE_FALSE(nan_dt);
  CHECK_THAT(message_of(nan_dt.error()), Contains("dt = nan"));

  auto bad = s;
  bad.c(0, 1) = std::numeric_limits<double>::infinity();
  auto r = c2d(bad, 1e-4, Discretization::kZeroOrderHold);
  REQUIRE_FALSE(r);
  CHECK_THAT(message_of(r.error()), Contains("C = inf"));

  auto nyquist = c2d(s, 1e-2, Discretization::kTustin, std::numbers::pi / 1e-2);
  REQUIRE_FALSE(nyquist);
  CHECK_THAT(message_of(nyquist.error()), Contains("prewarp_frequency"));

  // A pole at s = 2/dt makes I - A dt/2 singular.
  StateSpace<1, 1, 1> pole;
  pole.a << 2.0 / 0.1;
  pole.b << 1.0;
  pole.c << 1.0;
  auto singular = c2d(pole, 0.1, Discretization::kTustin);
  REQUIRE_FALSE(singular);
  CHECK_THAT(message_of(singular.error()), Contains("I - A*dt/2 is singular"));

  // expm overflow is reported, not returned as inf.
  StateSpace<1, 1, 1> huge;
  huge.a << 1e6;
  huge.b << 1.0;
  huge.c << 1.0;
  auto overflow = c2d(huge, 1.0, Discretization::kZeroOrderHold);
  REQUIRE_FALSE(overflow);
  CHECK_THAT(message_of(overflow.error()), Contains("Ad = ") && Contains("must be finite"));
}
