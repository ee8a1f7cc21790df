// SPDX-License-Identifier: BSD-3-Clause
// An FMU instance: the FMI state machine, its variables' values, the robot built at initialisation
// and stepped to each communication point.
#include "fmu_model.hpp"
#include "fmu_text.hpp"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <functional>
#include <limits>

#include "mobarm/host/scenario_file.hpp"
#include "mobarm/kinematics/world_frame.hpp"
#include "mobarm/robot/command.hpp"
#include "mobarm/robot/signals.hpp"

namespace mobarm::fmu {

namespace {

using Loop = robot::MobileManipulator<double>;
using Record = robot::Signals<double>;
using detail::fnv1a;
using detail::is_plant_signal;
using detail::number_text;

}  // namespace

Instance::Instance(Kind kind, std::string name, Logger logger, bool logging_on)
    : kind_(kind),
      name_(std::move(name)),
      logger_(std::move(logger)),
      logging_on_(logging_on),
      variables_(variables(kind)) {
  numbers_.resize(variables_.size());
  flags_.resize(variables_.size());
  texts_.resize(variables_.size());
  is_set_.assign(variables_.size(), 0);
  returned_strings_.resize(variables_.size());
  for (std::size_t i = 0; i < variables_.size(); ++i) {
    numbers_[i] = variables_[i].start;
    flags_[i] = variables_[i].start_flag;
    texts_[i] = variables_[i].start_text;
    if (variables_[i].causality == Causality::kInput) state_.inputs[variables_[i].slot] = variables_[i].start;
  }
}

namespace {
// The states in which each call is allowed, from the state machines of FMI 2.0 (co-simulation,
// section 4.2.4) and FMI 3.0 (section 4.2), as the Modelica Reference-FMUs keep them: one bit per
// Phase.  A call outside its states is an illegal call sequence: error status, nothing changed.
constexpr unsigned bit(unsigned phase) noexcept { return 1u << phase; }
constexpr unsigned kInstantiatedBit = bit(0), kInitializationBit = bit(1), kStepBit = bit(2), kTerminatedBit = bit(3),
                   kErrorBit = bit(4);
constexpr unsigned kAnyLive = kInstantiatedBit | kInitializationBit | kStepBit | kTerminatedBit | kErrorBit;
constexpr std::array<unsigned, 10> kAllowed{
    kInstantiatedBit,                                            // SetupExperiment
    kInstantiatedBit,                                            // EnterInitializationMode
    kInitializationBit,                                          // ExitInitializationMode
    kStepBit,                                                    // DoStep
    kStepBit,                                                    // Terminate
    kAnyLive,                                                    // Reset
    kInitializationBit | kStepBit | kTerminatedBit | kErrorBit,  // Get<Type>
    kInstantiatedBit | kInitializationBit,                       // Set<Type> of a fixed parameter
    kInstantiatedBit | kInitializationBit | kStepBit,            // Set<Type> of an input
    kAnyLive,                                                    // Get/Set/Free/(De)Serialize FMU state
};
}  // namespace

std::string_view Instance::phase_name(Phase p) noexcept {
  switch (p) {
    case Phase::kInstantiated: return "Instantiated";
    case Phase::kInitialization: return "Initialization Mode";
    case Phase::kStep: return "Step Mode (stepComplete)";
    case Phase::kTerminated: return "Terminated";
    case Phase::kError: return "Error";
  }
  return "?";
}

Status Instance::admit(Call call, std::string_view function) {
  static_assert(kAllowed.size() == static_cast<std::size_t>(Call::kCount));
  if (kAllowed[static_cast<std::size_t>(call)] & bit(static_cast<unsigned>(phase_))) return Status::kOk;
  std::string allowed;
  for (unsigned p = 0; p <= static_cast<unsigned>(Phase::kError); ++p)
    if (kAllowed[static_cast<std::size_t>(call)] & bit(p))
      allowed += (allowed.empty() ? "" : ", ") + std::string(phase_name(static_cast<Phase>(p)));
  return fail(std::string(function) + ": illegal call sequence: not allowed in " + std::string(phase_name(phase_)) +
              " (only in " + allowed + ")");
}

Status Instance::fail(const std::string& message, std::string_view category) {
  // Errors are logged whatever the debug-logging setting: the master needs to know why.
  if (logger_) logger_(Status::kError, category, message);
  return Status::kError;
}

Status Instance::unsupported(std::string_view function) {
  return fail(std::string(function) + ": not supported by " + std::string(model_identifier(kind_)) +
              " (a co-simulation FMU)");
}

double Instance::time() const noexcept {
  // One tick ahead in the closed loop (see exit_initialization): its record of tick n is time n dt.
  const std::int64_t n = kind_ == Kind::kClosedLoop && state_.tick > 0 ? state_.tick - 1 : state_.tick;
  return start_time_ + static_cast<double>(n) * dt_;
}

Status Instance::setup_experiment(double start_time, bool stop_time_defined, double stop_time) {
  if (admit(Call::kSetupExperiment, "SetupExperiment") != Status::kOk) return Status::kError;
  if (!std::isfinite(start_time)) return fail("startTime = " + number_text(start_time) + ": must be finite");
  if (stop_time_defined && !(stop_time >= start_time))
    return fail("stopTime = " + number_text(stop_time) +
                ": must be finite and >= startTime = " + number_text(start_time));
  start_time_ = start_time;
  stop_time_defined_ = stop_time_defined;
  stop_time_ = stop_time;
  return Status::kOk;
}

Status Instance::enter_initialization(double start_time, bool stop_time_defined, double stop_time) {
  if (admit(Call::kEnterInitialization, "EnterInitializationMode") != Status::kOk) return Status::kError;
  if (!std::isfinite(start_time)) return fail("startTime = " + number_text(start_time) + ": must be finite");
  if (stop_time_defined && !(stop_time >= start_time && std::isfinite(stop_time)))
    return fail("stopTime = " + number_text(stop_time) +
                ": must be finite and >= startTime = " + number_text(start_time));
  start_time_ = start_time;
  if (stop_time_defined) {  // FMI 3.0 gives the stop time here; FMI 2.0 gave it to SetupExperiment
    stop_time_defined_ = true;
    stop_time_ = stop_time;
  }
  phase_ = Phase::kInitialization;
  return Status::kOk;
}

Status Instance::build() {
  robot::Scenario s;
  try {
    const std::string file = texts_[0];
    s = host::load_scenario(file.empty() ? std::string_view("paper") : std::string_view(file)).scenario;
  } catch (const std::exception& e) {
    return fail(std::string("scenario_file: ") + e.what());
  }
  for (std::size_t i = 0; i < variables_.size(); ++i) {
    const Variable& v = variables_[i];
    if (!v.field || !is_set_[i]) continue;
    const auto& f = *v.field;
    robot::FieldValue value = f.get(s);
    if (v.type == Type::kBoolean) {
      value.flag = flags_[i] != 0;
    } else if (v.type == Type::kString) {
      for (std::size_t c = 0; c < f.choices.size(); ++c)
        if (f.choices[c] == texts_[i]) value.choice = c;
    } else {
      value.none =
          std::isnan(numbers_[i]) && (f.type == robot::FieldType::kOptionalReal || f.type == robot::FieldType::kGain);
      value.numbers[v.component] = numbers_[i];
    }
    if (auto e = f.check(value)) return fail(describe(*e));
    f.set(s, value);
  }
  dt_ = s.robot.plant.dt;
  robot::Command<double> rest;
  const auto inputs = state_.inputs;
  state_ = Dynamic{};
  state_.inputs = inputs;
  if (kind_ == Kind::kClosedLoop) {
    auto loop = Loop::create(s);
    if (!loop) return fail(describe(loop.error()));
    state_.loop.emplace(std::move(loop).value());
    rest = state_.loop->rest_command();
    const std::string& level = texts_[1];
    level_ = robot::command_level_by_name(level).value_or(robot::CommandLevel::kScenario);
  } else {
    if (auto e = s.validate()) return fail(describe(*e));
    auto plant = robot::RobotPlant<double>::create(Loop::plant_parameters(s));
    if (!plant) return fail(describe(plant.error()));
    auto arm = kinematics::ArmKinematics<double>::create(s.robot.arm);
    if (!arm) return fail(describe(arm.error()));
    arm_.emplace(std::move(arm).value());
    mount_ = {s.robot.mount_m[0], s.robot.mount_m[1], s.robot.mount_m[2]};
    state_.plant.emplace(std::move(plant).value());
    // At rest where the closed loop starts: the first waypoint, the initial heading, the servos at
    // the home pose's angles (arm.home holds joint angles: the elbow servo's comes from the four-bar).
    const auto& home = s.robot.arm.home;
    auto elbow_servo = arm_->servo_from_elbow(home[1], home[2]);
    if (!elbow_servo) return fail(describe(elbow_servo.error()));
    const std::array<double, robot::kServos> servos{home[0], home[1], elbow_servo.value(), s.robot.gripper_home_rad};
    state_.plant->reset(kinematics::Pose<double>::at(s.waypoints[0].x, s.waypoints[0].y, s.initial_heading_rad),
                        servos);
    rest.wheel_voltage = {0.0, 0.0};
    for (int j = 0; j < robot::kServos; ++j) rest.servo_command[j] = state_.plant->servo_command_for(j, servos[j]);
  }
  // Inputs the master never set hold the robot at rest in its home pose (this scenario's rest
  // command; the start values in modelDescription.xml are the paper preset's).
  std::size_t slot = kind_ == Kind::kClosedLoop ? 2 : 0;
  robot::for_each_command_field<double>([&](const auto& f) {
    if (kind_ == Kind::kPlant && f.level != robot::CommandLevel::kPlantInputs) return;
    for (std::size_t i = 0; i < f.width; ++i, ++slot)
      if (!input_set_[slot]) state_.inputs[slot] = (rest.*(f.member))[i];
  });
  return Status::kOk;
}

void Instance::update_outputs(const Record* record) {
  std::size_t slot = 0;
  if (record) {
    robot::for_each_signal<double>([&](const auto& f) {
      using F = std::remove_cvref_t<decltype(f)>;
      if (f.name == "time") return;
      for (std::size_t i = 0; i < robot::signal_width_v<F>; ++i)
        state_.outputs[slot++] = static_cast<double>(robot::signal_component(f, *record, i));
    });
    return;
  }
  const auto& p = *state_.plant;
  const auto& o = p.outputs();
  Eigen::Vector3d tool = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  std::uint32_t faults = p.faults();
  if (auto t = arm_->forward(o.joint_angle[0], o.joint_angle[1], o.joint_angle[2])) {
    tool = t.value();
  } else {
    faults |= robot::kFaultToolPointUnavailable;
  }
  const Eigen::Vector3d world = kinematics::tool_in_world(o.pose, mount_, tool);
  // In the signal list's order, as variables() lays the outputs out.
  robot::for_each_signal<double>([&](const auto& signal) {
    if (signal.name == "time" || !is_plant_signal(signal.name)) return;
    if (signal.name == "tool_arm" || signal.name == "tool_world") {
      const Eigen::Vector3d& point = signal.name == "tool_arm" ? tool : world;
      for (int c = 0; c < 3; ++c) state_.outputs[slot++] = point[c];
    } else if (signal.name == "faults") {
      state_.outputs[slot++] = static_cast<double>(faults);
    } else {
      robot::for_each_plant_field(robot::plant_output_fields<double>(), [&](const auto& f) {
        if (f.signal != signal.name) return;
        for (double v : f.get(o)) state_.outputs[slot++] = v;
      });
    }
  });
}

Status Instance::exit_initialization() {
  if (admit(Call::kExitInitialization, "ExitInitializationMode") != Status::kOk) return Status::kError;
  if (build() != Status::kOk) {
    phase_ = Phase::kError;
    return Status::kError;
  }
  if (kind_ == Kind::kClosedLoop) {
    // One tick ahead: the record of tick n (what the native run records at n dt) is made by the
    // step from n dt, so the outputs at a communication point are that tick's record.  An input
    // set at a communication point therefore acts from the next tick on.
    auto& m = *state_.loop;
    m.command().level = level_;
    update_outputs(&m.step());
  } else {
    update_outputs(nullptr);
  }
  state_.tick = kind_ == Kind::kClosedLoop ? 1 : 0;
  phase_ = Phase::kStep;
  return Status::kOk;
}

Status Instance::do_step(double current_time, double step) {
  if (admit(Call::kDoStep, "DoStep") != Status::kOk) return Status::kError;
  if (!std::isfinite(step) || !(step > 0))
    return fail("communicationStepSize = " + number_text(step) + ": must be > 0");
  if (stop_time_defined_ && current_time + step > stop_time_ + 1e-3 * dt_ + 1e-12 * std::abs(stop_time_))
    return fail("communicationStepSize = " + number_text(step) + ": the step would end at " +
                number_text(current_time + step) + " s, past the stopTime " + number_text(stop_time_) +
                " s the master set (an FMU is not simulated beyond its stop time)");
  const double ratio = step / dt_;
  const double ticks = std::round(ratio);
  if (!(std::abs(ratio - ticks) <= 1e-6 * std::max(1.0, ticks)) || !(ticks >= 1.0) || !(ticks < 9007199254740992.0))
    return fail("communicationStepSize = " + number_text(step) +
                ": must be a whole number of the internal step dt = " + number_text(dt_) + " s");
  if (!(std::abs(current_time - time()) <= 1e-3 * dt_ + 1e-12 * std::abs(current_time)))
    return fail("currentCommunicationPoint = " + number_text(current_time) + ": the FMU is at " + number_text(time()) +
                " s (a rolled-back master must restore a state first)");
  const auto n = static_cast<std::int64_t>(ticks);
  if (kind_ == Kind::kClosedLoop) {
    auto& m = *state_.loop;
    const double dx = state_.inputs[0] - state_.push_applied[0], dy = state_.inputs[1] - state_.push_applied[1];
    if (dx != 0.0 || dy != 0.0) {
      m.push(dx, dy);
      state_.push_applied = {state_.inputs[0], state_.inputs[1]};
    }
    auto& c = m.command();
    c.level = level_;
    std::size_t slot = 2;
    robot::for_each_command_field<double>([&](const auto& f) {
      for (std::size_t i = 0; i < f.width; ++i) (c.*(f.member))[i] = state_.inputs[slot++];
    });
    const Record* last = nullptr;
    for (std::int64_t k = 0; k < n; ++k) last = &m.step();
    update_outputs(last);
  } else {
    robot::PlantInputs<double> in;
    in.voltage_right = state_.inputs[0];
    in.voltage_left = state_.inputs[1];
    for (int j = 0; j < robot::kServos; ++j) in.servo_command[j] = state_.inputs[2 + j];
    auto& p = *state_.plant;
    for (std::int64_t k = 0; k < n; ++k) p.step(in);
    update_outputs(nullptr);
  }
  state_.tick += n;
  return Status::kOk;
}

Status Instance::terminate() {
  if (admit(Call::kTerminate, "Terminate") != Status::kOk) return Status::kError;
  phase_ = Phase::kTerminated;
  return Status::kOk;
}

Status Instance::reset() {
  if (admit(Call::kReset, "Reset") != Status::kOk) return Status::kError;
  phase_ = Phase::kInstantiated;
  stop_time_defined_ = false;
  stop_time_ = 0.0;
  for (std::size_t i = 0; i < variables_.size(); ++i) {
    numbers_[i] = variables_[i].start;
    flags_[i] = variables_[i].start_flag;
    texts_[i] = variables_[i].start_text;
    is_set_[i] = 0;
  }
  state_ = Dynamic{};
  input_set_.fill(0);
  for (const auto& v : variables_)
    if (v.causality == Causality::kInput) state_.inputs[v.slot] = v.start;
  start_time_ = 0.0;
  return Status::kOk;
}

}  // namespace mobarm::fmu
