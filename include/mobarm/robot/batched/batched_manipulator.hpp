// SPDX-License-Identifier: BSD-3-Clause
// N robots' closed loops stepped together, each with its own scenario: what MobileManipulator does
// for one robot, for a vector of robots, at every command level.  The one batched engine: run
// batches and sweeps (host/batch.hpp), the task environments (host/tasks.hpp) and the Python
// bindings' BatchedRobot all step this class.
//
//   step()            the scenario level: every robot's waypoint law, supervisor and arm
//                     targets, with its full Signals record each tick (record(i))
//   step(setpoints)   the setpoints level: wheel-speed and joint references in, the PI laws
//   step(inputs)      the plant-inputs level: voltages and servo commands straight to the plants
//   (the task level)  RobotController::apply_command per robot turns a task command into
//                     setpoints (TaskBatch does so once per control period), then step(setpoints)
//
// Per robot, in scalar code, what branches, and only on the ticks where it acts: the supervisor
// and the waypoint law (RobotController::update, the object MobileManipulator runs) where
// RobotController::quiet_watch() says the tick is not quiet (a waypoint reached, the wheels come to
// rest, the arm's timers), the encoders where they count an edge or sample (BatchedEncoders), the
// pushes (BatchedPushes).  In lanes, MobileManipulator's laws: control::base_twist,
// kinematics::wheel_speeds and its limiter, control::pi_step, the plants (BatchedRobotPlant), the
// tool points (BatchedToolPoints), the quiet-tick tests, and the records' fields four at a time
// (Lanes::store_rows).  The batch shares BatchedRobotPlant's dt, discretisation and
// delays; all else is each robot's own.  Equal to N MobileManipulators within rounding (the lanes'
// fused multiply-adds and sine: test_batched_manipulator.cpp, test_batched_loops.cpp).  Steps are
// noexcept and allocate nothing; about 256 KiB at N = 16 in double: build it once, off the stack.
#pragma once

#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>

#include "mobarm/core/error.hpp"
#include "mobarm/core/lanes.hpp"
#include "mobarm/robot/batched/batched_encoders.hpp"
#include "mobarm/robot/batched/batched_plant.hpp"
#include "mobarm/robot/batched/batched_pushes.hpp"
#include "mobarm/robot/batched/batched_setpoints.hpp"
#include "mobarm/robot/batched/batched_tool_points.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/robot_controller.hpp"
#include "mobarm/robot/signals.hpp"
#include "mobarm/robot/valid_scenario.hpp"

namespace mobarm::robot {

/// Robots per batch wherever the library forms batches (run batches, sweeps, task environments,
/// the Python batched classes): four AVX2 or two AVX-512 vectors of doubles, little padding for a
/// small batch, and the batch's state (its delay rings) within a core's L2 cache.
inline constexpr int kBatchRobots = 16;

/// N robots' closed loops (see the file's header).
template <typename ScalarT, int N>
class BatchedManipulator {
 public:
  /// Arithmetic type.
  using Scalar = ScalarT;
  /// The plants.
  using Plant = BatchedRobotPlant<Scalar, N>;
  /// One value per robot.
  using Lane = typename Plant::Lane;
  /// The per-tick record of one robot (MobileManipulator's).
  using Record = Signals<Scalar>;
  /// Each robot's controller.
  using Controller = RobotController<Scalar>;
  /// Robots per batch.
  static constexpr int kRobots = N;
  static_assert(N >= 1 && N <= 64, "a batch's robots are the bits of a 64-bit word (updated_robots())");

  /// The setpoints level's references, one lane per robot.
  using Setpoints = BatchedSetpoints<Scalar, N>;

  /// As configure() of the scenarios validated, each once; the first invalid one's error.
  [[nodiscard]] std::optional<Error> configure(std::span<const Scenario, N> scenarios,
                                               bool every_encoder = true) noexcept {
    std::array<std::optional<ValidScenario>, N> valid;
    for (int i = 0; i < N; ++i) {
      auto v = ValidScenario::check(scenarios[i]);
      if (!v) {
        failed_robot_ = i;
        return v.error();
      }
      valid[i] = v.value();
    }
    return configure_robots(
        N, [&](int i) -> const ValidScenario& { return *valid[i]; }, every_encoder);
  }

