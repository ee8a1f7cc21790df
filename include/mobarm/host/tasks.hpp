// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Learning tasks on the closed loop (host only; what mobarm.gym's environments step):
//
//   reach   the base parked, the tool to a random reachable point in the arm frame
//   goto    the base to a random pose (x, y, heading) within goal_radius_m of the start
//   paper   the paper's task: through the scenario's waypoints, then the arm targets in order
//
// An action is six numbers in [-1, 1], read at the chosen command level (robot/command.hpp):
//   plant_inputs  wheel voltages (x max_voltage_v), then the four servos' angles over their range
//                 (sent as the steady servo command of that angle)
//   setpoints     wheel-speed references (x max_wheel_speed_rad_s), then the four joint angles
//   task          v (x max_speed_m_s), omega (x max_turn_rad_s), the tool point as an offset from
//                 the arm's home point (x tool_range_m; 0 holds the arm at home), the gripper angle
// held for control_ticks ticks (the action repeat).  Observations are float32: what the robot
// measures (servo angles behind their dead time, wheel speeds, the pose) and the goal.  Rewards are
// time integrals over the control period, so that they do not depend on it: reach -∫ distance
// [cm] dt; goto -∫ (distance [m] + 0.1 |heading error| [rad]) dt, +10 on arrival (terminates);
// paper -∫ distance to the current waypoint, then to the current target [cm], +1 per target,
// terminating after the last.  Episodes are truncated after max_steps actions.
//
// Every episode's randomness comes from the environment's own generator (xoshiro256**, seeded by
// seed(): the same seed gives bit-identical episodes on every platform).  TaskBatch steps N
// environments on worker threads with Gymnasium's next-step autoreset.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <optional>
#include <string_view>
#include <thread>
#include <vector>

#include "mobarm/core/error.hpp"
#include "mobarm/robot/command.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"

namespace mobarm::host {

/// The learning tasks (see the file's header).
enum class Task : std::uint8_t { kReach, kGoTo, kPaper };
/// The tasks' names, in Task's order.
inline constexpr std::array<std::string_view, 3> kTaskNames{"reach", "goto", "paper"};

/// The task named `name` ("reach", "goto", "paper"), or nothing.
[[nodiscard]] constexpr std::optional<Task> task_by_name(std::string_view name) noexcept {
  for (std::size_t i = 0; i < kTaskNames.size(); ++i)
    if (kTaskNames[i] == name) return static_cast<Task>(i);
  return std::nullopt;
}

/// What a learning task asks and how an action is read (see the file's header).
struct TaskOptions {
  Task task = Task::kReach;  ///< the task: reach, goto or paper
  /// the command level actions are read at (not kScenario)
  robot::CommandLevel level = robot::CommandLevel::kSetpoints;
  std::int64_t control_ticks = 200;     ///< ticks per action (20 ms at 0.1 ms)
  std::int64_t max_steps = 0;           ///< actions per episode; 0: the task's default
  double max_voltage_v = 12.0;          ///< plant_inputs: |wheel voltage| at action 1
  double max_wheel_speed_rad_s = 30.0;  ///< setpoints: |wheel-speed reference| at action 1
  double max_speed_m_s = 0.4;           ///< task: |v| at action 1
  double max_turn_rad_s = 1.5;          ///< task: |omega| at action 1
  double gripper_max_rad = std::numbers::pi / 2;  ///< the gripper's range is [0, gripper_max_rad]
  double goal_radius_m = 2.0;           ///< goto: goals within this distance of the start
  double tool_range_m = 0.1;            ///< task: |tool point - home point| per axis at action 1

