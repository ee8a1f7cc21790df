// SPDX-License-Identifier: BSD-3-Clause
// The scenario's fields as their structs declare them (core/fields.hpp): composed keys, the
// single-field checks generated for every field, the cross-field rules named by the composed key.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <limits>
#include <set>
#include <string>
#include <string_view>

#include "mobarm/robot/scenario_schema.hpp"

using namespace mobarm;
using robot::kScenarioFields;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

std::string name_of(const Error& e) {
  return *e.scope ? std::string(e.scope) + "." + e.parameter : std::string(e.parameter);
}

/// A value the field's declaration refuses: NaN (or -inf where NaN means none or +inf is allowed),
/// an index past the choices, a count past its range.
FieldValue refused_value(const robot::ScenarioField& f, const robot::Scenario& s) {
  FieldValue v = f.get(s);
  v.none = false;
  switch (f.type) {
    case FieldType::kChoice: v.choice = f.choices.size(); break;
    case FieldType::kInteger: v.numbers[0] = f.max + 1; break;  // an int cannot hold half a count
    case FieldType::kOptionalReal:
    case FieldType::kGain: v.numbers[0] = -kInf; break;
    case FieldType::kTriple: v.numbers[1] = kNaN; break;
    default: v.numbers[0] = f.infinity_allowed ? -kInf : kNaN; break;
  }
  return v;
}

}  // namespace

TEST_CASE("nesting composes the dotted keys, each NUL-terminated and unique", "[robot][schema]") {
  std::set<std::string_view> keys;
  for (const auto& f : kScenarioFields) {
    CHECK(f.key.data()[f.key.size()] == '\0');
    CHECK(std::strlen(f.key.data()) == f.key.size());
    CHECK(keys.insert(f.key).second);
  }
  // A field of a struct two levels down, one of a flattened struct, one of the scenario itself.
  CHECK(robot::find_field("sensors.encoder.slots") != nullptr);
  CHECK(robot::find_field("wheel.b0") != nullptr);
  CHECK(robot::find_field("dt") != nullptr);
  CHECK(robot::find_field("duration_s") != nullptr);
  CHECK(robot::find_field("plant.dt") == nullptr);
  CHECK(robot::find_field("robot.base.v_max") == nullptr);
  // A struct on its own keeps its table's name; a flattened one has none.
  CHECK(std::string_view(declared_fields<robot::EncoderParameters>[0].key) == "encoder.slots");
  CHECK(std::string_view(declared_fields<robot::RobotPlantParameters>[0].key) == "dt");
  STATIC_REQUIRE(std::string_view(declared_key<robot::EncoderParameters>("timeout_s")) == "encoder.timeout_s");
  STATIC_REQUIRE(std::string_view(declared_key<control::BaseControllerParameters>("v_max")) == "base.v_max");
}

TEST_CASE("every field reads and writes the member it declares", "[robot][schema]") {
  // Writing each field of a default scenario into a copy of the paper preset gives back the
  // default scenario's value, and leaves every other field as it was.
  const robot::Scenario a;
  const robot::Scenario paper = robot::paper_scenario();
  for (const auto& f : kScenarioFields) {
    robot::Scenario s = paper;
    f.set(s, f.get(a));
    for (const auto& g : kScenarioFields) {
      const FieldValue got = g.get(s), expected = g.get(&g == &f ? a : paper);
      INFO(f.key << " -> " << g.key);
      CHECK(got.none == expected.none);
      CHECK(got.flag == expected.flag);
      CHECK(got.choice == expected.choice);
      for (int i = 0; i < 3; ++i)
        CHECK(
            (got.numbers[i] == expected.numbers[i] || (std::isnan(got.numbers[i]) && std::isnan(expected.numbers[i]))));
    }
  }
}

TEST_CASE("validate() checks every declared field and names it by its key", "[robot][schema][errors]") {
  // The checks are generated from the declarations: a value out of any field's range is refused by
  // Scenario::validate() under that field's key, and by the validate() of the struct that holds it.
  for (const auto& f : kScenarioFields) {
    if (f.type == FieldType::kBool) continue;  // every value of a flag is valid
    INFO(f.key);
    robot::Scenario s = robot::paper_scenario();
    const FieldValue bad = refused_value(f, s);
    REQUIRE(f.check(bad));
    f.set(s, bad);
    const auto e = s.validate();
    REQUIRE(e);
    CHECK(name_of(*e) == std::string(f.key));
  }
}

TEST_CASE("cross-field rules are named by the composed key, or scoped by their struct", "[robot][schema][errors]") {
  robot::Scenario s = robot::paper_scenario();
  s.robot.base.law = control::BaseControlLaw::kPolarPose;
  s.robot.base.polar_k_beta = 0.5;
  auto e = s.validate();
  REQUIRE(e);
  CHECK(std::string(e->parameter) == "base.polar_k_beta");  // a field: its key, no scope
  CHECK(*e->scope == '\0');
  CHECK(s.robot.base.validate()->parameter == std::string_view("base.polar_k_beta"));

  s = robot::paper_scenario();
  s.robot.arm.home[1] = 4.0;
  e = s.validate();
  REQUIRE(e);
  CHECK(name_of(*e) == "arm.home[theta2]");  // not a field: scoped by its struct
  CHECK_THAT(describe(*e), Catch::Matchers::StartsWith("arm.home[theta2] = 4: must lie in"));

  s = robot::paper_scenario();
  s.robot.sensors.encoder.channels = robot::EncoderChannels::kQuadrature;
  s.robot.sensors.encoder.edges_per_slot = 3;
  e = s.validate();
  REQUIRE(e);
  CHECK(name_of(*e) == "sensors.encoder.edges_per_slot (quadrature: 1, 2 or 4)");
  CHECK(name_of(*s.robot.sensors.encoder.validate()) == "encoder.edges_per_slot (quadrature: 1, 2 or 4)");

  s = robot::paper_scenario();
  s.robot.plant.servo.gain = 0.0;
  e = s.validate();
  REQUIRE(e);
  CHECK(std::string(e->parameter) == "servo.gain");
  CHECK(e->code == ErrorCode::kNotPositive);
}

TEST_CASE("single-field checks come before any cross-field rule", "[robot][schema][errors]") {
  // A cross-field rule may assume its struct's fields are in range: the four-bar check would
  // otherwise see a NaN length.
  robot::Scenario s = robot::paper_scenario();
  s.robot.arm.l4 = 1.0;             // the four-bar can never close
  s.robot.supervisor.dwell_s = -1;  // a single field, declared later
  const auto e = s.validate();
  REQUIRE(e);
  CHECK(std::string(e->parameter) == "supervisor.dwell_s");
  s.robot.supervisor.dwell_s = 1;
  CHECK(s.validate()->code == ErrorCode::kFourBarNeverCloses);
}