  /// Builds each of 1 to N robots once and puts every robot at its start (reset()); robots from
  /// scenarios.size() on, and any that cannot be built (a target out of reach; refused(i) says
  /// why), step as copies of a built one, never to be read.  Returns the first refusal (robot
  /// failed_robot()).  `every_encoder`: every robot's encoders are updated each step, as the
  /// scenario level's records need; false: only those its wheel laws read.
  [[nodiscard]] std::optional<Error> configure(std::span<const ValidScenario> scenarios,
                                               bool every_encoder = true) noexcept {
    if (scenarios.empty() || scenarios.size() > std::size_t(N)) {
      failed_robot_ = -1;
      return Error{ErrorCode::kOutOfRange, "scenarios", double(scenarios.size()), 1.0, double(N)};
    }
    return configure_robots(
        int(scenarios.size()), [&](int i) -> const ValidScenario& { return scenarios[std::size_t(i)]; }, every_encoder);
  }

  /// Robot `i`'s refusal by the last configure() (nothing: it was built).
  [[nodiscard]] const std::optional<Error>& refused(int i) const noexcept { return refused_[i]; }

  /// The robot whose scenario the last configure() refused (-1: none).
  [[nodiscard]] int failed_robot() const noexcept { return failed_robot_; }

  /// Every robot back to t = 0 (reset(i) for each).  Precondition: configure() succeeded.
  void reset() noexcept {
    for (int i = 0; i < N; ++i) reset(i);
  }

  /// Robot `i` back to its start, as MobileManipulator::reset: at its first waypoint with its
  /// initial heading, wheels at rest, arm at home, its controller at its start; robot i's tick
  /// `tick` is the next step (0: a fresh start; 1: as a MobileManipulator after reset() and one
  /// tick at rest, its pushes due at tick 0 applied now).  Precondition: tick >= 0.
  void reset(int i, std::int64_t tick = 0) noexcept {
    const Controller& c = *controllers_[i];
    reset(i, start_pose_[i], c.home_joints(), tick);
    tool_points_.reset_home(i, c.home());
  }

  /// Robot `i` at rest at `pose` with its servos holding `joint_angles`, the joint integrators
  /// holding the steady commands (a bumpless start, as RobotController::reset), the wheel
  /// integrators at 0, its controller at its start, its tool point that of `joint_angles`; ticks
  /// as reset(i, tick).  Precondition: tick >= 0.
  void reset(int i, const kinematics::Pose<Scalar>& pose, const std::array<Scalar, kServos>& joint_angles,
             std::int64_t tick = 0) noexcept {
    plant_.reset(i, pose, joint_angles);
    encoders_.reset(i, tick);
    start_[i] = steps_ - tick;
    pushes_.reset(i, start_[i], tick, [this](int r, Scalar dx, Scalar dy) { plant_.push(r, dx, dy); });
    typename Controller::Joints hold{};
    for (int j = 0; j < kServos; ++j) hold[j] = plant_.servo_command_for(i, joint_angles[j]);
    controllers_[i]->reset(hold);
    wheel_integral_[0][i] = wheel_integral_[1][i] = 0;
    for (int j = 0; j < kServos; ++j) servo_integral_[j][i] = hold[j];
    // Until a finite setpoint arrives: at rest, holding the servos where they are.
    accepted_.wheel_reference_right[i] = accepted_.wheel_reference_left[i] = 0;
    for (int j = 0; j < kServos; ++j) accepted_.joint_reference[j][i] = joint_angles[j];
    tool_points_.reset(i, joint_angles[0], joint_angles[1], joint_angles[2]);
    records_[i] = Record{};
    record_encoders(i);
    // Its first tick runs update(), which fills the record's discrete fields.
    watch_.set(i, {std::numeric_limits<Scalar>::quiet_NaN(), Scalar(0), Scalar(0)});
    elbow_reference_[i] = controllers_[i]->elbow_reference();
  }