  /// The first invalid field, named, or nothing.
  [[nodiscard]] std::optional<Error> validate() const noexcept {
    Checks checks;
    checks.positive("max_voltage_v", max_voltage_v)
        .positive("max_wheel_speed_rad_s", max_wheel_speed_rad_s)
        .positive("max_speed_m_s", max_speed_m_s)
        .positive("max_turn_rad_s", max_turn_rad_s)
        .positive("gripper_max_rad", gripper_max_rad)
        .positive("goal_radius_m", goal_radius_m)
        .positive("tool_range_m", tool_range_m);
    if (level == robot::CommandLevel::kScenario)
      checks.fail(Error{ErrorCode::kOutOfRange, "level (scenario drives itself; choose plant_inputs, setpoints or task)",
                        0.0, 1.0, 3.0});
    if (control_ticks < 1 || control_ticks > (std::int64_t{1} << 40))
      checks.fail(Error{ErrorCode::kOutOfRange, "control_ticks", double(control_ticks), 1.0, 1099511627776.0});
    if (max_steps < 0 || max_steps > (std::int64_t{1} << 40))
      checks.fail(Error{ErrorCode::kOutOfRange, "max_steps", double(max_steps), 0.0, 1099511627776.0});
    return checks.result();
  }
};

/// xoshiro256** (Blackman & Vigna), seeded through splitmix64: a fixed, portable sequence.
class Random {
 public:
  /// A generator seeded with `seed`.
  explicit Random(std::uint64_t seed = 0) noexcept { this->seed(seed); }
  /// Restarts the sequence from `seed` (splitmix64 fills the state).
  void seed(std::uint64_t seed) noexcept {
    for (auto& word : s_) {
      seed += 0x9e3779b97f4a7c15ULL;
      std::uint64_t z = seed;
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
      word = z ^ (z >> 31);
    }
  }
  /// The next 64 random bits.
  std::uint64_t next() noexcept {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9, t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) noexcept { return lo + (hi - lo) * double(next() >> 11) * 0x1.0p-53; }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }
  std::array<std::uint64_t, 4> s_{};
};

/// One learning-task environment on the closed loop (the file's header): reset() starts an episode, step()
/// applies one action for control_ticks ticks.
class TaskEnv {
 public:
  /// The closed loop it steps.
  using Robot = robot::MobileManipulator<double>;
  static constexpr std::size_t kActionSize = 6;  ///< numbers in an action
  static constexpr std::size_t kMaxObservation = 19;  ///< the largest observation (the paper task's)

  /// Validates the options and the scenario and builds the environment; the first error otherwise. Call
  /// seed() and reset() before step().
  [[nodiscard]] static Expected<TaskEnv> create(const robot::Scenario& s, const TaskOptions& o) noexcept {
    if (auto e = o.validate()) return *e;
    auto r = Robot::create(s);
    if (!r) return r.error();
    auto base = control::BaseController<double>::create(s.robot.base, s.waypoints);
    if (!base) return base.error();
    TaskEnv env(s, o, std::move(r).value(), base.value());
    return Expected<TaskEnv>(std::move(env));
  }

  /// The number of observation values for the task (13 reach, 12 goto, 19 paper).
  [[nodiscard]] std::size_t observation_size() const noexcept {
    switch (options_.task) {
      case Task::kReach: return 13;
      case Task::kGoTo: return 12;
      case Task::kPaper: return 19;
    }
    return 0;
  }
  /// Bounds of each observation entry (what Gymnasium's Box declares): physical limits with a
  /// wide margin (angles within two turns, the base within 1 km, the tool within 1 m).
  void observation_bounds(float* low, float* high) const noexcept {
    constexpr float kTwoPi = 2.0f * std::numbers::pi_v<float>;
    std::size_t i = 0;
    const auto put = [&](float bound) { low[i] = -bound, high[i] = bound, ++i; };
    const auto arm = [&] {
      for (int j = 0; j < robot::kServos; ++j) put(kTwoPi);
      for (int k = 0; k < 3; ++k) put(1.0f);
      for (int k = 0; k < 3; ++k) put(2.0f);
    };
    switch (options_.task) {
      case Task::kReach:
        arm();
        for (int k = 0; k < 3; ++k) put(1.0f);
        break;
      case Task::kGoTo:
        put(1000.0f), put(1000.0f), put(1.0f), put(1.0f), put(10.0f), put(100.0f), put(1000.0f), put(1000.0f);
        put(2000.0f), put(2000.0f), put(1.0f), put(1.0f);
        break;
      case Task::kPaper:
        put(1000.0f), put(1000.0f), put(1.0f), put(1.0f), put(1000.0f), put(1000.0f), put(2000.0f), put(2000.0f);
        arm();
        low[i] = 0.0f, high[i] = 1.0f, ++i;
        break;
    }
  }
  /// Actions per episode before truncation.
  [[nodiscard]] std::int64_t max_steps() const noexcept { return max_steps_; }
  /// Simulated time one action is held [s].
  [[nodiscard]] double control_period_s() const noexcept { return double(options_.control_ticks) * robot_.dt(); }
  /// Reseeds the episode generator (the same seed gives the same episodes).
  void seed(std::uint64_t seed) noexcept { random_.seed(seed); }

