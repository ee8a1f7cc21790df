// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The plant's end of the link (hil/protocol.hpp): the robot's plant, pushes and sensors in the
// simulator, its controller elsewhere (a board on a serial port, the emulated Cortex-M4F, or in
// the same process through LoopbackPort), exchanging a sensor and an actuator frame every tick.
//
//   lockstep    the plant waits for the answer to each tick's sensor frame: the run is
//               deterministic however slow the controller or the line.  A frame whose answer does
//               not come within retry_s is sent again (same sequence number; the controller
//               answers it again without stepping twice).
//   wall_clock  the plant is paced by the Pacer (host/realtime.hpp) at its tick; whatever answer
//               arrived by a tick's deadline is applied, the newest first: an answer to an older
//               tick counts as late, a tick with no new answer holds the last command (counted).
//
// Either way a controller silent for timeout_s (no good actuator frame) brings the plant to its
// safe state, latched for the rest of the run: no wheel voltage, every servo held at the angle it
// had, kFaultControllerSilent in the record; one more sensor frame goes out, flagged
// kSensorSafeStop, and no other (a controller that reads nothing must not stall the plant).
// A line that fails (a write or read error: the port disappeared) ends the run; the records so
// far are the caller's.  The handshake refuses a peer of another version or tick, naming both.
//
// Host only (POSIX time).  The step path allocates nothing; the statistics' text is built at the end.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>

#include <time.h>

#include "mobarm/hil/protocol.hpp"
#include "mobarm/host/hil_run.hpp"
#include "mobarm/host/realtime.hpp"
#include "mobarm/robot/encoder.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/push_schedule.hpp"
#include "mobarm/robot/robot_controller.hpp"
#include "mobarm/robot/signals.hpp"
#include "mobarm/robot/tool_point.hpp"

namespace mobarm::host {

/// What the simulator needs of a line: whole frames written (false: the line is gone), and bytes
/// read within a timeout (0: none came; negative: the line is gone).
template <class P>
concept HilLine = requires(P line, const std::uint8_t* data, std::uint8_t* buffer, std::size_t n, std::int64_t ns) {
  { line.write(data, n) }
  noexcept->std::same_as<bool>;
  { line.read(buffer, n, ns) }
  noexcept->std::same_as<std::ptrdiff_t>;
};

/// The plant's end of the link (see the file's header).
class HilSimulator {
 public:
  /// The per-tick record.
  using Record = robot::Signals<double>;
  /// The plant it steps.
  using Plant = robot::RobotPlant<double>;

  /// Validates the scenario and builds the plant at rest in its initial pose.
  [[nodiscard]] static Expected<HilSimulator> create(const robot::Scenario& s) noexcept {
    auto plant = Plant::create(robot::MobileManipulator<double>::plant_parameters(s));
    if (!plant) return plant.error();
    // The controller's geometry (its home pose, the arm's kinematics for the tool point): built
    // here from the same scenario the controller is, and never stepped.
    auto reference = robot::RobotController<double>::create(s);
    if (!reference) return reference.error();
    auto pushes = robot::PushSchedule<double>::create(s.pushes, s.robot.plant.dt);
    if (!pushes) return pushes.error();
    auto encoder = robot::Encoder<double>::create(s.robot.sensors, s.robot.plant.dt);
    if (!encoder) return encoder.error();
    const double tick_ns = s.robot.plant.dt * 1e9;
    if (!(tick_ns >= 1.0 && tick_ns <= 4e9) || std::abs(tick_ns - std::round(tick_ns)) > 1e-6 * tick_ns)
      return Error{ErrorCode::kNotWhole, "dt", s.robot.plant.dt};
    return HilSimulator(s, std::move(plant).value(), std::move(reference).value(), pushes.value(), encoder.value(),
                        static_cast<std::uint32_t>(std::llround(tick_ns)));
  }

