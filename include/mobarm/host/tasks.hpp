// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Learning tasks on the closed loop (host only; what mobarm.gym's environments step):
//
//   reach   the base parked, the tool to a random reachable point in the arm frame
//   goto    the base to a random pose (x, y, heading) within goal_radius_m of the start
//   paper   the paper's task: through the scenario's waypoints, then the arm targets in order
//   path    the base parked, the tool along a time-scaled arm path (control/arm_path.hpp) from
//           home: the scenario's arm_path if it has one, else a random reachable line each episode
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
// terminating after the last; path -∫ distance [cm] from the path's time-indexed reference point,
// terminating once the path has ended with the tool within 2 mm of its end.  Episodes are
// truncated after max_steps actions.
//
// Every episode's randomness comes from the environment's own generator (xoshiro256**, seeded by
// seed(): the same seed gives bit-identical episodes on every platform).  TaskBatch steps N
// environments on worker threads with Gymnasium's next-step autoreset.
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <memory>
#include <numbers>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "mobarm/core/error.hpp"
#include "mobarm/host/engine.hpp"
#include "mobarm/host/parallel.hpp"
#include "mobarm/robot/batched_manipulator.hpp"
#include "mobarm/robot/command.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"

namespace mobarm::host {

/// The learning tasks (see the file's header).
enum class Task : std::uint8_t { kReach, kGoTo, kPaper, kPath };
/// The tasks' names, in Task's order.
inline constexpr std::array<std::string_view, 4> kTaskNames{"reach", "goto", "paper", "path"};

/// The task named `name` ("reach", "goto", "paper", "path"), or nothing.
[[nodiscard]] constexpr std::optional<Task> task_by_name(std::string_view name) noexcept {
  for (std::size_t i = 0; i < kTaskNames.size(); ++i)
    if (kTaskNames[i] == name) return static_cast<Task>(i);
  return std::nullopt;
}

/// What a learning task asks and how an action is read (see the file's header).
struct TaskOptions {
  Task task = Task::kReach;  ///< the task: reach, goto, paper or path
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
  /// The scenario's pushes (pushes[]) during episodes.  Off by default for every task: a push is
  /// a disturbance a study asks for, not something a task inherits from the scenario it runs on
  /// (the paper preset's 1 m push at 10 s would otherwise end every 10 s goto episode teleported).
  bool pushes = false;

  /// `s` as the task runs it: without its pushes unless `pushes` asks for them.
  [[nodiscard]] robot::Scenario scenario(const robot::Scenario& s) const {
    robot::Scenario out = s;
    if (!pushes) out.pushes.clear();
    return out;
  }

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

/// What one step() of an environment returns.
struct TaskOutcome {
  double reward = 0.0;      ///< the step's reward (a time integral over the control period)
  bool terminated = false;  ///< the episode ended by the task (arrived, every target reached)
  bool truncated = false;   ///< the episode hit max_steps
};

/// What a task reads of the robot at a tick: the fields of MobileManipulator's record (Signals)
/// that goals, rewards and observations use, with the record's names.  The record itself is one;
/// the batched engine fills this from its lanes.
struct TaskMeasurement {
  std::array<double, 4> pose{};                       ///< x, y [m], theta, heading [rad]
  std::array<double, 2> twist{};                      ///< v [m/s], omega [rad/s]
  std::array<double, 2> wheel_speed{};                ///< right, left [rad/s]
  std::array<double, robot::kServos> joint_angle{};   ///< measured servo angles [rad]
  std::array<double, 3> tool_arm{};                   ///< the tool point in the arm frame [m]
};

/// One environment's task, without its robot: the goal, the episode's counters and generator, how
/// an action becomes a command, the reward's integrand, the goal logic and the observation.
/// TaskEnv runs it on a MobileManipulator, TaskBatch's batched engine on lanes of a BatchedManipulator;
/// both hand it the tick's measurement (anything with TaskMeasurement's fields).
class TaskEpisode {
 public:
  static constexpr std::size_t kActionSize = 6;       ///< numbers in an action
  static constexpr std::size_t kMaxObservation = 19;  ///< the largest observation (the paper task's)

  /// The task of options `o` on scenario `s` driven by `controller` (its arm and home pose); the
  /// path task's path from home, when the scenario has one, is checked here (the first error otherwise).
  [[nodiscard]] static Expected<TaskEpisode> create(const robot::Scenario& s, const TaskOptions& o,
                                                    const robot::RobotController<double>& controller,
                                                    const control::BaseController<double>& base) noexcept {
    TaskEpisode episode(s, o, controller, base);
    if (o.task == Task::kPath && !s.arm_path.empty()) {
      auto path = control::ArmPath<double>::create(s.arm_path, s.robot.path, controller.arm(), controller.home(),
                                                   s.robot.gripper_home_rad, s.robot.gripper);
      if (!path) return path.error();
      episode.path_ = path.value();
      episode.fixed_path_ = true;
      episode.max_steps_ = o.max_steps > 0 ? o.max_steps : episode.steps_for(episode.path_.duration() + 1.0);
    }
    return episode;
  }