  /// A new episode (the robot back at the start, a new goal from the generator); writes the
  /// first observation.
  void reset(float* observation) noexcept {
    robot_.reset();
    waypoints_ = waypoints_initial_;
    steps_ = 0;
    target_index_ = 0;
    phase_arm_ = false;
    auto& c = robot_.command();
    c = robot::Command<double>{};
    c.level = options_.level;
    // The neutral action holds the robot: zero wheel action, the arm at home.
    const auto home = robot_.controller().home_joints();
    c.servo_command = {robot_.plant().servo_command_for(0, home[0]), robot_.plant().servo_command_for(1, home[1]),
                       robot_.plant().servo_command_for(2, home[2]), robot_.plant().servo_command_for(3, home[3])};
    c.joint_reference = home;
    c.tool_point = home_tool_;
    c.gripper = {home[3]};
    if (options_.task == Task::kReach) goal_ = sample_reachable();
    if (options_.task == Task::kGoTo) {
      const double r = options_.goal_radius_m * std::sqrt(random_.uniform(0.0, 1.0));
      const double phi = random_.uniform(-std::numbers::pi, std::numbers::pi);
      const auto start = waypoints_initial_.waypoint(0);
      goal_ = {start[0] + r * std::cos(phi), start[1] + r * std::sin(phi),
               random_.uniform(-std::numbers::pi, std::numbers::pi)};
    }
    if (options_.task == Task::kPaper) goal_ = arm_target(0);
    robot_.step();  // one tick holding still, so that the first observation is a measurement
    observe(observation);
  }

  /// What one step() returns.
  struct Outcome {
    double reward = 0.0;  ///< the step's reward (a time integral over the control period)
    bool terminated = false;  ///< the episode ended by the task (arrived, every target reached)
    bool truncated = false;  ///< the episode hit max_steps
  };

  /// One action (kActionSize values in [-1, 1], checked by the caller) held for control_ticks.
  Outcome step(const double* action, float* observation) noexcept {
    apply(action);
    const double dt = robot_.dt();
    Outcome out;
    for (std::int64_t k = 0; k < options_.control_ticks; ++k) {
      const auto& r = robot_.step();
      out.reward -= cost(r) * dt;
      if (progress(r, out)) break;
    }
    ++steps_;
    out.truncated = !out.terminated && steps_ >= max_steps_;
    observe(observation);
    return out;
  }

  /// The closed loop being stepped.
  [[nodiscard]] const Robot& robot() const noexcept { return robot_; }
  /// The goal: reach/paper a tool point in the arm frame, goto (x, y, heading).
  [[nodiscard]] const std::array<double, 3>& goal() const noexcept { return goal_; }
  /// Actions taken in this episode.
  [[nodiscard]] std::int64_t steps() const noexcept { return steps_; }
  /// The options it was built with.
  [[nodiscard]] const TaskOptions& options() const noexcept { return options_; }
  /// The arm's home tool point in the arm frame [m] (the task level's zero action).
  [[nodiscard]] const std::array<double, 3>& home_tool() const noexcept { return home_tool_; }

