// SPDX-License-Identifier: BSD-3-Clause
// Learning tasks: seeded episodes, rewards as the time integral they are documented as, the
// observation inside its bounds, next-step autoreset, and threads that do not change results.
#include "mobarm/host/tasks.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

using namespace mobarm::host;
using mobarm::robot::CommandLevel;
using mobarm::robot::paper_scenario;

TEST_CASE("a seeded task environment repeats its episodes bit for bit", "[tasks]") {
  for (Task task : {Task::kReach, Task::kGoTo, Task::kPaper}) {
    TaskOptions o;
    o.task = task;
    TaskEnv a = mobarm::value_or_throw(TaskEnv::create(paper_scenario(), o)), b = a;
    a.seed(42);
    b.seed(42);
    std::vector<float> oa(a.observation_size()), ob(b.observation_size());
    a.reset(oa.data());
    b.reset(ob.data());
    CHECK(oa == ob);
    Random actions(1);
    for (int k = 0; k < 50; ++k) {
      double act[TaskEnv::kActionSize];
      for (double& v : act) v = actions.uniform(-1.0, 1.0);
      const auto ra = a.step(act, oa.data());
      const auto rb = b.step(act, ob.data());
      CHECK(ra.reward == rb.reward);
      CHECK(oa == ob);
    }
    TaskEnv c = a;
    c.seed(43);
    std::vector<float> oc(c.observation_size());
    c.reset(oc.data());
    if (task != Task::kPaper) CHECK(oc != oa);  // a new goal (the paper task's is fixed)
  }
}

TEST_CASE("the reach reward is -∫ 100 |tool - goal| dt over the control period", "[tasks]") {
  TaskOptions o;
  o.control_ticks = 50;
  TaskEnv env = mobarm::value_or_throw(TaskEnv::create(paper_scenario(), o));
  env.seed(3);
  std::vector<float> obs(env.observation_size());
  env.reset(obs.data());
  const double act[TaskEnv::kActionSize] = {0.0, 0.0, 0.2, -0.3, 0.1, 0.0};
  // The same loop stepped by hand with the command the action maps to.
  auto robot = env.robot();
  const auto goal = env.goal();
  const double dt = robot.dt();
  const double pi = std::numbers::pi;
  robot.command().level = CommandLevel::kSetpoints;
  robot.command().wheel_reference = {0.0, 0.0};
  robot.command().joint_reference = {pi * 0.6, pi * 0.35, pi * 0.55, 0.5 * o.gripper_max_rad};
  double expected = 0.0;
  for (int k = 0; k < 50; ++k) {
    const auto& r = robot.step();
    expected -= 100.0 * std::sqrt(std::pow(r.tool_arm[0] - goal[0], 2) + std::pow(r.tool_arm[1] - goal[1], 2) +
                                  std::pow(r.tool_arm[2] - goal[2], 2)) * dt;
  }
  const auto out = env.step(act, obs.data());
  CHECK(out.reward == Approx(expected).epsilon(1e-12));
  std::vector<float> low(env.observation_size()), high(env.observation_size());
  env.observation_bounds(low.data(), high.data());
  for (std::size_t i = 0; i < obs.size(); ++i) CHECK((obs[i] >= low[i] && obs[i] <= high[i]));
}

TEST_CASE("a batch autoresets on the step after an episode ends, the same on 1 and 2 threads", "[tasks]") {
  TaskOptions o;
  o.max_steps = 3;
  o.control_ticks = 10;
  const auto run = [&](unsigned threads) {
    TaskBatch b = mobarm::value_or_throw(TaskBatch::create(paper_scenario(), o, 16, true));
    for (std::size_t i = 0; i < b.size(); ++i) {
      b.seed(i, i);
      b.reset(i);
    }
    std::vector<double> actions(16 * TaskEnv::kActionSize, 0.25);
    std::vector<std::vector<float>> seen;
    for (int k = 0; k < 4; ++k) {
      b.step(actions.data(), threads);
      if (k == 2) CHECK(b.truncated()[5]);  // the third action ends the episode
      if (k == 3) {                          // the fourth resets it: reward 0, flags clear
        CHECK(b.rewards()[5] == 0.0);
        CHECK_FALSE(b.truncated()[5]);
        CHECK(b.env(5).steps() == 0);
      }
      seen.push_back(b.observations());
    }
    return seen;
  };
  CHECK(run(1) == run(2));
}

TEST_CASE("task options are validated", "[tasks][errors]") {
  TaskOptions o;
  o.level = CommandLevel::kScenario;
  CHECK_FALSE(TaskEnv::create(paper_scenario(), o));
  o = TaskOptions{};
  o.max_voltage_v = std::nan("");
  CHECK(describe(TaskEnv::create(paper_scenario(), o).error()).find("max_voltage_v = nan") != std::string::npos);
  o = TaskOptions{};
  o.control_ticks = 0;
  CHECK_FALSE(TaskEnv::create(paper_scenario(), o));
  CHECK_FALSE(TaskBatch::create(paper_scenario(), TaskOptions{}, 0, true));
}
