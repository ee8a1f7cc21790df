// SPDX-License-Identifier: BSD-3-Clause
// Once per run: each run's scenario is validated once and its controller built once, on both of
// run_each's engines and through every create() path.  Its own executable, every translation unit
// of it compiled with MOBARM_COUNT_CONSTRUCTIONS=1 (core/counters.hpp), so that the counted and
// the uncounted definitions of the same inline functions never meet in one program.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "mobarm/core/counters.hpp"
#include "mobarm/host/batch.hpp"
#include "mobarm/robot/batched/batched_manipulator.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"

static_assert(MOBARM_COUNT_CONSTRUCTIONS == 1, "this executable is built with the counters");

namespace {

using mobarm::Error;
using mobarm::host::Engine;
using mobarm::robot::Scenario;
namespace counters = mobarm::counters;

struct Counts {
  long long validations = 0;
  long long builds = 0;
};

template <class F>
Counts counted(F&& f) {
  counters::scenario_validations = 0;
  counters::controller_builds = 0;
  f();
  return {counters::scenario_validations.load(), counters::controller_builds.load()};
}

// `n` short runs of the paper scenario, each with its own gain and start so that no two are equal.
std::vector<Scenario> short_runs(std::size_t n) {
  std::vector<Scenario> out;
  for (std::size_t i = 0; i < n; ++i) {
    Scenario s = mobarm::robot::paper_scenario();
    s.duration_s = 0.02;
    s.robot.base.v_max = 0.2 + 0.01 * double(i);
    s.initial_heading_rad = 0.05 * double(i);
    out.push_back(s);
  }
  return out;
}

// run_each's errors and the ticks it handed to the sink.
struct Outcome {
  std::vector<std::optional<Error>> errors;
  std::vector<long long> ticks;
};

Outcome run(const std::vector<Scenario>& scenarios, Engine engine) {
  Outcome o;
  o.ticks.assign(scenarios.size(), 0);
  o.errors = mobarm::host::run_each(
      scenarios, engine, 2, [&](std::size_t run, const auto&) { ++o.ticks[run]; }, [](unsigned) { return false; });
  return o;
}

}  // namespace

TEST_CASE("run_each validates each run's scenario once and builds its controller once, on both engines") {
  // 21 runs: a full batch of 16 and one of 5 (eleven lanes of padding, which must not be built).
  const auto scenarios = short_runs(21);
  for (const Engine engine : {Engine::kExact, Engine::kBatched}) {
    CAPTURE(static_cast<int>(engine));
    Outcome o;
    const Counts c = counted([&] { o = run(scenarios, engine); });
    CHECK(c.validations == 21);
    CHECK(c.builds == 21);
    for (std::size_t i = 0; i < scenarios.size(); ++i) {
      CHECK_FALSE(o.errors[i].has_value());
      CHECK(o.ticks[i] == std::llround(scenarios[i].duration_s / scenarios[i].robot.plant.dt));
    }
  }
}

TEST_CASE("a refused run costs its own validation and build only, and the others run") {
  auto scenarios = short_runs(10);
  scenarios[3].duration_s = -1.0;                        // refused by validation: never built
  scenarios[6].arm_targets.push_back({1.0, 0.0, 0.05});  // refused by its IK: built once, refused
  for (const Engine engine : {Engine::kExact, Engine::kBatched}) {
    CAPTURE(static_cast<int>(engine));
    Outcome o;
    const Counts c = counted([&] { o = run(scenarios, engine); });
    CHECK(c.validations == 10);
    CHECK(c.builds == 9);
    REQUIRE(o.errors[3].has_value());
    CHECK(std::string(o.errors[3]->parameter) == "duration_s");
    REQUIRE(o.errors[6].has_value());
    CHECK(o.errors[6]->is_unreachable());
    CHECK(o.ticks[3] == 0);
    CHECK(o.ticks[6] == 0);
    for (std::size_t i : {0u, 1u, 2u, 4u, 5u, 7u, 8u, 9u}) {
      CHECK_FALSE(o.errors[i].has_value());
      CHECK(o.ticks[i] == 200);
    }
  }
}

TEST_CASE("create() and configure() validate a scenario once, and take a validated one without validating") {
  const Scenario s = short_runs(1)[0];
  using Robot = mobarm::robot::MobileManipulator<double>;
  using Controller = mobarm::robot::RobotController<double>;
  using mobarm::robot::ValidScenario;
  Counts c = counted([&] { REQUIRE(Robot::create(s)); });
  CHECK((c.validations == 1 && c.builds == 1));
  c = counted([&] {
    std::optional<Robot> slot;
    REQUIRE_FALSE(Robot::create_in(slot, s));
  });
  CHECK((c.validations == 1 && c.builds == 1));
  c = counted([&] { REQUIRE(Controller::create(s)); });
  CHECK((c.validations == 1 && c.builds == 1));

  const auto valid = ValidScenario::check(s);
  REQUIRE(valid);
  c = counted([&] {
    REQUIRE(Robot::create(valid.value()));
    REQUIRE(Controller::create(valid.value()));
  });
  CHECK((c.validations == 0 && c.builds == 2));

  // A batch of 4 robots from 3 validated scenarios: three builds, the padding copied.
  using Batch = mobarm::robot::BatchedManipulator<double, 4>;
  auto batch = std::make_unique<Batch>();
  const std::vector<ValidScenario> three{valid.value(), valid.value(), valid.value()};
  c = counted([&] { REQUIRE_FALSE(batch->configure(three)); });
  CHECK((c.validations == 0 && c.builds == 3));
  // From plain scenarios: each validated once, each built once.
  const std::array<Scenario, 4> four{s, s, s, s};
  c = counted([&] { REQUIRE_FALSE(batch->configure(four)); });
  CHECK((c.validations == 4 && c.builds == 4));
}