 private:
  TaskEnv(const robot::Scenario& s, const TaskOptions& o, Robot&& r, const control::BaseController<double>& base)
      : options_(o), robot_(std::move(r)), waypoints_(base), waypoints_initial_(base), scenario_targets_(s.arm_targets) {
    const auto& a = s.robot.arm;
    for (int j = 0; j < 3; ++j) {
      servo_lo_[j] = a.servo_min[std::size_t(j)];
      servo_hi_[j] = a.servo_max[std::size_t(j)];
    }
    servo_lo_[3] = 0.0;
    servo_hi_[3] = o.gripper_max_rad;
    const auto& h = robot_.controller().home();
    const auto tool = robot_.controller().arm().forward_joint(h.theta1, h.theta2, h.theta3_0);
    home_tool_ = {tool.x(), tool.y(), tool.z()};
    const double period = double(o.control_ticks) * s.robot.plant.dt;
    const double seconds = o.task == Task::kReach ? 2.0 : o.task == Task::kGoTo ? 10.0 : s.duration_s;
    max_steps_ = o.max_steps > 0 ? o.max_steps : std::max<std::int64_t>(1, std::llround(seconds / period));
  }

  static double scaled(double a, double lo, double hi) noexcept { return lo + 0.5 * (a + 1.0) * (hi - lo); }

  void apply(const double* a) noexcept {
    auto& c = robot_.command();
    switch (options_.level) {
      case robot::CommandLevel::kPlantInputs:
        c.wheel_voltage = {a[0] * options_.max_voltage_v, a[1] * options_.max_voltage_v};
        for (int j = 0; j < robot::kServos; ++j)
          c.servo_command[j] = robot_.plant().servo_command_for(j, scaled(a[2 + j], servo_lo_[j], servo_hi_[j]));
        break;
      case robot::CommandLevel::kSetpoints:
        c.wheel_reference = {a[0] * options_.max_wheel_speed_rad_s, a[1] * options_.max_wheel_speed_rad_s};
        for (int j = 0; j < robot::kServos; ++j) c.joint_reference[j] = scaled(a[2 + j], servo_lo_[j], servo_hi_[j]);
        break;
      case robot::CommandLevel::kTask:
        c.twist = {a[0] * options_.max_speed_m_s, a[1] * options_.max_turn_rad_s};
        for (int i = 0; i < 3; ++i) c.tool_point[i] = home_tool_[i] + a[2 + i] * options_.tool_range_m;
        c.gripper = {scaled(a[5], servo_lo_[3], servo_hi_[3])};
        break;
      case robot::CommandLevel::kScenario: break;
    }
  }

  [[nodiscard]] std::array<double, 3> arm_target(std::size_t i) const noexcept {
    if (scenario_targets_.size() == 0) return {0.0, 0.0, 0.0};
    const auto& t = scenario_targets_[std::min(i, scenario_targets_.size() - 1)];
    return {t.x, t.y, t.z};
  }

  /// A tool point the IK reaches: servo angles drawn over the middle half of their ranges, kept
  /// when the four-bar closes and the IK returns them.
  std::array<double, 3> sample_reachable() noexcept {
    const auto& arm = robot_.controller().arm();
    for (int attempt = 0; attempt < 1000; ++attempt) {
      double q[3];
      for (int j = 0; j < 3; ++j) {
        const double mid = 0.5 * (servo_lo_[j] + servo_hi_[j]), half = 0.25 * (servo_hi_[j] - servo_lo_[j]);
        q[j] = random_.uniform(mid - half, mid + half);
      }
      const auto p = arm.forward(q[0], q[1], q[2]);
      if (p && arm.inverse(p.value())) return {p.value().x(), p.value().y(), p.value().z()};
    }
    const auto& t = robot_.last().tool_arm;  // home, always reachable
    return {t[0], t[1], t[2]};
  }