  /// The tick [s].
  [[nodiscard]] double dt() const noexcept { return dt_; }
  /// The tick [ns], as the hello carries it.
  [[nodiscard]] std::uint32_t tick_ns() const noexcept { return tick_ns_; }

  /// Runs `ticks` ticks over `line`, each tick's record to `sink(record)`; `stop()` is asked about
  /// every `check_every` ticks (true ends the run as interrupted).  Starts with the handshake.
  template <HilLine Line, class Sink, class Stop>
  HilStats run(Line& line, std::int64_t ticks, const HilOptions& options, Sink&& sink, Stop&& stop,
               std::int64_t check_every = 100) noexcept {
    HilStats st;
    const std::int64_t started = now_ns();
    if (ticks > std::int64_t(std::numeric_limits<std::uint32_t>::max())) {
      // The frames carry the tick in 32 bits (five days at 0.1 ms).
      st.end = HilEnd::kRefused;
      st.message = "ticks = " + std::to_string(ticks) + ": a run over the link is at most 2^32 - 1 ticks";
      return st;
    }
    reset();
    if (!handshake(line, options, st)) {
      st.wall_s = seconds_since(started);
      return st;
    }
    Pacer pacer(options.pacing);
    const bool paced = options.mode == HilMode::kWallClock;
    if (paced) pacer.start();
    std::int64_t last_heard = now_ns();
    const auto timeout_ns = static_cast<std::int64_t>(options.timeout_s * 1e9);
    const auto retry_ns = std::max<std::int64_t>(1, static_cast<std::int64_t>(options.retry_s * 1e9));
    bool lost = false;
    for (std::int64_t k = 0; k < ticks && !lost; ++k) {
      if (k % check_every == 0 && k > 0 && stop()) {
        st.end = HilEnd::kInterrupted;
        break;
      }
      pushes_.apply_due(k, [this](double dx, double dy) { plant_.push(dx, dy); });
      const auto& exact = plant_.outputs();
      const robot::PlantOutputs<double>& measured = encoder_feedback_ ? sensed(exact) : exact;
      const std::uint8_t flags =
          static_cast<std::uint8_t>((k == 0 ? hil::kSensorReset : 0) | (safe_ ? hil::kSensorSafeStop : 0));
      const hil::WireFrame frame =
          hil::encode_sensor(static_cast<std::uint32_t>(k), flags, counts(), measured, sequence_++);
      // In the safe state only the first frame goes out (flagged, for a controller that comes back
      // to read): a controller that reads nothing must not fill the line and stall the plant.
      if (!safe_ && !send(line, frame, st)) break;
      if (safe_ && !safe_announced_) {
        safe_announced_ = true;
        if (line.write(frame.bytes.data(), frame.size)) ++st.sent;
      }
      if (!safe_) {
        bool answered = false;
        if (paced) {
          // Whatever arrives by this tick's deadline; the newest answer wins.
          // At least one look, even when the tick is already late (catching up).
          std::int64_t left = 0;
          do {
            if (receive(line, std::max<std::int64_t>(0, left), k, st) < 0) {
              lost = true;
              break;
            }
            if (answered_tick_ == k) break;
          } while ((left = pacer.next_deadline_ns() - now_ns()) > 0);
          answered = answered_tick_ == k;
          if (last_answer_ns_ > last_heard) last_heard = last_answer_ns_;
          if (!answered) ++st.held;
        } else {
          std::int64_t since_sent = now_ns();
          while (!answered && !lost) {
            const int got = receive(line, retry_ns, k, st);
            if (got < 0) {
              lost = true;
              break;
            }
            if (answered_tick_ == k) {
              answered = true;
              last_heard = now_ns();
              break;
            }
            const std::int64_t now = now_ns();
            if (now - last_heard > timeout_ns) break;
            if (now - since_sent >= retry_ns) {
              ++st.resent;
              if (!send(line, frame, st)) {
                lost = true;
                break;
              }
              since_sent = now;
            }
          }
        }
        if (lost) {
          st.end = HilEnd::kPortLost;
          st.message = "the line failed at tick " + std::to_string(k) + " (read)";
          break;
        }
        if (!answered && now_ns() - last_heard > timeout_ns) latch_safe_state(k, st);
      } else {
        drain(line, st);
      }
      step_plant(k, sink);
      ++st.ticks;
      if (paced) pacer.wait();
    }
    if (paced) st.pacing = pacer.stats();
    st.wall_s = seconds_since(started);
    st.frames_per_s = st.wall_s > 0 ? double(st.received.accepted) / st.wall_s : 0.0;
    return st;
  }