  /// One tick of every robot at the scenario level; each one's record is then record(i).
  /// `write_records` false: only the records' discrete fields (mode, waypoint, target, joint
  /// references: those of updated_robots()), the encoders' and the faults are brought up to date
  /// (and the tool points' world frame, the records' alone, is left),
  /// for a caller that reads the records of some ticks only (host::run_summarized folds the
  /// summaries from the lanes).  Returns true when any robot has raised a fault since its reset.
  bool step(bool write_records = true) noexcept {
    apply_due_pushes();
    // In lanes: which robots' discrete logic would change nothing this tick (most robots, most
    // ticks: RobotController::quiet_watch); only the others run it, in scalar code.
    updated_ = 0;
    lanes::dispatch(plant_.instruction_level(), [&]<int kBytes>() MOBARM_INLINE_LAMBDA {
      lanes::for_chunks<lanes::batch_width<Scalar>(kBytes, N), N>([&]<int W>(int i)
                                                                      MOBARM_INLINE_LAMBDA { quiet_chunk<W>(i); });
    });
    for (std::uint64_t bits = updated_; bits != 0; bits &= bits - 1) update_robot(std::countr_zero(bits));
    if (write_records)
      for (int i = 0; i < N; ++i) records_[i].time = static_cast<double>(steps_ - start_[i]) * dt_;
    // The encoders' fields only where they counted: most ticks, none did.
    for (std::uint64_t bits = encoders_.take_counted(); bits != 0; bits &= bits - 1)
      record_encoders(std::countr_zero(bits));
    // In lanes: the base laws' wheel references, the tool points, the records' measured fields,
    // then the PI laws.
    lanes::dispatch(plant_.instruction_level(), [&]<int kBytes>() MOBARM_INLINE_LAMBDA {
      lanes::for_chunks<lanes::batch_width<Scalar>(kBytes, N), N>([&]<int W>(int i) MOBARM_INLINE_LAMBDA {
        base_law_chunk<W>(i);
        tool_points_.template update<W>(i, plant_.outputs(), write_records);
        if (write_records) record_measured_chunk<W>(i);
        laws_chunk<W>(i, scenario_setpoints_);
      });
    });
    advance();
    if (write_records)
      lanes::dispatch(plant_.instruction_level(), [&]<int kBytes>() MOBARM_INLINE_LAMBDA {
        lanes::for_chunks<lanes::batch_width<Scalar>(kBytes, N), N>(
            [&]<int W>(int i) MOBARM_INLINE_LAMBDA { record_applied_chunk<W>(i); });
      });
    bool any = false;
    for (int i = 0; i < N; ++i) {
      Record& r = records_[i];
      r.faults = faults(i);
      any |= r.faults != kFaultNone;
    }
    return any;
  }

  /// One tick at the setpoints level: the PI laws on the references against the current
  /// measurements, then the plants.  Returns true when any robot raised a fault this step.
  /// A robot's wheel or joint references that are not all finite are not taken: its last finite
  /// ones hold and kFaultNonFiniteCommand is raised for it, as RobotController::step(m, c) does.
  bool step(const Setpoints& r) noexcept {
    apply_due_pushes();
    const Setpoints& taken = accept(r);
    lanes::dispatch(plant_.instruction_level(), [&]<int kBytes>() MOBARM_INLINE_LAMBDA {
      lanes::for_chunks<lanes::batch_width<Scalar>(kBytes, N), N>(
          [&]<int W>(int i) MOBARM_INLINE_LAMBDA { laws_chunk<W>(i, taken); });
    });
    return advance();
  }

  /// One tick at the plant-inputs level.  Returns true when any robot raised a fault this step.
  bool step(const typename Plant::Inputs& in) noexcept {
    apply_due_pushes();
    inputs_ = in;
    return advance();
  }

  /// Applies the pushes due at the coming tick; step() calls it first, so a caller calls it only
  /// to read the pushed poses before the step (a loop that measures after the pushes, as
  /// MobileManipulator does).  Calling it again before the step applies nothing twice.
  void apply_due_pushes() noexcept {
    pushes_.apply_due(steps_, start_, [this](int i, Scalar dx, Scalar dy) { plant_.push(i, dx, dy); });
  }