  static double distance3(const std::array<double, 3>& a, const std::array<double, 3>& b) noexcept {
    return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
  }
  double tool_distance(const Robot::Record& r) const noexcept { return distance3(r.tool_arm, goal_); }
  double base_distance(const Robot::Record& r, double x, double y) const noexcept {
    return std::hypot(x - r.pose[0], y - r.pose[1]);
  }

  /// The integrand of the reward for the tick's record.
  double cost(const Robot::Record& r) const noexcept {
    switch (options_.task) {
      case Task::kReach: return 100.0 * tool_distance(r);
      case Task::kGoTo:
        return base_distance(r, goal_[0], goal_[1]) +
               0.1 * std::abs(kinematics::wrap_angle(goal_[2] - r.pose[2]));
      case Task::kPaper: {
        if (phase_arm_) return 100.0 * tool_distance(r);
        const auto w = waypoints_.waypoint(waypoints_.waypoint_index());
        return base_distance(r, w[0], w[1]);
      }
    }
    return 0.0;
  }

  /// Goal logic after each tick; true when the episode terminated.
  bool progress(const Robot::Record& r, Outcome& out) noexcept {
    if (options_.task == Task::kGoTo && base_distance(r, goal_[0], goal_[1]) < 0.05 &&
        std::abs(kinematics::wrap_angle(goal_[2] - r.pose[2])) < 0.1) {
      out.reward += 10.0;
      out.terminated = true;
    }
    if (options_.task == Task::kPaper) {
      if (!phase_arm_) {
        waypoints_.advance(kinematics::Pose<double>::at(r.pose[0], r.pose[1], r.pose[2]));
        phase_arm_ = waypoints_.arrived();
      } else if (tool_distance(r) < 0.002) {
        out.reward += 1.0;
        if (++target_index_ >= scenario_targets_.size()) out.terminated = true;
        goal_ = arm_target(target_index_);
      }
    }
    return out.terminated;
  }

  void observe(float* o) const noexcept {
    const auto& r = robot_.last();
    const auto put = [&o](double v) { *o++ = static_cast<float>(v); };
    const auto arm = [&] {
      for (int j = 0; j < robot::kServos; ++j) put(r.joint_angle[j]);
      for (int i = 0; i < 3; ++i) put(r.tool_arm[i]);
      for (int i = 0; i < 3; ++i) put(goal_[i] - r.tool_arm[i]);
    };
    const double c = std::cos(r.pose[2]), s = std::sin(r.pose[2]);
    const auto in_body = [&](double x, double y) {
      const double dx = x - r.pose[0], dy = y - r.pose[1];
      put(c * dx + s * dy);
      put(-s * dx + c * dy);
    };
    switch (options_.task) {
      case Task::kReach:
        arm();
        for (int i = 0; i < 3; ++i) put(goal_[i]);
        break;
      case Task::kGoTo:
        put(r.pose[0]), put(r.pose[1]), put(c), put(s);
        put(r.twist[0]), put(r.twist[1]), put(r.wheel_speed[0]), put(r.wheel_speed[1]);
        in_body(goal_[0], goal_[1]);
        put(std::cos(goal_[2] - r.pose[2])), put(std::sin(goal_[2] - r.pose[2]));
        break;
      case Task::kPaper: {
        put(r.pose[0]), put(r.pose[1]), put(c), put(s), put(r.wheel_speed[0]), put(r.wheel_speed[1]);
        const auto w = waypoints_.waypoint(waypoints_.waypoint_index());
        in_body(w[0], w[1]);
        arm();
        put(phase_arm_ ? 1.0 : 0.0);
        break;
      }
    }
  }

  TaskOptions options_;
  Robot robot_;
  control::BaseController<double> waypoints_;
  control::BaseController<double> waypoints_initial_;
  StaticVector<robot::ArmTarget, robot::kMaxArmTargets> scenario_targets_;
  Random random_;
  std::array<double, robot::kServos> servo_lo_{}, servo_hi_{};
  std::array<double, 3> home_tool_{};
  std::int64_t max_steps_ = 1;
  std::int64_t steps_ = 0;
  std::size_t target_index_ = 0;
  bool phase_arm_ = false;
  std::array<double, 3> goal_{};
};