 private:
  HilSimulator(const robot::Scenario& s, Plant&& plant, robot::RobotController<double>&& reference,
               const robot::PushSchedule<double>& pushes, const robot::Encoder<double>& encoder,
               std::uint32_t tick_ns) noexcept
      : dt_(s.robot.plant.dt),
        tick_ns_(tick_ns),
        plant_(std::move(plant)),
        reference_(std::move(reference)),
        pushes_(pushes),
        encoders_{encoder, encoder},
        encoder_feedback_(s.robot.sensors.wheel_feedback == robot::WheelFeedback::kEncoder),
        mount_(s.robot.mount_m[0], s.robot.mount_m[1], s.robot.mount_m[2]),
        start_(kinematics::Pose<double>::at(s.waypoints[0].x, s.waypoints[0].y, s.initial_heading_rad)) {}

  static std::int64_t now_ns() noexcept {
    timespec t{};
    clock_gettime(CLOCK_MONOTONIC, &t);
    return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
  }
  static double seconds_since(std::int64_t start) noexcept { return double(now_ns() - start) * 1e-9; }

  void reset() noexcept {
    const auto home = reference_.home_joints();
    plant_.reset(start_, home);
    for (int j = 0; j < robot::kServos; ++j) hold_[j] = plant_.servo_command_for(j, home[j]);
    pushes_.reset();
    for (auto& e : encoders_) e.reset();
    command_ = {};
    command_.servo_command = hold_;
    answered_tick_ = -1;
    last_answer_ns_ = 0;
    mode_ = 0, waypoint_ = 0, target_ = 0;
    controller_faults_ = 0;
    faults_ = robot::kFaultNone;
    safe_ = false;
    safe_announced_ = false;
    sequence_ = 0;
    reader_.restart();
    tool_.reset(reference_.arm(), reference_.home());
  }

  std::array<std::int32_t, 2> counts() const noexcept {
    // The counts cross as 32 bits, as a firmware's counter register holds them: they wrap modulo
    // 2^32 there too, and a reader takes differences.
    return {static_cast<std::int32_t>(static_cast<std::uint32_t>(encoders_[0].count())),
            static_cast<std::int32_t>(static_cast<std::uint32_t>(encoders_[1].count()))};
  }

  const robot::PlantOutputs<double>& sensed(const robot::PlantOutputs<double>& exact) noexcept {
    sensed_ = exact;
    sensed_.wheel_speed_right = encoders_[0].speed();
    sensed_.wheel_speed_left = encoders_[1].speed();
    return sensed_;
  }

  template <class Line>
  bool send(Line& line, const hil::WireFrame& frame, HilStats& st) noexcept {
    if (!line.write(frame.bytes.data(), frame.size)) {
      st.end = HilEnd::kPortLost;
      st.message = "the line failed (write)";
      return false;
    }
    ++st.sent;
    return true;
  }