  /// Every robot's tool point from its measured servo angles, recomputed only where they moved
  /// since it was last computed (as MobileManipulator: the arm is still for most of a run); where
  /// the four-bar cannot be assembled a robot keeps its last point and raises
  /// kFaultToolPointUnavailable.  step() does this each tick; a caller at another level calls it
  /// before reading tool_point().
  void measure_tool_points() noexcept {
    lanes::dispatch(plant_.instruction_level(), [&]<int kBytes>() MOBARM_INLINE_LAMBDA {
      lanes::for_chunks<lanes::batch_width<Scalar>(kBytes, N), N>(
          [&]<int W>(int i) MOBARM_INLINE_LAMBDA { tool_points_.template update<W>(i, plant_.outputs()); });
    });
  }

  /// Robot `i`'s record of the last scenario-level tick (precondition: 0 <= i < N).
  [[nodiscard]] const Record& record(int i) const noexcept { return records_[i]; }
  /// The robots (bit i: robot i) whose discrete logic ran in the last scenario-level tick: only
  /// theirs can have changed their records' mode, waypoint, target and joint references.
  [[nodiscard]] std::uint64_t updated_robots() const noexcept { return updated_; }
  /// Robot `i`'s measurements now, as RobotPlant::outputs gives them.
  [[nodiscard]] PlantOutputs<Scalar> measurement(int i) const noexcept { return plant_.measurement(i); }
  /// The tool points (arm frame, world, elbow), as the last measure_tool_points() left them.
  [[nodiscard]] const BatchedToolPoints<Scalar, N>& tool_points() const noexcept { return tool_points_; }
  /// Robot `i`'s fault bits since its reset (FAULT_*): its plant's, its tool point's, its controller's.
  [[nodiscard]] std::uint32_t faults(int i) const noexcept {
    return plant_.faults(i) | tool_points_.faults(i) | controllers_[i]->faults();
  }
  /// Raises `bits` for robot `i` (a command it was given at another level).
  void raise(int i, std::uint32_t bits) noexcept { plant_.raise(i, bits); }
  /// The steady servo command of robot `i` for a servo angle.
  [[nodiscard]] Scalar servo_command_for(int i, Scalar angle) const noexcept {
    return plant_.servo_command_for(i, angle);
  }
  /// The ticks of robot `i`'s scenario (its duration_s at dt).
  [[nodiscard]] std::int64_t run_ticks(int i) const noexcept { return ticks_[i]; }
  /// Robot `i`'s ticks since its reset.
  [[nodiscard]] std::int64_t tick(int i) const noexcept { return steps_ - start_[i]; }
  /// The tick [s].
  [[nodiscard]] double dt() const noexcept { return dt_; }
  /// Robot `i`'s controller.
  [[nodiscard]] const Controller& controller(int i) const noexcept { return *controllers_[i]; }
  /// The references the last setpoints step used (after the non-finite hold).
  [[nodiscard]] const Setpoints& accepted_setpoints() const noexcept { return accepted_; }
  /// The plants (outputs, faults, pushes, the instruction level).
  [[nodiscard]] Plant& plant() noexcept { return plant_; }
  /// The plants, read-only.
  [[nodiscard]] const Plant& plant() const noexcept { return plant_; }
  /// The plant inputs of the last step, as the plants applied them (a non-finite one held).
  [[nodiscard]] const typename Plant::Inputs& inputs() const noexcept { return plant_.applied_inputs(); }
  /// The wheel encoders (updated each step where updated(i)).
  [[nodiscard]] const BatchedEncoders<Scalar, N>& encoders() const noexcept { return encoders_; }

 private:
  /// configure()'s work: robots 0 .. count - 1 from scenario(i), then the padding and the refused.
  template <class ScenarioOf>
  [[nodiscard]] std::optional<Error> configure_robots(int count, ScenarioOf&& scenario, bool every_encoder) noexcept {
    std::optional<Error> first;
    failed_robot_ = -1;
    int built = -1;
    for (int i = 0; i < N; ++i) refused_[i].reset();
    for (int i = 0; i < count; ++i) {
      if (auto e = build_lane(i, scenario(i), every_encoder, nullptr)) {
        refused_[i] = e;
        if (!first) first = e, failed_robot_ = i;
      } else if (built < 0) {
        built = i;
      }
    }
    if (built < 0) return first;
    for (int i = 0; i < N; ++i)
      if (i >= count || refused_[i]) (void)build_lane(i, scenario(built), every_encoder, &*controllers_[built]);
    if (auto e = plant_.configure(plants_)) {
      failed_robot_ = plant_.failed_robot();
      return e;
    }
    tool_points_.share_arm_if_same();
    dt_ = scenario(built)->robot.plant.dt;
    reset();
    return first;
  }

