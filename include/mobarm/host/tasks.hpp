// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// N learning-task environments stepped in one call (what mobarm.gym's vector environment steps):
// the tasks are host/task_episode.hpp's, one environment host/task_env.hpp's.
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "mobarm/core/error.hpp"
#include "mobarm/host/engine.hpp"
#include "mobarm/host/parallel.hpp"
#include "mobarm/host/task_env.hpp"
#include "mobarm/host/task_episode.hpp"
#include "mobarm/host/task_options.hpp"
#include "mobarm/kinematics/world_frame.hpp"
#include "mobarm/robot/batched/batched_manipulator.hpp"
#include "mobarm/robot/command.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"

namespace mobarm::host {

/// Which engine a TaskBatch steps its environments with (host/engine.hpp).  kExact: the same
/// trajectories, bit for bit, as N TaskEnvs (as Gymnasium's SyncVectorEnv over the single
/// environment).  kBatched: the inner loops and plants of 16 environments in one BatchedManipulator,
/// the tasks' logic per environment as TaskEnv's; within 1e-9 relative over episodes
/// (tests/host/test_tasks.cpp); every command level.
using TaskEngine = Engine;

/// What render and inspection read of one environment.
struct TaskState {
  std::array<double, 4> pose{};                      ///< x, y, theta, heading of the last tick
  std::array<double, robot::kServos> joint_angle{};  ///< measured servo angles [rad]
  std::array<double, 3> tool_arm{};                  ///< the tool point in the arm frame [m]
  std::array<double, 3> tool_world{};                ///< the tool point in the world [m]
  double elbow = 0;                                  ///< theta3_0 measured [rad]
  std::array<double, 3> goal{};                      ///< the task's goal
  std::int64_t steps = 0;                            ///< actions in this episode
  double time_s = 0;                                 ///< the last tick's time since the reset [s]
  std::uint32_t faults = 0;                          ///< FAULT_* bits since the reset
};

/// TaskState's schema, as Signals has one: what the Python `state()` dict holds, in this order.
[[nodiscard]] constexpr auto task_state_fields() noexcept {
  using S = TaskState;
  using robot::SignalField;
  return std::tuple{
      SignalField{"pose",
                  "m, m, rad, rad",
                  "x, y, heading wrapped to (-pi, pi], heading continuous, the last tick",
                  {"x", "y", "theta", "heading"},
                  &S::pose},
      SignalField{"joint_angle",
                  "rad",
                  "measured servo angles theta1, theta2, theta3, gripper",
                  {"theta1", "theta2", "theta3", "gripper"},
                  &S::joint_angle},
      SignalField{"tool_arm", "m", "tool point in the arm frame", {"x", "y", "z"}, &S::tool_arm},
      SignalField{"tool_world", "m", "tool point in the world frame", {"x", "y", "z"}, &S::tool_world},
      SignalField{"elbow", "rad", "theta3_0 measured (12F)", {"elbow"}, &S::elbow},
      SignalField{"goal", "m", "the task's goal (a point on the floor or in the arm frame)", {"x", "y", "z"}, &S::goal},
      SignalField{"steps", "", "actions taken in this episode", {"steps"}, &S::steps},
      SignalField{"time_s", "s", "the last tick's time since the reset", {"time_s"}, &S::time_s},
      SignalField{"faults", "", "FAULT_* bits since the reset", {"faults"}, &S::faults},
  };
}

/// N environments in one call, split over worker threads, with next-step autoreset (Gymnasium
/// 1.x's default): after an episode ends, the next step() of that environment resets it and
/// returns the first observation with reward 0 and both flags false, ignoring its action.
class TaskBatch {
 public:
  /// Robots per BatchedManipulator of the batched engine.
  static constexpr int kBlock = robot::kBatchRobots;

