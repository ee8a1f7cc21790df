// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// One learning-task environment: a task's episode (host/task_episode.hpp) on one closed loop.

#include <cstddef>
#include <cstdint>
#include <utility>

#include "mobarm/control/base_controller.hpp"
#include "mobarm/core/error.hpp"
#include "mobarm/host/engine.hpp"
#include "mobarm/host/task_episode.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"

namespace mobarm::host {

/// One learning-task environment on the closed loop (the file's header): reset() starts an episode, step()
/// applies one action for control_ticks ticks.
class TaskEnv {
 public:
  /// The closed loop it steps.
  using Robot = robot::MobileManipulator<double>;
  /// What step() returns.
  using Outcome = TaskOutcome;
  static constexpr std::size_t kActionSize = TaskEpisode::kActionSize;          ///< numbers in an action
  static constexpr std::size_t kMaxObservation = TaskEpisode::kMaxObservation;  ///< the largest observation

  /// Validates the options and the scenario and builds the environment; the first error otherwise. Call
  /// seed() and reset() before step().
  [[nodiscard]] static Expected<TaskEnv> create(const robot::Scenario& scenario, const TaskOptions& o) noexcept {
    if (auto e = o.validate()) return *e;
    const robot::Scenario s = o.scenario(scenario);
    auto r = Robot::create(s);
    if (!r) return r.error();
    auto base = control::BaseController<double>::create(s.robot.base, s.waypoints);
    if (!base) return base.error();
    auto episode = TaskEpisode::create(s, o, r.value().controller(), base.value());
    if (!episode) return episode.error();
    return Expected<TaskEnv>(TaskEnv(std::move(episode).value(), std::move(r).value()));
  }

  /// The task (goal, counters, observation layout).
  [[nodiscard]] const TaskEpisode& episode() const noexcept { return episode_; }
  /// The number of observation values for the task (13 reach, 12 goto, 19 paper).
  [[nodiscard]] std::size_t observation_size() const noexcept { return episode_.observation_size(); }
  /// Bounds of each observation entry (TaskEpisode::observation_bounds).
  void observation_bounds(float* low, float* high) const noexcept { episode_.observation_bounds(low, high); }
  /// Actions per episode before truncation.
  [[nodiscard]] std::int64_t max_steps() const noexcept { return episode_.max_steps(); }
  /// Simulated time one action is held [s].
  [[nodiscard]] double control_period_s() const noexcept { return episode_.control_period_s(); }
  /// Reseeds the episode generator (the same seed gives the same episodes).
  void seed(std::uint64_t seed) noexcept { episode_.seed(seed); }

  /// The robot's steady servo command for an angle (TaskEpisode's `hold`).
  [[nodiscard]] auto hold() const noexcept {
    return [this](int j, double angle) { return robot_.plant().servo_command_for(j, angle); };
  }

  /// A new episode (the robot back at the start, a new goal from the generator); writes the
  /// first observation.
  void reset(float* observation) noexcept {
    robot_.reset();
    episode_.begin(robot_.command(), hold());
    robot_.step();  // one tick holding still, so that the first observation is a measurement
    episode_.observe(robot_.last(), observation);
  }

  /// One action (kActionSize values in [-1, 1], checked by the caller) held for control_ticks.
  Outcome step(const double* action, float* observation) noexcept {
    return *step(action, observation, [] { return false; });
  }
  /// As step(action, observation), asking `stop()` every kTicksPerStopCheck ticks: once it returns
  /// true the period ends there and nothing is returned (the episode is mid-period: reset it).
  template <class Stop>
  std::optional<Outcome> step(const double* action, float* observation, Stop&& stop) noexcept {
    episode_.command(action, robot_.command(), hold());
    Outcome out;
    for (std::int64_t k = 0; k < episode_.options().control_ticks; ++k) {
      if (k % kTicksPerStopCheck == kTicksPerStopCheck - 1 && stop()) return std::nullopt;
      if (episode_.tick(robot_.step(), out)) break;
    }
    episode_.finish(out);
    episode_.observe(robot_.last(), observation);
    return out;
  }

  /// The closed loop being stepped.
  [[nodiscard]] const Robot& robot() const noexcept { return robot_; }
  /// The goal: reach/paper a tool point in the arm frame, goto (x, y, heading).
  [[nodiscard]] const std::array<double, 3>& goal() const noexcept { return episode_.goal(); }
  /// Actions taken in this episode.
  [[nodiscard]] std::int64_t steps() const noexcept { return episode_.steps(); }
  /// The options it was built with.
  [[nodiscard]] const TaskOptions& options() const noexcept { return episode_.options(); }
  /// The arm's home tool point in the arm frame [m] (the task level's zero action).
  [[nodiscard]] const std::array<double, 3>& home_tool() const noexcept { return episode_.home_tool(); }

 private:
  TaskEnv(TaskEpisode&& episode, Robot&& r) : episode_(std::move(episode)), robot_(std::move(r)) {}

  TaskEpisode episode_;
  Robot robot_;
};

}  // namespace mobarm::host