 private:
  TaskEpisode(const robot::Scenario& s, const TaskOptions& o, const robot::RobotController<double>& controller,
              const control::BaseController<double>& base) noexcept
      : options_(o), arm_(controller.arm()), waypoints_(base), waypoints_initial_(base),
        scenario_targets_(s.arm_targets), home_joints_(controller.home_joints()), home_angles_(controller.home()),
        path_limits_(s.robot.path), gripper_(s.robot.gripper), dt_(s.robot.plant.dt) {
    const auto& a = s.robot.arm;
    for (int j = 0; j < 3; ++j) {
      servo_lo_[j] = a.servo_min[std::size_t(j)];
      servo_hi_[j] = a.servo_max[std::size_t(j)];
    }
    servo_lo_[3] = 0.0;
    servo_hi_[3] = o.gripper_max_rad;
    const auto& h = controller.home();
    const auto tool = arm_.forward_joint(h.theta1, h.theta2, h.theta3_0);
    home_tool_ = {tool.x(), tool.y(), tool.z()};
    const double seconds = o.task == Task::kReach  ? 2.0
                           : o.task == Task::kGoTo ? 10.0
                           : o.task == Task::kPath ? kRandomPathSeconds
                                                   : s.duration_s;
    max_steps_ = o.max_steps > 0 ? o.max_steps : steps_for(seconds);
  }

 public:

  /// The number of observation values for the task (13 reach, 12 goto, 19 paper, 14 path).
  [[nodiscard]] std::size_t observation_size() const noexcept {
    switch (options_.task) {
      case Task::kReach: return 13;
      case Task::kGoTo: return 12;
      case Task::kPaper: return 19;
      case Task::kPath: return 14;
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
      case Task::kPath:
        arm();
        for (int k = 0; k < 3; ++k) put(2.0f);
        low[i] = 0.0f, high[i] = 1.0f, ++i;
        break;
    }
  }
  /// Actions per episode before truncation.
  [[nodiscard]] std::int64_t max_steps() const noexcept { return max_steps_; }
  /// Simulated time one action is held [s].
  [[nodiscard]] double control_period_s() const noexcept { return double(options_.control_ticks) * dt_; }
  /// Reseeds the episode generator (the same seed gives the same episodes).
  void seed(std::uint64_t seed) noexcept { random_.seed(seed); }
  /// Whether the task reads the tool point (reach, paper, path): the goto task never does.
  [[nodiscard]] bool uses_tool() const noexcept { return options_.task != Task::kGoTo; }

  /// A new episode: counters cleared, the neutral command in `c` (zero wheel action, the arm held
  /// at home; `hold(j, angle)` is the steady servo command of that angle), a new goal.
  template <class Hold>
  void begin(robot::Command<double>& c, Hold&& hold) noexcept {
    waypoints_ = waypoints_initial_;
    steps_ = 0;
    target_index_ = 0;
    phase_arm_ = false;
    c = robot::Command<double>{};
    c.level = options_.level;
    const auto& home = home_joints_;
    c.servo_command = {hold(0, home[0]), hold(1, home[1]), hold(2, home[2]), hold(3, home[3])};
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
    if (options_.task == Task::kPath) {
      if (!fixed_path_) path_ = random_path();
      path_ticks_ = 0;
      goal_ = reference(0);
    }
  }

