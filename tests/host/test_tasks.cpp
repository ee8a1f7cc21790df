// SPDX-License-Identifier: BSD-3-Clause
// Learning tasks: seeded episodes, rewards as the time integral they are documented as, the
// observation inside its bounds, next-step autoreset, and threads that do not change results.
#include "mobarm/host/tasks.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <vector>

#include "support/tolerances.hpp"

using namespace mobarm::test;

using namespace mobarm::host;
using mobarm::Random;
using mobarm::robot::CommandLevel;
using mobarm::robot::paper_scenario;

TEST_CASE("a seeded task environment repeats its episodes bit for bit", "[tasks]") {
  for (Task task : {Task::kReach, Task::kGoTo, Task::kPaper, Task::kPath}) {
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
    expected -= 100.0 *
                std::sqrt(std::pow(r.tool_arm[0] - goal[0], 2) + std::pow(r.tool_arm[1] - goal[1], 2) +
                          std::pow(r.tool_arm[2] - goal[2], 2)) *
                dt;
  }
  const auto out = env.step(act, obs.data());
  CHECK(out.reward == Approx(expected).epsilon(kClosedFormRel));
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
      if (k == 3) {                         // the fourth resets it: reward 0, flags clear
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

namespace {

/// Steps an exact and a batched batch of `n` environments side by side with the same actions
/// (`action(k, i, a)` fills environment i's at step k) and returns the worst difference of the
/// observations and rewards (relative to max(1, |exact|)); every flag must agree.
template <class Action>
double exact_against_batched(const mobarm::robot::Scenario& s, const TaskOptions& o, std::size_t n, int steps,
                             Action&& action, int* episode_ends = nullptr, unsigned threads = 1) {
  TaskBatch exact = mobarm::value_or_throw(TaskBatch::create(s, o, n, true, TaskEngine::kExact));
  TaskBatch batched = mobarm::value_or_throw(TaskBatch::create(s, o, n, true, TaskEngine::kBatched));
  REQUIRE(batched.engine() == TaskEngine::kBatched);
  double worst = 0;
  const auto compare = [&](double a, double b) {
    worst = std::max(worst, std::abs(a - b) / std::max(1.0, std::abs(a)));
  };
  for (std::size_t i = 0; i < n; ++i) {
    exact.seed(i, 100 + i), batched.seed(i, 100 + i);
    exact.reset(i), batched.reset(i);
  }
  std::vector<double> actions(n * TaskEnv::kActionSize);
  for (int k = 0; k < steps; ++k) {
    for (std::size_t i = 0; i < n; ++i) action(k, i, actions.data() + i * TaskEnv::kActionSize);
    exact.step(actions.data(), 1);
    batched.step(actions.data(), threads);
    for (std::size_t q = 0; q < exact.observations().size(); ++q)
      compare(exact.observations()[q], batched.observations()[q]);
    for (std::size_t i = 0; i < n; ++i) {
      INFO("step " << k << ", environment " << i);
      compare(exact.rewards()[i], batched.rewards()[i]);
      REQUIRE(exact.terminated()[i] == batched.terminated()[i]);
      REQUIRE(exact.truncated()[i] == batched.truncated()[i]);
      REQUIRE(exact.episode(i).steps() == batched.episode(i).steps());
      if (episode_ends) *episode_ends += exact.terminated()[i] + exact.truncated()[i];
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    const auto a = exact.state(i), b = batched.state(i);
    for (int c = 0; c < 4; ++c) compare(a.pose[c], b.pose[c]);
    CHECK(a.time_s == Approx(b.time_s).epsilon(kClosedFormRel));
    CHECK(a.goal == b.goal);
    // goto never reads the tool point: the batched engine computes it when state() asks, so where
    // the four-bar does not close there it has no earlier point to keep, and no fault to show.
    if (exact.episode(i).uses_tool()) {
      for (int c = 0; c < 3; ++c) compare(a.tool_world[c], b.tool_world[c]);
      compare(a.elbow, b.elbow);
      CHECK(a.faults == b.faults);
    } else {
      constexpr auto kTool = mobarm::robot::kFaultToolPointUnavailable;
      CHECK((a.faults & ~kTool) == (b.faults & ~kTool));
    }
  }
  return worst;
}

/// Actions that sweep their range, each environment its own phase.
void sweeping(int k, std::size_t i, double* a) {
  for (std::size_t j = 0; j < TaskEnv::kActionSize; ++j) a[j] = std::sin(0.05 * k * double(j + 1) + 0.3 * double(i));
}

}  // namespace

TEST_CASE("the batched engine follows the exact one within rounding: every task, every level, autoresets", "[tasks]") {
  for (Task task : {Task::kReach, Task::kGoTo, Task::kPaper, Task::kPath}) {
    for (CommandLevel level : {CommandLevel::kSetpoints, CommandLevel::kPlantInputs, CommandLevel::kTask}) {
      INFO("task " << kTaskNames[std::size_t(task)] << ", level " << int(level));
      TaskOptions o;
      o.task = task;
      o.level = level;
      o.control_ticks = 50;
      o.max_steps = 15;  // episodes end and autoreset every 16 steps
      int ends = 0;
      // 21 environments: a block of 16 and one of 5 (with 11 lanes of padding).
      CHECK(exact_against_batched(paper_scenario(), o, 21, 40, sweeping, &ends) < kEnginesAgreeRel);
      CHECK(ends == 2 * 21);
    }
  }
}

TEST_CASE("the batched engine ends an episode inside the control period as the exact one does", "[tasks]") {
  // goto with goals within 1 cm and the robot turning on the spot: it arrives when its heading
  // passes the goal's, at some tick inside a period, robot by robot.
  TaskOptions o;
  o.task = Task::kGoTo;
  o.goal_radius_m = 0.01;
  o.control_ticks = 400;
  int ends = 0;
  const auto spin = [](int, std::size_t i, double* a) {
    a[0] = 0.9 + 0.01 * double(i % 7), a[1] = -a[0];
    for (std::size_t j = 2; j < TaskEnv::kActionSize; ++j) a[j] = 0.0;
  };
  CHECK(exact_against_batched(paper_scenario(), o, 20, 200, spin, &ends) < kEnginesAgreeRel);
  CHECK(ends >= 20);  // 8 s at about 1.1 rad/s: every robot's heading passes its goal's
}

TEST_CASE("the batched engine applies the scenario's pushes on the exact engine's ticks, one at tick 0 too",
          "[tasks]") {
  auto s = paper_scenario();
  s.pushes.clear();
  s.pushes.push_back({0.0, 0.05, -0.02});
  s.pushes.push_back({0.25, -0.1, 0.03});
  s.pushes.push_back({0.5003, 0.02, 0.02});
  TaskOptions o;
  o.task = Task::kGoTo;
  o.control_ticks = 100;
  o.max_steps = 9;
  CHECK(exact_against_batched(s, o, 16, 30, sweeping) < kEnginesAgreeRel);
}

TEST_CASE("the batched engine gives the same results on 1 and 2 threads, bit for bit", "[tasks]") {
  TaskOptions o;
  o.task = Task::kReach;
  o.control_ticks = 20;
  o.max_steps = 7;
  const auto run = [&](unsigned threads) {
    TaskBatch b = mobarm::value_or_throw(TaskBatch::create(paper_scenario(), o, 40, true, TaskEngine::kBatched));
    for (std::size_t i = 0; i < b.size(); ++i) b.seed(i, i), b.reset(i);
    std::vector<double> actions(40 * TaskEnv::kActionSize);
    std::vector<float> seen;
    for (int k = 0; k < 20; ++k) {
      for (std::size_t i = 0; i < 40; ++i) sweeping(k, i, actions.data() + i * TaskEnv::kActionSize);
      b.step(actions.data(), threads);
      seen.insert(seen.end(), b.observations().begin(), b.observations().end());
      for (double r : b.rewards()) seen.push_back(float(r));
    }
    return seen;
  };
  CHECK(run(1) == run(2));
}

TEST_CASE("the batched engine at the task level: unreachable and non-finite commands as the exact engine takes them",
          "[tasks]") {
  // Tool points beyond the arm's reach every third step, NaN in a twist or a point every fifth:
  // the IK latch holds the last reachable angles and raises kFaultCommandUnreachable, a
  // non-finite field holds its last finite value and raises kFaultNonFiniteCommand, lane by lane.
  TaskOptions o;
  o.task = Task::kReach;
  o.level = CommandLevel::kTask;
  o.control_ticks = 40;
  const auto hostile = [](int k, std::size_t i, double* a) {
    sweeping(k, i, a);
    if ((k + int(i)) % 3 == 0) a[2] = a[3] = a[4] = 40.0;  // far beyond the arm's reach
    if ((k + int(i)) % 5 == 0) a[i % TaskEnv::kActionSize] = std::nan("");
  };
  CHECK(exact_against_batched(paper_scenario(), o, 18, 30, hostile) < kEnginesAgreeRel);
}

TEST_CASE("the batched engine with encoder feedback follows the exact one within rounding", "[tasks]") {
  // The wheel laws read each robot's encoders (edge timing on a 64-slot disk), at every level
  // that runs them; the counts are discrete, so "within rounding" means the same edges.
  auto s = paper_scenario();
  s.robot.sensors.wheel_feedback = mobarm::robot::WheelFeedback::kEncoder;
  s.robot.sensors.encoder.estimator = mobarm::robot::SpeedEstimator::kEdgeTiming;
  s.robot.sensors.encoder.slots = 64;
  for (CommandLevel level : {CommandLevel::kSetpoints, CommandLevel::kTask}) {
    INFO("level " << int(level));
    TaskOptions o;
    o.task = Task::kGoTo;
    o.level = level;
    o.control_ticks = 100;
    CHECK(exact_against_batched(s, o, 18, 40, sweeping) < kEnginesAgreeRel);
  }
  CHECK_FALSE(TaskBatch::create(paper_scenario(), TaskOptions{}, 0, true, TaskEngine::kBatched));
}

TEST_CASE("the path task: the reward is -∫ 100 |tool - path(t)| dt along the episode's path", "[tasks]") {
  TaskOptions o;
  o.task = Task::kPath;
  o.control_ticks = 50;
  for (const bool from_scenario : {false, true}) {
    auto s = paper_scenario();
    if (from_scenario) {
      s.arm_path = {mobarm::control::PathSegment{mobarm::control::PathSegmentKind::kLine, {0.100, 0.0, 0.080}},
                    mobarm::control::PathSegment{mobarm::control::PathSegmentKind::kGripWidth, {0.02}}};
    }
    TaskEnv env = mobarm::value_or_throw(TaskEnv::create(s, o));
    env.seed(5);
    std::vector<float> obs(env.observation_size());
    REQUIRE(obs.size() == 14);
    env.reset(obs.data());
    const auto& path = env.episode().path();
    REQUIRE(path.duration() > 0.1);
    const auto home = env.episode().home_tool();
    // The path starts at home, where the arm stands at the reset.
    CHECK((path.start().tool - Eigen::Vector3d(home[0], home[1], home[2])).norm() < kClosedFormRel);
    if (from_scenario) CHECK((path.end().tool - Eigen::Vector3d(0.100, 0.0, 0.080)).norm() < kClosedFormRel);
    // The zero action (the servos at mid-range): the reward is the distance from the moving reference.
    auto robot = env.robot();
    const double pi = std::numbers::pi;
    robot.command().level = CommandLevel::kSetpoints;
    robot.command().wheel_reference = {0.0, 0.0};
    robot.command().joint_reference = {pi / 2, pi / 2, pi / 2, 0.5 * o.gripper_max_rad};
    const double act[TaskEnv::kActionSize] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    const auto arm = robot.controller().arm();
    double expected = 0.0, t = 0.0;
    for (int step = 0; step < 4; ++step) {
      for (int k = 0; k < 50; ++k) {
        const auto& r = robot.step();
        t += robot.dt();
        const Eigen::Vector3d goal = path.at(std::round(t / robot.dt()) * robot.dt(), arm).tool;
        expected -= 100.0 * (Eigen::Vector3d(r.tool_arm[0], r.tool_arm[1], r.tool_arm[2]) - goal).norm() * robot.dt();
      }
      (void)step;
    }
    double got = 0.0;
    for (int step = 0; step < 4; ++step) got += env.step(act, obs.data()).reward;
    CHECK(got == Approx(expected).epsilon(1e-9));
    CHECK(got < 0.0);
    // The last entry is the share of the path done.
    CHECK(obs.back() == Approx(std::min(1.0, 200 * robot.dt() / path.duration())).epsilon(1e-6));
  }
  // A scenario path out of reach from home is refused when the environment is built.
  auto far = paper_scenario();
  far.arm_path = {mobarm::control::PathSegment{mobarm::control::PathSegmentKind::kLine, {0.5, 0.0, 0.1}}};
  CHECK_FALSE(TaskEnv::create(far, o));
}

TEST_CASE("TaskMeasurement's schema: every member once, in order, each named as the Signals member it mirrors",
          "[tasks][schema]") {
  using mobarm::robot::Signals;
  TaskMeasurement m{};
  std::size_t offset = 0;
  std::apply(
      [&](const auto&... f) {
        (
            [&] {
              using T = std::remove_cvref_t<decltype(m.*f.member)>;
              const auto at =
                  std::size_t(reinterpret_cast<const char*>(&(m.*f.member)) - reinterpret_cast<const char*>(&m));
              CHECK(at == offset);
              offset += sizeof(T);
              int found = 0;
              mobarm::robot::for_each_signal<double>([&](const auto& s) {
                if (s.name != f.name) return;
                ++found;
                using S = std::remove_cvref_t<decltype(std::declval<const Signals<double>&>().*s.member)>;
                CHECK(std::is_same_v<S, T>);
              });
              CHECK(found == 1);
            }(),
            ...);
      },
      task_measurement_fields());
  CHECK(offset == sizeof(TaskMeasurement));

  // Read from the plant's outputs and the tool point, it is the record's fields of the same names.
  mobarm::robot::MobileManipulator<double> robot(paper_scenario());
  for (int k = 0; k < 20000; ++k) robot.step();
  const auto before = robot.plant().outputs();
  const auto& r = robot.step();
  TaskMeasurement read;
  read_task_measurement(before, r.tool_arm, read);
  CHECK(read.pose == r.pose);
  CHECK(read.twist == r.twist);
  CHECK(read.wheel_speed == r.wheel_speed);
  CHECK(read.joint_angle == r.joint_angle);
  CHECK(read.tool_arm == r.tool_arm);
}