  /// `count` environments (1 .. 2^20) of the same scenario and options; `autoreset` selects next-step
  /// autoreset, `engine` how they are stepped (kBatched: every command level, each lane's command
  /// taken by RobotController::apply_command, the plants and inner loops in vectors). The first
  /// error otherwise.
  [[nodiscard]] static Expected<TaskBatch> create(const robot::Scenario& s, const TaskOptions& o, std::size_t count,
                                                  bool autoreset, TaskEngine engine = TaskEngine::kExact) {
    if (count == 0 || count > (std::size_t{1} << 20))
      return Error{ErrorCode::kOutOfRange, "num_envs", double(count), 1.0, double(std::size_t{1} << 20)};
    auto first = TaskEnv::create(s, o);
    if (!first) return first.error();
    TaskBatch b;
    b.engine_ = engine;
    if (engine == TaskEngine::kExact) {
      b.envs_.assign(count, first.value());
    } else {
      b.envs_.assign(1, first.value());  // the prototype: layout, bounds, the episode to copy
      b.episodes_.assign(count, first.value().episode());
      const std::vector<robot::Scenario> scenarios(kBlock, o.scenario(s));
      for (std::size_t k = 0; k < (count + kBlock - 1) / kBlock; ++k) {
        auto block = std::make_unique<Block>();
        if (auto e = block->robot.configure(std::span<const robot::Scenario, kBlock>(scenarios.data(), kBlock),
                                            /*every_encoder=*/false))
          return *e;
        b.blocks_.push_back(std::move(block));
      }
      const auto& robot = first.value().robot();
      b.mount_ = {s.robot.mount_m[0], s.robot.mount_m[1], s.robot.mount_m[2]};
      b.dt_ = s.robot.plant.dt;
      b.last_.assign(count, TaskMeasurement{});
      b.ticks_.assign(count, 0);
      b.commands_.assign(count, robot.controller().command_state(robot.controller().home_joints()));
    }
    b.count_ = count;
    b.observation_size_ = first.value().observation_size();
    b.observations_.assign(count * b.observation_size_, 0.0f);
    b.rewards_.assign(count, 0.0);
    b.terminated_.assign(count, 0);
    b.truncated_.assign(count, 0);
    b.pending_reset_.assign(count, 0);
    b.autoreset_ = autoreset;
    return Expected<TaskBatch>(std::move(b));
  }

  /// The number of environments.
  [[nodiscard]] std::size_t size() const noexcept { return count_; }
  /// The engine stepping them.
  [[nodiscard]] TaskEngine engine() const noexcept { return engine_; }
  /// Observation values per environment.
  [[nodiscard]] std::size_t observation_size() const noexcept { return observation_size_; }
  /// The task every environment runs (layout, bounds, max_steps, control period).
  [[nodiscard]] const TaskEpisode& prototype() const noexcept { return envs_[0].episode(); }
  /// Environment `i`'s task: its goal and counters.
  [[nodiscard]] const TaskEpisode& episode(std::size_t i) const noexcept {
    return engine_ == TaskEngine::kExact ? envs_[i].episode() : episodes_[i];
  }
  /// Reseeds environment `i`.
  void seed(std::size_t i, std::uint64_t seed) noexcept {
    if (engine_ == TaskEngine::kExact)
      envs_[i].seed(seed);
    else
      episodes_[i].seed(seed);
  }
  /// Starts a new episode in environment `i` and writes its first observation.
  void reset(std::size_t i) noexcept {
    if (engine_ == TaskEngine::kExact)
      envs_[i].reset(observations_.data() + i * observation_size_);
    else
      restart(i);
    rewards_[i] = 0.0;
    terminated_[i] = truncated_[i] = 0;
    pending_reset_[i] = 0;
  }
  /// Steps every environment with its row of `actions` (size() x kActionSize), on `threads`
  /// threads (0: one per core, at most one per 8 environments).
  void step(const double* actions, unsigned threads) {
    step(actions, threads, [](unsigned) { return false; });
  }
  /// As step(actions, threads), calling `stop(worker)` between environments and every
  /// kTicksPerStopCheck ticks (worker 0 is the calling thread, which keeps asking every 10 ms
  /// while it waits for the others).  Once it returns true the workers stop where they are and
  /// false is returned: environments are then part-way through the period and must be reset.
  template <class Stop>
  bool step(const double* actions, unsigned threads, Stop&& stop) {
    std::atomic<bool> stopped{false};
    const auto halt = [&](unsigned worker) {
      if (stopped.load(std::memory_order_relaxed)) return true;
      if (!stop(worker)) return false;
      stopped = true;
      return true;
    };
    if (engine_ == TaskEngine::kExact) {
      parallel_for(count_, 8, threads, halt, [&](std::size_t i, unsigned w) { step_exact(i, actions, halt, w); });
    } else {
      parallel_for(blocks_.size(), 1, threads, halt,
                   [&](std::size_t k, unsigned w) { step_block(k, actions, halt, w); });
    }
    return !stopped;
  }