  /// Action `a` (kActionSize values in [-1, 1], checked by the caller) as the command level's
  /// values in `c`; `hold(j, angle)` as in begin().
  template <class Hold>
  void command(const double* a, robot::Command<double>& c, Hold&& hold) const noexcept {
    c.level = options_.level;
    switch (options_.level) {
      case robot::CommandLevel::kPlantInputs:
        c.wheel_voltage = {a[0] * options_.max_voltage_v, a[1] * options_.max_voltage_v};
        for (int j = 0; j < robot::kServos; ++j) c.servo_command[j] = hold(j, scaled(a[2 + j], servo_lo_[j], servo_hi_[j]));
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

  /// The integrand of the reward for the tick's measurement.
  template <class M>
  [[nodiscard]] double cost(const M& r) const noexcept {
    switch (options_.task) {
      case Task::kReach: return 100.0 * tool_distance(r);
      case Task::kGoTo:
        return base_distance(r, goal_[0], goal_[1]) + 0.1 * std::abs(kinematics::wrap_angle(goal_[2] - r.pose[2]));
      case Task::kPaper: {
        if (phase_arm_) return 100.0 * tool_distance(r);
        const auto w = waypoints_.waypoint(waypoints_.waypoint_index());
        return base_distance(r, w[0], w[1]);
      }
      case Task::kPath: return 100.0 * tool_distance(r);
    }
    return 0.0;
  }

  /// One tick of the control period: the reward's integral and the goal logic; true when the
  /// episode terminated.
  template <class M>
  bool tick(const M& r, TaskOutcome& out) noexcept {
    if (options_.task == Task::kPath) goal_ = reference(++path_ticks_);
    out.reward -= cost(r) * dt_;
    if (options_.task == Task::kPath && double(path_ticks_) * dt_ >= path_.duration() && tool_distance(r) < 0.002) {
      out.reward += 1.0;
      out.terminated = true;
    }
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

  /// The end of a step: one more action counted, truncation decided.
  void finish(TaskOutcome& out) noexcept {
    ++steps_;
    out.truncated = !out.terminated && steps_ >= max_steps_;
  }

  /// The observation of measurement `r` and the goal (observation_size() floats into `o`).
  template <class M>
  void observe(const M& r, float* o) const noexcept {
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
      case Task::kPath: {
        arm();
        // Where the reference will be one control period on, from the tool: the path is known,
        // so a policy may lead it as the controller's preview does.
        const auto ahead = reference(path_ticks_ + std::uint64_t(options_.control_ticks));
        for (int i = 0; i < 3; ++i) put(ahead[i] - r.tool_arm[i]);
        const double duration = path_.duration();
        put(duration > 0.0 ? std::min(1.0, double(path_ticks_) * dt_ / duration) : 1.0);
        break;
      }
    }
  }

  /// The path task's path this episode (empty for the other tasks).
  [[nodiscard]] const control::ArmPath<double>& path() const noexcept { return path_; }
  /// The goal: reach/paper/path a tool point in the arm frame (path: the reference now), goto (x, y, heading).
  [[nodiscard]] const std::array<double, 3>& goal() const noexcept { return goal_; }
  /// Actions taken in this episode.
  [[nodiscard]] std::int64_t steps() const noexcept { return steps_; }
  /// The options it was built with.
  [[nodiscard]] const TaskOptions& options() const noexcept { return options_; }
  /// The arm's home tool point in the arm frame [m] (the task level's zero action).
  [[nodiscard]] const std::array<double, 3>& home_tool() const noexcept { return home_tool_; }

 private:
  /// Truncation of the path task's random lines [s]: the longest (80 mm) takes under 3 s.
  static constexpr double kRandomPathSeconds = 6.0;

  static double scaled(double a, double lo, double hi) noexcept { return lo + 0.5 * (a + 1.0) * (hi - lo); }

  [[nodiscard]] std::int64_t steps_for(double seconds) const noexcept {
    const double period = double(options_.control_ticks) * dt_;
    return std::max<std::int64_t>(1, std::llround(seconds / period));
  }

  /// The path's tool point `ticks` ticks after the episode started.
  [[nodiscard]] std::array<double, 3> reference(std::uint64_t ticks) const noexcept {
    const auto p = path_.at(double(ticks) * dt_, arm_).tool;
    return {p.x(), p.y(), p.z()};
  }

  /// A straight line from home to a reachable point 20 to 80 mm away, every point of it in reach
  /// (ArmPath's checks); a dwell at home after 1000 misses.
  control::ArmPath<double> random_path() noexcept {
    for (int attempt = 0; attempt < 1000; ++attempt) {
      const auto end = sample_reachable();
      const double d = distance3(end, home_tool_);
      if (!(d >= 0.02 && d <= 0.08)) continue;
      control::PathSegment line{control::PathSegmentKind::kLine, {end[0], end[1], end[2]}};
      auto path = control::ArmPath<double>::create(control::PathSegments{line}, path_limits_, arm_, home_angles_,
                                                   home_joints_[3], gripper_);
      if (path) return path.value();
    }
    control::PathSegment dwell{control::PathSegmentKind::kDwell, {1.0}};
    return control::ArmPath<double>::create(control::PathSegments{dwell}, path_limits_, arm_, home_angles_,
                                            home_joints_[3], gripper_)
        .value();
  }

  [[nodiscard]] std::array<double, 3> arm_target(std::size_t i) const noexcept {
    if (scenario_targets_.size() == 0) return {0.0, 0.0, 0.0};
    const auto& t = scenario_targets_[std::min(i, scenario_targets_.size() - 1)];
    return {t.x, t.y, t.z};
  }

  /// A tool point the IK reaches: servo angles drawn over the middle half of their ranges, kept
  /// when the four-bar closes and the IK returns them; home (always reachable) after 1000 misses.
  std::array<double, 3> sample_reachable() noexcept {
    for (int attempt = 0; attempt < 1000; ++attempt) {
      double q[3];
      for (int j = 0; j < 3; ++j) {
        const double mid = 0.5 * (servo_lo_[j] + servo_hi_[j]), half = 0.25 * (servo_hi_[j] - servo_lo_[j]);
        q[j] = random_.uniform(mid - half, mid + half);
      }
      const auto p = arm_.forward(q[0], q[1], q[2]);
      if (p && arm_.inverse(p.value())) return {p.value().x(), p.value().y(), p.value().z()};
    }
    return home_tool_;
  }

  static double distance3(const std::array<double, 3>& a, const std::array<double, 3>& b) noexcept {
    return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
  }
  template <class M>
  double tool_distance(const M& r) const noexcept {
    return distance3(r.tool_arm, goal_);
  }
  template <class M>
  static double base_distance(const M& r, double x, double y) noexcept {
    return std::hypot(x - r.pose[0], y - r.pose[1]);
  }

  TaskOptions options_;
  kinematics::ArmKinematics<double> arm_;
  control::BaseController<double> waypoints_;
  control::BaseController<double> waypoints_initial_;
  StaticVector<robot::ArmTarget, robot::kMaxArmTargets> scenario_targets_;
  std::array<double, robot::kServos> home_joints_{};
  kinematics::ArmAngles<double> home_angles_{};
  control::PathParameters path_limits_{};
  kinematics::GripperParameters gripper_{};
  double dt_ = 0;
  Random random_;
  std::array<double, robot::kServos> servo_lo_{}, servo_hi_{};
  std::array<double, 3> home_tool_{};
  std::int64_t max_steps_ = 1;
  std::int64_t steps_ = 0;
  std::size_t target_index_ = 0;
  bool phase_arm_ = false;
  std::array<double, 3> goal_{};
  control::ArmPath<double> path_{};
  bool fixed_path_ = false;
  std::uint64_t path_ticks_ = 0;
};

/// One learning-task environment on the closed loop (the file's header): reset() starts an episode, step()
/// applies one action for control_ticks ticks.
class TaskEnv {
 public:
  /// The closed loop it steps.
  using Robot = robot::MobileManipulator<double>;
  /// What step() returns.
  using Outcome = TaskOutcome;
  static constexpr std::size_t kActionSize = TaskEpisode::kActionSize;        ///< numbers in an action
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
      SignalField{"pose", "m, m, rad, rad", "x, y, heading wrapped to (-pi, pi], heading continuous, the last tick",
                  {"x", "y", "theta", "heading"}, &S::pose},
      SignalField{"joint_angle", "rad", "measured servo angles theta1, theta2, theta3, gripper",
                  {"theta1", "theta2", "theta3", "gripper"}, &S::joint_angle},
      SignalField{"tool_arm", "m", "tool point in the arm frame", {"x", "y", "z"}, &S::tool_arm},
      SignalField{"tool_world", "m", "tool point in the world frame", {"x", "y", "z"}, &S::tool_world},
      SignalField{"elbow", "rad", "theta3_0 measured (12F)", {"elbow"}, &S::elbow},
      SignalField{"goal", "m", "the task's goal (a point on the floor or in the arm frame)", {"x", "y", "z"},
                  &S::goal},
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
    if (engine_ == TaskEngine::kExact) envs_[i].seed(seed);
    else episodes_[i].seed(seed);
  }
  /// Starts a new episode in environment `i` and writes its first observation.
  void reset(std::size_t i) noexcept {
    if (engine_ == TaskEngine::kExact) envs_[i].reset(observations_.data() + i * observation_size_);
    else restart(i);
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
      parallel_for(blocks_.size(), 1, threads, halt, [&](std::size_t k, unsigned w) { step_block(k, actions, halt, w); });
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
      m.tool_arm = b.robot.tool_point(lane);
    }
    const auto world = kinematics::tool_in_world(kinematics::Pose<double>::at(m.pose[0], m.pose[1], m.pose[2]),
                                                 mount_, Eigen::Vector3d(m.tool_arm[0], m.tool_arm[1], m.tool_arm[2]));
    out.pose = m.pose, out.joint_angle = m.joint_angle, out.tool_arm = m.tool_arm;
    out.tool_world = {world.x(), world.y(), world.z()};
    out.elbow = b.robot.elbow(lane);  // theta3_0 of the angles the tool point is from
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
    const auto o = b.robot.measurement(lane);
    m.pose = {o.pose.x, o.pose.y, o.pose.theta, o.pose.heading};
    m.twist = {o.twist.v, o.twist.omega};
    m.wheel_speed = {o.wheel_speed_right, o.wheel_speed_left};
    m.joint_angle = o.joint_angle;
    m.tool_arm = b.robot.tool_point(lane);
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
      if (setpoints) b.robot.step(b.setpoints);
      else b.robot.step(b.inputs);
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
  std::vector<TaskEnv> envs_;  // kExact: one per environment; kBatched: the prototype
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