  /// Robot i from `valid`, its controller built (or copied from `controller`, which cannot fail).
  [[nodiscard]] std::optional<Error> build_lane(int i, const ValidScenario& valid, bool every_encoder,
                                                const Controller* controller) noexcept {
    const Scenario& s = valid.get();
    if (controller != nullptr)
      controllers_[i] = *controller;
    else if (auto e = Controller::create_in(controllers_[i], valid))
      return e;
    const Controller& c = *controllers_[i];
    auto ticks = MobileManipulator<Scalar>::run_ticks(s);
    if (!ticks) return ticks.error();
    auto encoder = Encoder<Scalar>::create(s.robot.sensors, s.robot.plant.dt);
    if (!encoder) return encoder.error();
    auto pushes = PushSchedule<Scalar>::create(s.pushes, s.robot.plant.dt);
    if (!pushes) return pushes.error();
    ticks_[i] = ticks.value();
    encoders_.configure(i, encoder.value(), s.robot.sensors.wheel_feedback == WheelFeedback::kEncoder, every_encoder);
    pushes_.set(i, pushes.value());
    // The laws RobotController runs, from the controller itself (one place that tunes them).
    wheel_law_.set(i, c.wheel_controller(0).law());
    servo_law_.set(i, c.joint_controller(0).law());
    base_law_.set(i, c.base().law());
    drive_.set(i, c.drive().geometry());
    wheel_limit_[i] = Scalar(c.wheel_speed_limit());
    outer_loop_[i] = s.robot.servo_reading == ServoReading::kOuterLoop ? Scalar(1) : Scalar(0);
    tool_points_.configure(i, c.arm(), s.robot.mount_m);
    start_pose_[i] =
        kinematics::Pose<Scalar>::at(Scalar(s.waypoints[0].x), Scalar(s.waypoints[0].y), Scalar(s.initial_heading_rad));
    plants_[i] = MobileManipulator<Scalar>::plant_parameters(s);
    return std::nullopt;
  }

  /// Robot i's encoder counts and speed estimates into its record.
  void record_encoders(int i) noexcept {
    const auto& right = encoders_.encoder(i, 0);
    const auto& left = encoders_.encoder(i, 1);
    Record& r = records_[i];
    r.encoder_count = {right.count(), left.count()};
    r.wheel_speed_estimate = {right.speed(), left.speed()};
  }

  /// Robot i's discrete logic for this tick (RobotController::update, as MobileManipulator runs
  /// it), then what follows from it: its goal, whether it drives, its joint references and their
  /// record fields, the watch that says when its next tick is quiet.
  void update_robot(int i) noexcept {
    PlantOutputs<Scalar> m = measurement(i);
    // Under encoder feedback the supervisor reads the encoders' estimates, as the wheel laws do.
    if (encoders_.feedback(i)) {
      m.wheel_speed_right = encoders_.encoder(i, 0).speed();
      m.wheel_speed_left = encoders_.encoder(i, 1).speed();
    }
    Controller& c = *controllers_[i];
    c.update(m);
    const auto& base = c.base();
    const std::size_t goal = base.waypoint_index();
    const auto point = base.waypoint(goal);
    goal_x_[i] = point[0], goal_y_[i] = point[1], goal_heading_[i] = base.goal_heading(goal);
    drives_[i] = c.supervisor().base_should_drive() ? Scalar(1) : Scalar(0);
    const auto& joints = c.joint_reference();
    for (int j = 0; j < kServos; ++j) scenario_setpoints_.joint_reference[j][i] = joints[j];
    elbow_reference_[i] = c.elbow_reference();
    watch_.set(i, c.quiet_watch());
    Record& r = records_[i];
    r.joint_reference = joints;
    r.mode = c.mode();
    r.waypoint = static_cast<std::uint8_t>(goal);
    r.target = static_cast<std::uint8_t>(c.supervisor().target_index());
  }