  /// What render and inspection read of environment `i`.
  [[nodiscard]] TaskState state(std::size_t i) const noexcept {
    TaskState out;
    out.goal = episode(i).goal();
    out.steps = episode(i).steps();
    if (engine_ == TaskEngine::kExact) {
      const auto& r = envs_[i].robot().last();
      out.pose = r.pose, out.joint_angle = r.joint_angle, out.tool_arm = r.tool_arm, out.tool_world = r.tool_world;
      out.elbow = r.elbow[1], out.time_s = r.time, out.faults = r.faults;
      return out;
    }
    Block& b = *blocks_[i / kBlock];
    const int lane = int(i % kBlock);
    TaskMeasurement m = last_[i];
    if (!episodes_[i].uses_tool()) {  // goto: not kept up tick by tick, computed now
      b.robot.measure_tool_points();
      m.tool_arm = b.robot.tool_points().tool(lane);
    }
    const auto world = kinematics::tool_in_world(kinematics::Pose<double>::at(m.pose[0], m.pose[1], m.pose[2]), mount_,
                                                 Eigen::Vector3d(m.tool_arm[0], m.tool_arm[1], m.tool_arm[2]));
    out.pose = m.pose, out.joint_angle = m.joint_angle, out.tool_arm = m.tool_arm;
    out.tool_world = {world.x(), world.y(), world.z()};
    out.elbow = b.robot.tool_points().elbow(lane);  // theta3_0 of the angles the tool point is from
    out.time_s = double(ticks_[i] - 1) * dt_;
    out.faults = b.robot.faults(lane);
    return out;
  }

  /// Environment `i` of the exact engine (precondition: engine() == kExact).
  [[nodiscard]] const TaskEnv& env(std::size_t i) const noexcept { return envs_[i]; }
  /// The observations, size() x observation_size(), row-major, written by step() and reset().
  std::vector<float>& observations() noexcept { return observations_; }
  /// The rewards of the last step(), one per environment.
  std::vector<double>& rewards() noexcept { return rewards_; }
  /// The terminated flags of the last step() (1 or 0).
  std::vector<std::uint8_t>& terminated() noexcept { return terminated_; }
  /// The truncated flags of the last step() (1 or 0).
  std::vector<std::uint8_t>& truncated() noexcept { return truncated_; }

 private:
  /// kBlock robots of the batched engine and the commands each lane's environment holds for its
  /// control period, at the setpoints or the plant-inputs level.
  struct Block {
    using Robots = robot::BatchedManipulator<double, kBlock>;
    Robots robot;
    typename Robots::Setpoints setpoints;
    typename Robots::Plant::Inputs inputs;
  };

  TaskBatch() = default;

  /// What the outcome of a step does to environment `i`'s flags.
  void publish(std::size_t i, const TaskOutcome& out) noexcept {
    rewards_[i] = out.reward;
    terminated_[i] = out.terminated;
    truncated_[i] = out.truncated;
    pending_reset_[i] = out.terminated || out.truncated;
  }

  template <class Halt>
  void step_exact(std::size_t i, const double* actions, Halt& halt, unsigned worker) noexcept {
    if (autoreset_ && pending_reset_[i]) return reset(i);
    const auto out = envs_[i].step(actions + i * TaskEnv::kActionSize, observations_.data() + i * observation_size_,
                                   [&] { return halt(worker); });
    if (out) publish(i, *out);
  }

  /// The steady servo command of robot `lane` of block `b` for an angle.
  static auto hold(const Block& b, int lane) noexcept {
    return [&b, lane](int, double angle) { return b.robot.servo_command_for(lane, angle); };
  }

  /// Lane `lane`'s measurement now (before its tick's step, as the record is); the tool point as
  /// the last measure_tool_points() left it.
  static void measure(const Block& b, int lane, TaskMeasurement& m) noexcept {
    read_task_measurement(b.robot.measurement(lane), b.robot.tool_points().tool(lane), m);
  }

  /// Environment `i`'s command `c` into its lane `lane`, taken as RobotController::step(m, c) takes
  /// it (apply_command: the non-finite hold, the task level's limiter and IK latch) with the
  /// environment's own command state; what it raises joins the lane's faults.  The command holds
  /// for the whole control period, so once per period is every tick's.
  void put(Block& b, int lane, std::size_t i, const robot::Command<double>& c) noexcept {
    const auto& controller = envs_[0].robot().controller();
    kinematics::WheelSpeeds<double> wheel{};
    robot::RobotController<double>::Joints joint{};
    robot::PlantInputs<double> inputs{};
    if (controller.apply_command(c, commands_[i], wheel, joint, inputs) == robot::CommandLevel::kPlantInputs) {
      b.inputs.voltage_right[lane] = inputs.voltage_right;
      b.inputs.voltage_left[lane] = inputs.voltage_left;
      for (int j = 0; j < robot::kServos; ++j) b.inputs.servo_command[j][lane] = inputs.servo_command[j];
    } else {
      b.setpoints.wheel_reference_right[lane] = wheel.right;
      b.setpoints.wheel_reference_left[lane] = wheel.left;
      for (int j = 0; j < robot::kServos; ++j) b.setpoints.joint_reference[j][lane] = joint[j];
    }
    if (commands_[i].faults != 0) b.robot.raise(lane, commands_[i].faults);
  }