  // Reads what the line has within `timeout_ns`; applies the actuator frames among it (for ticks up
  // to `tick`).  Returns 1 when a new answer was taken, 0 when none, -1 when the line failed.
  template <class Line>
  int receive(Line& line, std::int64_t timeout_ns, std::int64_t tick, HilStats& st) noexcept {
    std::uint8_t buffer[256];
    const std::ptrdiff_t n = line.read(buffer, sizeof buffer, timeout_ns);
    if (n < 0) return -1;
    int taken = 0;
    for (std::ptrdiff_t i = 0; i < n; ++i) {
      if (reader_.push(buffer[i]) != hil::Received::kFrame) continue;
      const hil::Frame& f = reader_.frame();
      if (f.type != hil::FrameType::kActuator) continue;
      const auto answers = static_cast<std::int64_t>(f.actuator.tick);
      if (answers > tick || answers <= answered_tick_) continue;  // not ours, or older than the one in force
      if (answers < tick) ++st.late;
      take(f.actuator);
      answered_tick_ = answers;
      last_answer_ns_ = now_ns();
      taken = 1;
    }
    st.received = reader_.counters();
    return taken;
  }

  template <class Line>
  void drain(Line& line, HilStats& st) noexcept {
    std::uint8_t buffer[256];
    while (line.read(buffer, sizeof buffer, 0) > 0) {
    }
    st.received = reader_.counters();
  }

  template <class Line>
  bool handshake(Line& line, const HilOptions& options, HilStats& st) noexcept {
    hil::Hello hello;
    hello.tick_ns = tick_ns_;
    for (int j = 0; j < robot::kServos; ++j) hello.servo_hold[j] = static_cast<float>(hold_[j]);
    const hil::WireFrame frame = hil::encode(hello, sequence_++);
    const std::int64_t until = now_ns() + static_cast<std::int64_t>(options.handshake_s * 1e9);
    const auto retry_ns = std::max<std::int64_t>(1'000'000, static_cast<std::int64_t>(options.retry_s * 1e9));
    // A zero byte first ends whatever a controller that started mid-stream has half-read.
    const std::uint8_t flush = 0;
    if (!line.write(&flush, 1) || !send(line, frame, st)) {
      st.end = HilEnd::kPortLost;
      st.message = "the line failed before the hello";
      return false;
    }
    std::int64_t sent_at = now_ns();
    while (now_ns() < until) {
      std::uint8_t buffer[256];
      const std::ptrdiff_t n = line.read(buffer, sizeof buffer, retry_ns);
      if (n < 0) {
        st.end = HilEnd::kPortLost;
        st.message = "the line failed during the hello";
        return false;
      }
      // Every byte read goes through the reader, those after the hello too (another hello, the
      // answer to a hello sent again): none may be lost to it.
      bool heard = false;
      hil::Hello peer{};
      for (std::ptrdiff_t i = 0; i < n; ++i) {
        if (reader_.push(buffer[i]) == hil::Received::kFrame && reader_.frame().type == hil::FrameType::kHello &&
            !heard) {
          heard = true;
          peer = reader_.frame().hello;
        }
      }
      st.received = reader_.counters();
      if (heard) {
        st.peer_version = peer.version;
        if (peer.version != hil::kProtocolVersion) {
          st.end = HilEnd::kRefused;
          st.message = "protocol version: the simulator speaks " + std::to_string(hil::kProtocolVersion) +
                       ", the controller " + std::to_string(peer.version);
          return false;
        }
        if (peer.tick_ns != tick_ns_) {
          st.end = HilEnd::kRefused;
          st.message = "tick: the simulator steps every " + std::to_string(tick_ns_) + " ns, the controller every " +
                       std::to_string(peer.tick_ns) + " ns";
          return false;
        }
        return true;
      }
      if (now_ns() - sent_at >= retry_ns) {
        if (!send(line, frame, st)) return false;
        sent_at = now_ns();
      }
    }
    st.end = HilEnd::kRefused;
    st.message = "no controller answered the hello within " + std::to_string(options.handshake_s) + " s";
    st.received = reader_.counters();
    return false;
  }