  /// The wheel speeds robots i .. i + W - 1's laws read: the encoders' estimates under encoder
  /// feedback, else the plant's.
  template <int W>
  [[gnu::always_inline]] auto sensed_wheel_speeds(int i) const noexcept {
    using L = lanes::Lanes<Scalar, W>;
    const auto& m = plant_.outputs();
    const auto encoded = L::load(encoders_.feedback_lane().data() + i) != Scalar(0);
    return std::array{
        L::select(encoded, L::load(encoders_.estimate(0).data() + i), L::load(m.wheel_speed_right.data() + i)),
        L::select(encoded, L::load(encoders_.estimate(1).data() + i), L::load(m.wheel_speed_left.data() + i))};
  }

  /// The bits of robots i .. i + W - 1 whose tick is not quiet (quiet_tick of their watch) into
  /// updated_.
  template <int W>
  [[gnu::always_inline]] void quiet_chunk(int i) noexcept {
    using L = lanes::Lanes<Scalar, W>;
    using V = typename L::Vector;
    const auto& o = plant_.outputs();
    const auto speed = sensed_wheel_speeds<W>(i);
    const auto quiet = quiet_tick(watch_.template load<V>(i), L::load(goal_x_.data() + i) - L::load(o.x.data() + i),
                                  L::load(goal_y_.data() + i) - L::load(o.y.data() + i), speed[0], speed[1]);
    if (!L::all(quiet)) [[unlikely]]
      for (int k = 0; k < W; ++k) updated_ |= std::uint64_t(!lanes::lane_true(quiet, k)) << (i + k);
  }

  /// Robots i .. i + W - 1's records: what the plants measured at the start of the tick, the
  /// wheel references, the elbow and the tool points, four fields at a time (Lanes::store_rows).
  template <int W>
  [[gnu::always_inline]] void record_measured_chunk(int i) noexcept {
    using L = lanes::Lanes<Scalar, W>;
    using V = typename L::Vector;
    const auto& o = plant_.outputs();
    const auto column = [&](const auto& lane) MOBARM_INLINE_LAMBDA { return L::load(lane.data() + i); };
    const auto rows = [&](Scalar* first, const V& a, const V& b, const V& c, const V& d) MOBARM_INLINE_LAMBDA {
      const V columns[4] = {a, b, c, d};
      L::store_rows(columns, first, sizeof(Record));
    };
    Record& r = records_[i];
    static_assert(sizeof(Record::pose) == 4 * sizeof(Scalar) &&
                      offsetof(Record, wheel_reference) == offsetof(Record, twist) + 2 * sizeof(Scalar) &&
                      offsetof(Record, wheel_angle) == offsetof(Record, wheel_speed) + 2 * sizeof(Scalar) &&
                      offsetof(Record, tool_arm) == offsetof(Record, elbow) + 2 * sizeof(Scalar) &&
                      offsetof(Record, tool_world) == offsetof(Record, tool_arm) + 3 * sizeof(Scalar),
                  "the fields written four at a time are consecutive");
    rows(r.pose.data(), column(o.x), column(o.y), column(o.theta), column(o.heading));
    rows(r.twist.data(), column(o.v), column(o.omega), column(scenario_setpoints_.wheel_reference_right),
         column(scenario_setpoints_.wheel_reference_left));
    rows(r.wheel_speed.data(), column(o.wheel_speed_right), column(o.wheel_speed_left), column(o.wheel_angle[0]),
         column(o.wheel_angle[1]));
    rows(r.joint_angle.data(), column(o.joint_angle[0]), column(o.joint_angle[1]), column(o.joint_angle[2]),
         column(o.joint_angle[3]));
    const auto& t = tool_points_;
    rows(r.elbow.data(), column(elbow_reference_), column(t.elbow_column()), column(t.tool_column(0)),
         column(t.tool_column(1)));
    rows(r.tool_arm.data() + 2, column(t.tool_column(2)), column(t.world_column(0)), column(t.world_column(1)),
         column(t.world_column(2)));
  }

