// SPDX-License-Identifier: BSD-3-Clause
#include "mobarm/lti/discrete_plant.hpp"

#include <catch2/catch.hpp>
#include <random>

#include "support/tolerances.hpp"

using mobarm::lti::DiscretePlant;
using mobarm::lti::StateSpace;

namespace {
StateSpace<2, 1, 1> lightly_damped() {
  StateSpace<2, 1, 1> s;
  s.a << 0.0, 1.0, -4.0, -0.4;
  s.b << 0.0, 1.0;
  s.c << 3.0, 0.5;
  s.d << 0.25;
  return s;
}
}  // namespace

TEMPLATE_TEST_CASE("DiscretePlant step is noexcept and returns y_k before advancing", "[lti][plant]", float, double) {
  using Plant = DiscretePlant<TestType, 2, 1, 1>;
  static_assert(noexcept(std::declval<Plant&>().step(TestType(1))));
  static_assert(noexcept(std::declval<Plant&>().step(std::declval<const typename Plant::Input&>())));
  auto plant = Plant::create(lightly_damped(), 0.01);
  REQUIRE(plant);
  // y[0] = C x[0] + D u[0] = D u[0] from rest.
  CHECK(plant->step(TestType(2)) == Approx(0.5));
  const typename Plant::State after_one = plant->state();
  CHECK(after_one.isApprox(plant->b() * TestType(2)));
  plant->reset();
  CHECK(plant->state().isZero());
  plant->set_state(after_one);
  CHECK(plant->state() == after_one);
}

TEST_CASE("DiscretePlant<float> tracks DiscretePlant<double> within float rounding", "[lti][plant]") {
  auto pd = DiscretePlant<double, 2, 1, 1>::create(lightly_damped(), 0.01);
  auto pf = DiscretePlant<float, 2, 1, 1>::create(lightly_damped(), 0.01);
  REQUIRE(pd);
  REQUIRE(pf);
  std::mt19937 rng(3u);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  double worst = 0.0, peak = 0.0;
  for (int k = 0; k < 5000; ++k) {
    const double u = uniform(rng);
    const double yd = pd->step(u);
    const double yf = pf->step(static_cast<float>(u));
    worst = std::max(worst, std::abs(yd - yf));
    peak = std::max(peak, std::abs(yd));
  }
  // Float rounding of a stable recursion: error ~ eps_f * peak * (1 / (1 - |pole|)) ~ 1e-7 * 50.
  CHECK(worst < 1e-4 * peak);
}

TEST_CASE("DiscretePlant::create reports a bad dt as a value", "[lti][plant][errors]") {
  auto r = DiscretePlant<float, 2, 1, 1>::create(lightly_damped(), -1.0);
  REQUIRE_FALSE(r);
  CHECK(r.error().code == mobarm::ErrorCode::kNotPositive);
  CHECK(std::string(r.error().parameter) == "dt");
  CHECK_THROWS_AS((DiscretePlant<double, 2, 1, 1>(lightly_damped(), 0.0)), mobarm::ParameterError);
}