  void take(const hil::ActuatorFrame& a) noexcept {
    command_.voltage_right = a.inputs.voltage_right;
    command_.voltage_left = a.inputs.voltage_left;
    for (int j = 0; j < robot::kServos; ++j) command_.servo_command[j] = a.inputs.servo_command[j];
    mode_ = a.mode;
    waypoint_ = a.waypoint;
    target_ = a.target;
    controller_faults_ = a.faults;
  }

  void latch_safe_state(std::int64_t tick, HilStats& st) noexcept {
    safe_ = true;
    st.safe_stop_tick = tick;
    faults_ |= robot::kFaultControllerSilent;
    command_.voltage_right = 0;
    command_.voltage_left = 0;
    const auto& angles = plant_.outputs().joint_angle;
    for (int j = 0; j < robot::kServos; ++j) command_.servo_command[j] = plant_.servo_command_for(j, angles[j]);
  }

  template <class Sink>
  void step_plant(std::int64_t k, Sink& sink) noexcept {
    const auto meas = plant_.outputs();
    if (!tool_.update(reference_.arm(), {meas.joint_angle[0], meas.joint_angle[1], meas.joint_angle[2]}))
      faults_ |= robot::kFaultToolPointUnavailable;
    const Eigen::Vector3d world = tool_.world(meas.pose, mount_);
    constexpr double nan = std::numeric_limits<double>::quiet_NaN();
    Record& r = record_;
    r.time = static_cast<double>(k) * dt_;
    r.pose = {meas.pose.x, meas.pose.y, meas.pose.theta, meas.pose.heading};
    r.twist = {meas.twist.v, meas.twist.omega};
    r.wheel_reference = {nan, nan};  // the controller's: not on the link
    r.wheel_speed = {meas.wheel_speed_right, meas.wheel_speed_left};
    r.wheel_angle = meas.wheel_angle;
    r.encoder_count = {encoders_[0].count(), encoders_[1].count()};
    r.wheel_speed_estimate = {encoders_[0].speed(), encoders_[1].speed()};
    r.joint_reference = {nan, nan, nan, nan};
    r.joint_angle = meas.joint_angle;
    r.elbow = {nan, tool_.elbow()};
    r.tool_arm = {tool_.tool().x(), tool_.tool().y(), tool_.tool().z()};
    r.tool_world = {world.x(), world.y(), world.z()};
    r.mode = static_cast<control::Mode>(mode_);
    r.waypoint = waypoint_;
    r.target = target_;
    faults_ |= plant_.step(command_) | controller_faults_;
    const auto& applied = plant_.applied_inputs();
    r.wheel_voltage = {applied.voltage_right, applied.voltage_left};
    r.servo_command = applied.servo_command;
    const auto& after = plant_.outputs();
    encoders_[0].update(after.wheel_angle[0], applied.voltage_right);
    encoders_[1].update(after.wheel_angle[1], applied.voltage_left);
    r.faults = faults_;
    sink(static_cast<const Record&>(r));
  }

  double dt_;
  std::uint32_t tick_ns_;
  Plant plant_;
  robot::RobotController<double> reference_;
  robot::PushSchedule<double> pushes_;
  std::array<robot::Encoder<double>, 2> encoders_;
  bool encoder_feedback_;
  Eigen::Vector3d mount_;
  kinematics::Pose<double> start_;
  robot::PlantOutputs<double> sensed_{};
  robot::PlantInputs<double> command_{};
  std::array<double, robot::kServos> hold_{};
  hil::FrameReader reader_{};
  std::uint32_t sequence_ = 0;
  std::int64_t answered_tick_ = -1;
  std::int64_t last_answer_ns_ = 0;
  std::uint8_t mode_ = 0, waypoint_ = 0, target_ = 0;
  std::uint32_t controller_faults_ = 0;
  std::uint32_t faults_ = robot::kFaultNone;
  bool safe_ = false;
  bool safe_announced_ = false;
  robot::MeasuredToolPoint<double> tool_{};
  Record record_{};
};

}  // namespace mobarm::host
