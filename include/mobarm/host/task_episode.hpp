// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The learning tasks' episodes, without their robot (host only; what mobarm.gym's environments step):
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
// seed(): the same seed gives bit-identical episodes on every platform).  TaskEnv (host/task_env.hpp)
// runs an episode on one robot; TaskBatch (host/tasks.hpp) steps N environments on worker threads
// with Gymnasium's next-step autoreset.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>

#include "mobarm/control/arm_path.hpp"
#include "mobarm/control/base_controller.hpp"
#include "mobarm/core/error.hpp"
#include "mobarm/core/random.hpp"
#include "mobarm/core/static_vector.hpp"
#include "mobarm/host/task_options.hpp"
#include "mobarm/robot/command.hpp"
#include "mobarm/robot/robot_controller.hpp"
#include "mobarm/robot/scenario.hpp"

namespace mobarm::host {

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
      : options_(o),
        arm_(controller.arm()),
        waypoints_(base),
        waypoints_initial_(base),
        scenario_targets_(s.arm_targets),
        home_joints_(controller.home_joints()),
        home_angles_(controller.home()),
        path_limits_(s.robot.path),
        gripper_(s.robot.gripper),
        dt_(s.robot.plant.dt) {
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
        for (int j = 0; j < robot::kServos; ++j)
          c.servo_command[j] = hold(j, scaled(a[2 + j], servo_lo_[j], servo_hi_[j]));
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

}  // namespace mobarm::host