/// N environments in one call, split over worker threads, with next-step autoreset (Gymnasium
/// 1.x's default): after an episode ends, the next step() of that environment resets it and
/// returns the first observation with reward 0 and both flags false, ignoring its action.
class TaskBatch {
 public:
  /// `count` environments (1 .. 2^20) of the same scenario and options; `autoreset` selects next-step
  /// autoreset. The first error otherwise.
  [[nodiscard]] static Expected<TaskBatch> create(const robot::Scenario& s, const TaskOptions& o, std::size_t count,
                                                  bool autoreset) {
    if (count == 0 || count > (std::size_t{1} << 20))
      return Error{ErrorCode::kOutOfRange, "num_envs", double(count), 1.0, double(std::size_t{1} << 20)};
    auto first = TaskEnv::create(s, o);
    if (!first) return first.error();
    TaskBatch b;
    b.envs_.assign(count, first.value());
    b.observation_size_ = b.envs_[0].observation_size();
    b.observations_.assign(count * b.observation_size_, 0.0f);
    b.rewards_.assign(count, 0.0);
    b.terminated_.assign(count, 0);
    b.truncated_.assign(count, 0);
    b.pending_reset_.assign(count, 0);
    b.autoreset_ = autoreset;
    return Expected<TaskBatch>(std::move(b));
  }

  /// The number of environments.
  [[nodiscard]] std::size_t size() const noexcept { return envs_.size(); }
  /// Observation values per environment.
  [[nodiscard]] std::size_t observation_size() const noexcept { return observation_size_; }
  /// Reseeds environment `i`.
  void seed(std::size_t i, std::uint64_t seed) noexcept { envs_[i].seed(seed); }
  /// Starts a new episode in environment `i` and writes its first observation.
  void reset(std::size_t i) noexcept {
    envs_[i].reset(observations_.data() + i * observation_size_);
    rewards_[i] = 0.0;
    terminated_[i] = truncated_[i] = 0;
    pending_reset_[i] = 0;
  }
  /// Steps every environment with its row of `actions` (size() x kActionSize), on `threads`
  /// threads (0: one per core, at most one per 8 environments).
  void step(const double* actions, unsigned threads) {
    const std::size_t n = envs_.size();
    const auto one = [&](std::size_t i) {
      if (autoreset_ && pending_reset_[i]) {
        reset(i);
        return;
      }
      const auto out = envs_[i].step(actions + i * TaskEnv::kActionSize, observations_.data() + i * observation_size_);
      rewards_[i] = out.reward;
      terminated_[i] = out.terminated;
      truncated_[i] = out.truncated;
      pending_reset_[i] = out.terminated || out.truncated;
    };
    const unsigned hardware = std::max(1u, std::thread::hardware_concurrency());
    const std::size_t count = std::max<std::size_t>(
        1, std::min<std::size_t>({threads ? threads : hardware, (n + 7) / 8, n}));
    if (count == 1) {
      for (std::size_t i = 0; i < n; ++i) one(i);
      return;
    }
    std::vector<std::thread> pool;
    pool.reserve(count - 1);
    const auto chunk = [&](std::size_t t) {
      for (std::size_t i = t * n / count; i < (t + 1) * n / count; ++i) one(i);
    };
    for (std::size_t t = 1; t < count; ++t) pool.emplace_back(chunk, t);
    chunk(0);
    for (auto& t : pool) t.join();
  }

  /// Environment `i`.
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
  TaskBatch() = default;
  std::vector<TaskEnv> envs_;
  std::size_t observation_size_ = 0;
  std::vector<float> observations_;
  std::vector<double> rewards_;
  std::vector<std::uint8_t> terminated_, truncated_, pending_reset_;
  bool autoreset_ = true;
};

}  // namespace mobarm::host
