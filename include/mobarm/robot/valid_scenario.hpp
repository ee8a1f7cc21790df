// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// A scenario that passed Scenario::validate(), as a type: what the engines' create() and
// configure() take, so that a run's scenario is validated once however many layers it passes
// through (run_each's check, the batch that builds it, the loop that steps it).  The overloads
// that take a plain Scenario check it into one of these first.
#include "mobarm/core/error.hpp"
#include "mobarm/robot/scenario.hpp"

namespace mobarm::robot {

/// A validated scenario (see the file's header).  A view of the caller's scenario, which must
/// outlive it unchanged: a board keeps its scenario in static storage, and a copy of its
/// waypoint and path tables would not fit a start-up stack.
class ValidScenario {
 public:
  /// `s` once it passes Scenario::validate(); its first error otherwise.
  [[nodiscard]] static Expected<ValidScenario> check(const Scenario& s) noexcept {
    if (auto e = s.validate()) return *e;
    return ValidScenario(s);
  }
  /// The scenario.
  [[nodiscard]] const Scenario& get() const noexcept { return *scenario_; }
  /// The scenario's fields.
  [[nodiscard]] const Scenario* operator->() const noexcept { return scenario_; }

 private:
  explicit ValidScenario(const Scenario& s) noexcept : scenario_(&s) {}
  const Scenario* scenario_;
};

}  // namespace mobarm::robot