  /// Robots i .. i + W - 1's records: the plant inputs the step applied, beside the joint
  /// references.
  template <int W>
  [[gnu::always_inline]] void record_applied_chunk(int i) noexcept {
    using L = lanes::Lanes<Scalar, W>;
    using V = typename L::Vector;
    const auto& in = plant_.applied_inputs();
    const auto column = [&](const auto& lane) MOBARM_INLINE_LAMBDA { return L::load(lane.data() + i); };
    static_assert(offsetof(Record, joint_reference) == offsetof(Record, wheel_voltage) + 2 * sizeof(Scalar),
                  "the fields written four at a time are consecutive");
    Record& r = records_[i];
    const auto& joint = scenario_setpoints_.joint_reference;
    const V voltages[4] = {column(in.voltage_right), column(in.voltage_left), column(joint[0]), column(joint[1])};
    L::store_rows(voltages, r.wheel_voltage.data(), sizeof(Record));
    const V servo[4] = {column(in.servo_command[0]), column(in.servo_command[1]), column(in.servo_command[2]),
                        column(in.servo_command[3])};
    L::store_rows(servo, r.servo_command.data(), sizeof(Record));
  }

  /// The six laws of robots i .. i + W - 1: control::pi_step, as RobotController runs it (the
  /// joints' bypassed where the servos are read at unit gain).
  template <int W>
  [[gnu::always_inline]] void laws_chunk(int i, const Setpoints& r) noexcept {
    using L = lanes::Lanes<Scalar, W>;
    using V = typename L::Vector;
    const auto& m = plant_.outputs();
    const auto wheel = wheel_law_.template load<V>(i);
    const auto pi = [&](const control::PiLaw<V>& law, Scalar* integral, const V& e) MOBARM_INLINE_LAMBDA {
      V state = L::load(integral);
      const V u = control::pi_step(law, state, e);
      L::store(integral, state);
      return u;
    };
    const auto speed = sensed_wheel_speeds<W>(i);
    L::store(inputs_.voltage_right.data() + i,
             pi(wheel, wheel_integral_[0].data() + i, L::load(r.wheel_reference_right.data() + i) - speed[0]));
    L::store(inputs_.voltage_left.data() + i,
             pi(wheel, wheel_integral_[1].data() + i, L::load(r.wheel_reference_left.data() + i) - speed[1]));
    const auto servo = servo_law_.template load<V>(i);
    const auto outer = L::load(outer_loop_.data() + i) != Scalar(0);
    for (int j = 0; j < kServos; ++j) {
      const V reference = L::load(r.joint_reference[j].data() + i);
      const V law = pi(servo, servo_integral_[j].data() + i, reference - L::load(m.joint_angle[j].data() + i));
      L::store(inputs_.servo_command[j].data() + i, L::select(outer, law, reference));
    }
  }

  /// The scenario level's wheel references of robots i .. i + W - 1: the base laws toward each
  /// robot's goal (zero where the supervisor holds the base), through eq. 5 and the limiter.
  template <int W>
  [[gnu::always_inline]] void base_law_chunk(int i) noexcept {
    using L = lanes::Lanes<Scalar, W>;
    using V = typename L::Vector;
    const auto& o = plant_.outputs();
    const auto drives = L::load(drives_.data() + i) != Scalar(0);
    kinematics::WheelSpeeds<V> wheels{};
    if (L::any(drives)) {
      const V x = L::load(o.x.data() + i), y = L::load(o.y.data() + i), theta = L::load(o.theta.data() + i);
      const auto twist = control::base_twist(base_law_.template load<V>(i), L::load(goal_x_.data() + i) - x,
                                             L::load(goal_y_.data() + i) - y, theta, L::load(goal_heading_.data() + i));
      const auto g = drive_.template load<V>(i);
      wheels = kinematics::wheel_speeds(twist, g.radius_right, g.radius_left, g.half_track);
      kinematics::limit_wheel_speeds_in_place(wheels, L::load(wheel_limit_.data() + i));
      wheels.right = L::select(drives, wheels.right, L::splat(0));
      wheels.left = L::select(drives, wheels.left, L::splat(0));
    }
    L::store(scenario_setpoints_.wheel_reference_right.data() + i, wheels.right);
    L::store(scenario_setpoints_.wheel_reference_left.data() + i, wheels.left);
  }