  /// The batched engine's reset of environment `i`: its lane at rest at the start with the arm
  /// at home, the tick TaskEnv holds still taken as done (at rest it changes nothing but the
  /// rounding of the servos' steady state), its first observation.
  void restart(std::size_t i) noexcept {
    Block& b = *blocks_[i / kBlock];
    const int lane = int(i % kBlock);
    const auto& joints = prototype_joints();
    b.robot.reset(lane, 1);
    robot::Command<double> c;
    episodes_[i].begin(c, hold(b, lane));
    robot::RobotController<double>::Joints servo_hold{};
    for (int j = 0; j < robot::kServos; ++j) servo_hold[j] = b.robot.servo_command_for(lane, joints[j]);
    commands_[i] = envs_[0].robot().controller().command_state(servo_hold);
    put(b, lane, i, c);
    measure(b, lane, last_[i]);
    ticks_[i] = 1;
    episodes_[i].observe(last_[i], observations_.data() + i * observation_size_);
  }

  [[nodiscard]] std::array<double, robot::kServos> prototype_joints() const noexcept {
    return envs_[0].robot().controller().home_joints();
  }

  /// One control period of block `k`: every lane's action, then tick by tick the block's step and
  /// each running lane's reward and goal logic; a lane that terminates stops counting there (its
  /// robot steps on with the block, and is reset before it is read again).  Environments due for
  /// their autoreset are reset after the period, so that the period does not move them.
  template <class Halt>
  void step_block(std::size_t k, const double* actions, Halt& halt, unsigned worker) noexcept {
    Block& b = *blocks_[k];
    const std::size_t first = k * kBlock, last = std::min(count_, first + kBlock);
    const int lanes = int(last - first);
    std::array<bool, kBlock> running{}, stepped{};
    std::array<TaskOutcome, kBlock> out{};
    for (int lane = 0; lane < lanes; ++lane) {
      const std::size_t i = first + std::size_t(lane);
      if (autoreset_ && pending_reset_[i]) continue;
      robot::Command<double> c;
      episodes_[i].command(actions + i * TaskEnv::kActionSize, c, hold(b, lane));
      put(b, lane, i, c);
      running[lane] = stepped[lane] = true;
    }
    const bool setpoints = prototype().options().level != robot::CommandLevel::kPlantInputs;
    const bool tool = prototype().uses_tool();
    std::array<TaskMeasurement, kBlock> m;
    for (std::int64_t t = 0; t < prototype().options().control_ticks; ++t) {
      if (std::none_of(running.begin(), running.end(), [](bool r) { return r; })) break;
      if (t % kTicksPerStopCheck == kTicksPerStopCheck - 1 && halt(worker)) return;
      if (tool) b.robot.measure_tool_points();
      for (int lane = 0; lane < lanes; ++lane)
        if (running[lane]) measure(b, lane, m[lane]);
      if (setpoints)
        b.robot.step(b.setpoints);
      else
        b.robot.step(b.inputs);
      for (int lane = 0; lane < lanes; ++lane) {
        if (!running[lane]) continue;
        const std::size_t i = first + std::size_t(lane);
        ++ticks_[i];
        last_[i] = m[lane];
        if (episodes_[i].tick(m[lane], out[lane])) running[lane] = false;
      }
    }
    for (int lane = 0; lane < lanes; ++lane) {
      const std::size_t i = first + std::size_t(lane);
      if (!stepped[lane]) {
        reset(i);
        continue;
      }
      episodes_[i].finish(out[lane]);
      episodes_[i].observe(last_[i], observations_.data() + i * observation_size_);
      publish(i, out[lane]);
    }
  }

  TaskEngine engine_ = TaskEngine::kExact;
  std::size_t count_ = 0;
  std::vector<TaskEnv> envs_;          // kExact: one per environment; kBatched: the prototype
  std::vector<TaskEpisode> episodes_;  // kBatched: one per environment
  std::vector<std::unique_ptr<Block>> blocks_;
  std::vector<TaskMeasurement> last_;  // kBatched: each environment's last tick
  std::vector<std::int64_t> ticks_;    // kBatched: ticks since each environment's reset
  std::vector<robot::RobotController<double>::CommandState> commands_;  // kBatched: each environment's command state
  Eigen::Vector3d mount_ = Eigen::Vector3d::Zero();
  double dt_ = 0;
  std::size_t observation_size_ = 0;
  std::vector<float> observations_;
  std::vector<double> rewards_;
  std::vector<std::uint8_t> terminated_, truncated_, pending_reset_;
  bool autoreset_ = true;
};

}  // namespace mobarm::host