  /// r's fields that are finite for a robot, the last accepted ones elsewhere (see step(r)).
  const Setpoints& accept(const Setpoints& r) noexcept {
    accepted_.take_finite(r, [&](int i) { plant_.raise(i, kFaultNonFiniteCommand); });
    return accepted_;
  }

  /// The plants' step, then the encoders from the new wheel angles and the voltages just applied
  /// (as MobileManipulator::step).
  bool advance() noexcept {
    ++steps_;
    const bool any = plant_.step(inputs_);
    const auto& applied = plant_.applied_inputs();
    const auto& angle = plant_.outputs().wheel_angle;
    if (encoders_.any_updated())
      lanes::dispatch(plant_.instruction_level(), [&]<int kBytes>() MOBARM_INLINE_LAMBDA {
        lanes::for_chunks<lanes::batch_width<Scalar>(kBytes, N), N>([&]<int W>(int i) MOBARM_INLINE_LAMBDA {
          encoders_.template update_quiet<W>(i, angle, applied.voltage_right, applied.voltage_left);
        });
      });
    encoders_.update_counting(angle, applied.voltage_right, applied.voltage_left);
    return any;
  }

  Plant plant_;
  std::array<std::optional<Controller>, N> controllers_{};
  std::array<std::optional<Error>, N> refused_{};
  std::array<RobotPlantParameters, N> plants_{};  // configure()'s, kept for the plants' configure
  BatchedPushes<Scalar, N> pushes_;
  BatchedEncoders<Scalar, N> encoders_;
  std::array<kinematics::Pose<Scalar>, N> start_pose_{};
  std::array<std::int64_t, N> ticks_{};
  std::int64_t steps_ = 0;               // steps of the batch since configure()
  std::uint64_t updated_ = 0;            // updated_robots(): the bits of the robots whose tick is not quiet
  std::array<std::int64_t, N> start_{};  // steps_ at each robot's reset: its tick 0
  int failed_robot_ = -1;
  double dt_ = 0;
  // Gains and geometry, listed once per record type, as columns.
  lanes::Columns<control::PiLaw, Scalar, N> wheel_law_, servo_law_;
  lanes::Columns<control::BaseLaw, Scalar, N> base_law_;
  lanes::Columns<kinematics::DriveGeometry, Scalar, N> drive_;
  alignas(lanes::kColumnBytes) Lane wheel_limit_ = Lane::Zero();
  alignas(lanes::kColumnBytes) Lane outer_loop_ = Lane::Zero();
  alignas(lanes::kColumnBytes) std::array<Lane, 2> wheel_integral_{Lane::Zero(), Lane::Zero()};
  alignas(lanes::kColumnBytes) std::array<Lane, kServos> servo_integral_{Lane::Zero(), Lane::Zero(), Lane::Zero(),
                                                                         Lane::Zero()};
  alignas(lanes::kColumnBytes) typename Plant::Inputs inputs_{};
  alignas(lanes::kColumnBytes) Setpoints accepted_{};
  // The scenario level: each robot's goal (its waypoint in progress) and whether it drives, the
  // setpoints its laws produce.
  alignas(lanes::kColumnBytes) Lane goal_x_ = Lane::Zero();
  alignas(lanes::kColumnBytes) Lane goal_y_ = Lane::Zero();
  alignas(lanes::kColumnBytes) Lane goal_heading_ = Lane::Zero();
  alignas(lanes::kColumnBytes) Lane drives_ = Lane::Zero();
  alignas(lanes::kColumnBytes) Lane elbow_reference_ = Lane::Zero();  // theta3_0 of each one's setpoint
  // When each robot's discrete logic has a quiet tick.
  lanes::Columns<QuietWatch, Scalar, N> watch_;
  alignas(lanes::kColumnBytes) Setpoints scenario_setpoints_{};
  BatchedToolPoints<Scalar, N> tool_points_;
  std::array<Record, N> records_{};
};

}  // namespace mobarm::robot
