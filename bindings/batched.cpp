// SPDX-License-Identifier: BSD-3-Clause
// mobarm.BatchedRobotPlant and mobarm.BatchedRobot: many robots stepped together
// (robot/batched/batched_plant.hpp; robot/batched/batched_manipulator.hpp at the setpoints level) in batches of
// robot::kBatchRobots; the last batch is filled with copies of the last robot, whose lanes are
// stepped and never shown.  One template serves both classes: they differ only in what a step
// reads (plant inputs, or the setpoints the inner PI laws track) and in the plant inputs the loops
// report back.
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <optional>
#include <type_traits>
#include <vector>

#include "common.hpp"
#include "mobarm/host/parallel.hpp"
#include "mobarm/robot/batched/batched_manipulator.hpp"
#include "mobarm/robot/batched/batched_plant.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"

namespace mobarm::bindings {
namespace {

constexpr int kLanes = robot::kBatchRobots;
using Plants = robot::BatchedRobotPlant<double, kLanes>;
using Loops = robot::BatchedManipulator<double, kLanes>;
// A batch of 16 holds its delay rings (about 256 KiB); 16384 robots are 1024 of them.
constexpr std::int64_t kMaxRobots = 16384;
// Records of simulate() are refused above this many bytes.
constexpr double kMaxSimulateBytes = 4.0 * 1024 * 1024 * 1024;
constexpr std::int64_t kStepsPerSignalCheck = 2000;

template <class Core>
constexpr bool kWithLoops = std::is_same_v<Core, Loops>;
// What simulate() records, from the plant's schemas: every output, and the inputs the loops computed.
using OutputColumns = PlantColumns<robot::PlantOutputs<double>, decltype(robot::plant_output_fields<double>())>;
using InputColumns = PlantColumns<robot::PlantInputs<double>, decltype(robot::plant_input_fields<double>())>;
// Doubles recorded per robot and step.
template <class Core>
constexpr double kRecordDoubles =
    double(plant_width<robot::PlantOutputs<double>>(robot::plant_output_fields<double>()) +
           (kWithLoops<Core> ? plant_width<robot::PlantInputs<double>>(robot::plant_input_fields<double>()) : 0));

Plants& plants_of(Plants& b) { return b; }
Plants& plants_of(Loops& b) { return b.plant(); }

template <class Core>
struct PyBatched {
  static constexpr const char* kName = kWithLoops<Core> ? "BatchedRobot" : "BatchedRobotPlant";
  std::vector<std::unique_ptr<Core>> batches;
  std::int64_t robots = 0;
  BusyFlag busy;
  BusyFlag::Hold hold() { return BusyFlag::Hold(busy, kName); }
  Core& batch_of(std::int64_t i) { return *batches[static_cast<std::size_t>(i / kLanes)]; }
  static int lane_of(std::int64_t i) { return static_cast<int>(i % kLanes); }
  std::uint32_t faults(std::int64_t i) { return plants_of(batch_of(i)).faults(lane_of(i)); }
};

/// A (T, n, k) block of inputs read in place: float64 arrays with any strides (a broadcast view of
/// one row for every step and robot costs no copy), other real dtypes converted once.
struct Block {
  py::array owner;  // keeps the memory alive while the GIL is released
  const char* base = nullptr;
  py::ssize_t stride[3] = {0, 0, 0};
  py::ssize_t steps = 0;
  [[nodiscard]] double at(std::int64_t k, std::int64_t i, int c) const noexcept {
    double v;
    std::memcpy(&v, base + k * stride[0] + i * stride[1] + c * stride[2], sizeof v);
    return v;
  }
};

/// The (T, n, k) block `values`, or a ParameterError naming `name`.  The shape and the size of the
/// record it implies are checked before anything is converted.
Block block_of(const py::handle& values, const char* name, std::int64_t n, py::ssize_t k, std::int64_t decimation,
               double record_doubles) {
  auto raw = py::array::ensure(values);
  if (!raw) {
    PyErr_Clear();
    reject_argument(name, values, "an array of numbers");
  }
  require_real_numbers(raw, values, name);
  if (raw.ndim() != 3) throw ParameterError(Error{ErrorCode::kWrongSize, name, static_cast<double>(raw.ndim()), 3.0});
  if (raw.shape(1) != n)
    throw ParameterError(Error{ErrorCode::kWrongSize, name, static_cast<double>(raw.shape(1)), double(n)});
  if (raw.shape(2) != k)
    throw ParameterError(Error{ErrorCode::kWrongSize, name, static_cast<double>(raw.shape(2)), double(k)});
  const double rows = std::ceil(double(raw.shape(0)) / double(decimation));
  const double bytes = rows * double(n) * record_doubles * 8.0;
  if (bytes > kMaxSimulateBytes)
    throw ParameterError(Error{ErrorCode::kExceedsCapacity, "simulate record bytes", bytes, kMaxSimulateBytes});
  if (!py::array_t<double>::check_(raw)) {  // another dtype or byte order: one converted copy
    raw = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(raw);
    if (!raw) throw py::error_already_set();
  }
  Block b;
  b.base = static_cast<const char*>(raw.data());
  for (int d = 0; d < 3; ++d) b.stride[d] = raw.strides(d);
  b.steps = raw.shape(0);
  b.owner = std::move(raw);
  return b;
}

/// Rows of k per robot: (n, k), or one row (k,) for every robot.
std::vector<double> per_robot(const py::handle& values, const char* name, std::int64_t n, py::ssize_t k) {
  const auto a = rows_of(values, name, k);
  if (a.shape(0) != 1 && a.shape(0) != n)
    throw ParameterError(Error{ErrorCode::kWrongSize, name, static_cast<double>(a.shape(0)), double(n)});
  std::vector<double> out(static_cast<std::size_t>(n * k));
  for (std::int64_t i = 0; i < n; ++i)
    for (py::ssize_t c = 0; c < k; ++c) out[std::size_t(i * k + c)] = a.at(a.shape(0) == 1 ? 0 : i, c);
  return out;
}

lanes::InstructionLevel level_arg(const py::handle& value) {
  if (!py::isinstance<py::str>(value))
    reject_argument("instruction_level", value, "'build', 'x86-64-v3' or 'x86-64-v4'");
  const auto text = value.cast<std::string>();
  for (auto level :
       {lanes::InstructionLevel::kBuild, lanes::InstructionLevel::kX86_64_V3, lanes::InstructionLevel::kX86_64_V4})
    if (text == lanes::name(level)) return level;
  reject_argument("instruction_level", value, "'build', 'x86-64-v3' or 'x86-64-v4'");
}

/// Where simulate() reads (T, n, 2) and (T, n, 4) commands and writes its records.
struct Records {
  const Block* wheel = nullptr;  // voltages or wheel-speed references
  const Block* joint = nullptr;  // servo commands or joint references
  std::int64_t decimation = 1;   // outputs after steps 0, d, 2d, ...
  OutputColumns* outputs = nullptr;
  InputColumns* inputs = nullptr;  // the loops' plant inputs (BatchedRobot only)
};

/// Steps `steps` ticks of batch `b`, reading and writing `io`; stops early when `halt()` says so.
template <class Core, class Halt>
void run_batch(PyBatched<Core>& self, std::size_t b, std::int64_t steps, const Records& io, Halt&& halt) {
  const std::int64_t n = self.robots;
  std::conditional_t<kWithLoops<Core>, typename Loops::Setpoints, Plants::Inputs> in;
  Core& batch = *self.batches[b];
  const std::int64_t base = std::int64_t(b) * kLanes;
  const int used = static_cast<int>(std::min<std::int64_t>(kLanes, n - base));
  for (std::int64_t k = 0; k < steps; ++k) {
    if (k % kStepsPerSignalCheck == kStepsPerSignalCheck - 1 && halt()) return;
    for (int l = 0; l < used; ++l) {
      const std::int64_t i = base + l;
      if constexpr (kWithLoops<Core>) {
        in.wheel_reference_right[l] = io.wheel->at(k, i, 0);
        in.wheel_reference_left[l] = io.wheel->at(k, i, 1);
        for (int j = 0; j < robot::kServos; ++j) in.joint_reference[j][l] = io.joint->at(k, i, j);
      } else {
        in.voltage_right[l] = io.wheel->at(k, i, 0);
        in.voltage_left[l] = io.wheel->at(k, i, 1);
        for (int j = 0; j < robot::kServos; ++j) in.servo_command[j][l] = io.joint->at(k, i, j);
      }
    }
    batch.step(in);
    if (k % io.decimation != 0) continue;
    const auto& plants = plants_of(batch);
    for (int l = 0; l < used; ++l) {
      const std::int64_t row = (k / io.decimation) * n + base + l;
      io.outputs->write(row, plants.measurement(l));
      if constexpr (kWithLoops<Core>) io.inputs->write(row, plants.applied_input(l));
    }
  }
}

/// One batch from robots [base, base + kLanes) (past n: copies of the last robot).
template <class Core>
std::unique_ptr<Core> configured(const std::vector<robot::Scenario>& scenarios,
                                 const std::vector<robot::RobotPlantParameters>& params, std::int64_t base) {
  const auto n = static_cast<std::int64_t>(scenarios.size());
  const auto index = [&](int l) { return std::size_t(std::min(base + l, n - 1)); };
  auto batch = std::make_unique<Core>();
  std::optional<Error> e;
  int failed = -1;
  if constexpr (kWithLoops<Core>) {
    // Heap-held: a batch's scenarios with their waypoint and target tables are too large for the stack.
    auto lanes = std::make_unique<std::array<robot::Scenario, kLanes>>();
    for (int l = 0; l < kLanes; ++l) (*lanes)[l] = scenarios[index(l)];
    e = batch->configure(*lanes, /*every_encoder=*/false);
    failed = batch->failed_robot();
  } else {
    std::array<robot::RobotPlantParameters, kLanes> lanes;
    for (int l = 0; l < kLanes; ++l) lanes[l] = params[index(l)];
    e = batch->configure(lanes);
    failed = batch->failed_robot();
  }
  if (e) {
    const std::int64_t robot = std::min<std::int64_t>(base + failed, n - 1);
    throw BadArgument("scenarios[" + std::to_string(robot) + "]: " + describe(*e));
  }
  return batch;
}

template <class Core>
std::unique_ptr<PyBatched<Core>> make_batched(const py::object& scenarios) {
  if (py::isinstance<py::str>(scenarios) || py::isinstance<py::dict>(scenarios) ||
      !py::isinstance<py::sequence>(scenarios))
    reject_argument("scenarios", scenarios, "a list of scenarios (preset names or dicts)");
  const auto list = py::reinterpret_borrow<py::sequence>(scenarios);
  const auto n = static_cast<std::int64_t>(py::len(list));
  if (n < 1 || n > kMaxRobots)
    throw BadArgument("len(scenarios) = " + std::to_string(n) + ": must lie in [1, " + std::to_string(kMaxRobots) +
                      "]");
  std::vector<robot::Scenario> parsed;
  std::vector<robot::RobotPlantParameters> params;
  parsed.reserve(std::size_t(n));
  params.reserve(std::size_t(n));
  for (std::int64_t i = 0; i < n; ++i) {
    try {
      parsed.push_back(scenario_arg(list[i]));
      params.push_back(robot::MobileManipulator<double>::plant_parameters(parsed.back()));
    } catch (const std::exception& e) {
      throw BadArgument("scenarios[" + std::to_string(i) + "]: " + e.what());
    }
  }
  auto self = std::make_unique<PyBatched<Core>>();
  self->robots = n;
  for (std::int64_t base = 0; base < n; base += kLanes) self->batches.push_back(configured<Core>(parsed, params, base));
  // Every batch's delays must equal the first's (configure() checks within a batch).
  for (std::size_t b = 1; b < self->batches.size(); ++b) {
    std::array<robot::RobotPlantParameters, 2> pair{params[0], params[b * kLanes]};
    auto check = std::make_unique<robot::BatchedRobotPlant<double, 2>>();
    if (auto e = check->configure(pair))
      throw BadArgument("scenarios[" + std::to_string(b * kLanes) + "]: " + describe(*e));
  }
  return self;
}

template <class Core>
py::dict simulate(PyBatched<Core>& self, const py::object& wheel_arg, const char* wheel_name,
                  const py::object& joint_arg, const char* joint_name, const char* joint_steps_name,
                  const py::object& threads_arg, const py::object& decimation_arg, const py::object& cancel) {
  const std::int64_t n = self.robots;
  const auto threads = static_cast<int>(count_arg("threads", threads_arg, 1, 256));
  const std::int64_t decimation = count_arg("decimation", decimation_arg, 1, std::numeric_limits<std::int64_t>::max());
  const auto wheel = block_of(wheel_arg, wheel_name, n, 2, decimation, kRecordDoubles<Core>);
  const auto joint = block_of(joint_arg, joint_name, n, 4, decimation, kRecordDoubles<Core>);
  const py::ssize_t steps = wheel.steps;
  if (joint.steps != steps)
    throw ParameterError(Error{ErrorCode::kWrongSize, joint_steps_name, double(joint.steps), double(steps)});
  const py::ssize_t rows = steps == 0 ? 0 : (steps - 1) / decimation + 1;
  Interruption interruption(cancel);
  const auto hold = self.hold();
  OutputColumns outputs(robot::plant_output_fields<double>(), {rows, py::ssize_t(n)});
  std::optional<InputColumns> inputs;
  Records io{&wheel, &joint, decimation, &outputs};
  if constexpr (kWithLoops<Core>)
    io.inputs = &inputs.emplace(robot::plant_input_fields<double>(), std::vector<py::ssize_t>{rows, py::ssize_t(n)});
  std::atomic<bool> interrupted{false};
  {
    py::gil_scoped_release release;
    // Only the calling thread (worker 0) may take the GIL to look at Ctrl-C and `cancel`; the
    // others see what it found.
    const auto halt = [&](unsigned worker) {
      if (interrupted.load(std::memory_order_relaxed)) return true;
      if (worker == 0 && interruption.poll()) interrupted = true;
      return interrupted.load(std::memory_order_relaxed);
    };
    host::parallel_for(self.batches.size(), 1, unsigned(threads), halt,
                       [&](std::size_t b, unsigned w) { run_batch(self, b, steps, io, [&] { return halt(w); }); });
  }
  if (interrupted) interruption.raise((std::string(PyBatched<Core>::kName) + ".simulate").c_str());
  py::array_t<std::uint32_t> faults(static_cast<py::ssize_t>(n));
  for (std::int64_t i = 0; i < n; ++i) faults.mutable_at(i) = self.faults(i);
  py::dict out = outputs.dict();
  if (inputs) inputs->dict(out);
  out["faults"] = faults;
  return out;
}

/// What both classes share: len, reset, faults, the instruction level.
template <class Core>
void bind_common(py::class_<PyBatched<Core>>& c, const char* reset_doc) {
  using Self = PyBatched<Core>;
  c.def(py::init(&make_batched<Core>), py::arg("scenarios"))
      .def("__len__", [](Self& self) { return self.robots; })
      .def(
          "reset",
          [](Self& self, const py::object& pose_arg, const py::object& joints_arg) {
            const auto pose = per_robot(pose_arg, "pose (x, y, heading)", self.robots, 3);
            const auto joints = per_robot(joints_arg, "joint_angles", self.robots, 4);
            const auto hold = self.hold();
            for (std::int64_t i = 0; i < self.robots; ++i) {
              const double* p = &pose[std::size_t(3 * i)];
              const double* q = &joints[std::size_t(4 * i)];
              self.batch_of(i).reset(Self::lane_of(i), kinematics::Pose<double>::at(p[0], p[1], p[2]),
                                     {q[0], q[1], q[2], q[3]});
            }
          },
          py::arg("pose"), py::arg("joint_angles"), reset_doc)
      .def_property_readonly(
          "faults",
          [](Self& self) {
            py::array_t<std::uint32_t> out(static_cast<py::ssize_t>(self.robots));
            for (std::int64_t i = 0; i < self.robots; ++i) out.mutable_at(i) = self.faults(i);
            return out;
          },
          "Every robot's fault bits since its reset (FAULT_*), (n,).")
      .def_property_readonly(
          "instruction_level",
          [](Self& self) { return std::string(lanes::name(plants_of(*self.batches.front()).instruction_level())); },
          "The vector code the robots are stepped with: 'x86-64-v4' (AVX-512), 'x86-64-v3' (AVX2, FMA)\n"
          "or 'build' (the package's own level, x86-64 baseline); the widest this CPU has unless chosen.")
      .def(
          "select_instruction_level",
          [](Self& self, const py::object& level_arg_value) {
            const auto level = level_arg(level_arg_value);
            const auto hold = self.hold();
            for (auto& b : self.batches)
              if (auto e = plants_of(*b).select_instruction_level(level)) throw ParameterError(*e);
          },
          py::arg("instruction_level"),
          "Steps with the vector code of 'build', 'x86-64-v3' or 'x86-64-v4' from now on (to compare\n"
          "them); one this CPU lacks is refused. The results agree to rounding (v3 and v4 fuse\n"
          "multiply-adds).");
}

}  // namespace

void bind_batched(py::module_& m) {
  py::class_<PyBatched<Plants>> plants(
      m, "BatchedRobotPlant",
      "Many robots' plants stepped together with vector instructions (AVX-512, AVX2 or the baseline,\n"
      "whichever the CPU has): the robots of RobotPlant, each with its own scenario's parameters,\n"
      "inputs and outputs, equal to len(scenarios) RobotPlants within 1e-12. The scenarios must share\n"
      "dt, the discretisation and the delays (in ticks).");
  bind_common(plants,
              "Every robot at rest at its pose (x, y, heading), servos holding its joint_angles [rad]: rows\n"
              "(n, 3) and (n, 4), or one row for all. A non-finite value raises FAULT_NON_FINITE_STATE for\n"
              "that robot and freezes its outputs.");
  plants.def(
      "simulate",
      [](PyBatched<Plants>& self, const py::object& voltages, const py::object& servo_commands,
         const py::object& threads, const py::object& decimation, const py::object& cancel) {
        return simulate(self, voltages, "voltages (T, n, 2)", servo_commands, "servo_commands (T, n, 4)",
                        "servo_commands steps", threads, decimation, cancel);
      },
      py::arg("voltages"), py::arg("servo_commands"), py::arg("threads") = 1, py::arg("decimation") = 1,
      py::arg("cancel") = py::none(),
      ("Open-loop run of every robot (RobotPlant.simulate for n robots): voltages[k, i] (T, n, 2) [V]\n"
       "and servo_commands[k, i] (T, n, 4) are robot i's inputs at step k; returns the outputs after\n"
       "each step, one (T, n, k) array per plant output (" +
       plant_fields_text<robot::PlantOutputs<double>>(robot::plant_output_fields<double>(), "T, n") +
       "), and every robot's fault bits since its reset, faults (n,).\n"
       "`threads` (1 .. 256) step disjoint batches of " +
       std::to_string(kLanes) +
       " robots in parallel; `decimation` d keeps the\n"
       "outputs after steps 0, d, 2d, ... (ceil(T / d) rows). The inputs are read in place (a\n"
       "broadcast view of one row costs no copy). Runs in C++ with the GIL released; Ctrl-C or\n"
       "setting `cancel` stops it.")
          .c_str());

  py::class_<PyBatched<Loops>> loops(
      m, "BatchedRobot",
      "Many robots at the 'setpoints' command level stepped together: each robot's wheel-speed and\n"
      "joint PI laws (its scenario's gains, voltage limit and servo_reading) in front of a\n"
      "BatchedRobotPlant, equal to len(scenarios) MobileManipulators with command_level =\n"
      "'setpoints' within 1e-12. The scenarios must share dt, the discretisation and the delays.");
  bind_common(loops,
              "Every robot at rest at its pose (x, y, heading), servos holding its joint_angles [rad] (rows\n"
              "(n, 3) and (n, 4), or one row for all), the joint integrators holding the steady servo\n"
              "commands and the wheel integrators at 0 (MobileManipulator.reset's bumpless start). A\n"
              "non-finite value raises FAULT_NON_FINITE_STATE for that robot and freezes its outputs.");
  loops.def(
      "simulate",
      [](PyBatched<Loops>& self, const py::object& wheel_reference, const py::object& joint_reference,
         const py::object& threads, const py::object& decimation, const py::object& cancel) {
        return simulate(self, wheel_reference, "wheel_reference (T, n, 2)", joint_reference,
                        "joint_reference (T, n, 4)", "joint_reference steps", threads, decimation, cancel);
      },
      py::arg("wheel_reference"), py::arg("joint_reference"), py::arg("threads") = 1, py::arg("decimation") = 1,
      py::arg("cancel") = py::none(),
      ("Every robot tracking its references: wheel_reference[k, i] (T, n, 2: right, left) [rad/s] and\n"
       "joint_reference[k, i] (T, n, 4) [rad] are robot i's setpoints at step k; returns the outputs\n"
       "after each step as BatchedRobotPlant.simulate does, plus the plant inputs the laws applied (" +
       plant_fields_text<robot::PlantInputs<double>>(robot::plant_input_fields<double>(), "T, n") +
       "). A non-finite reference reaches the laws as\n"
       "in MobileManipulator: the plant holds its last valid input and raises FAULT_NON_FINITE_INPUT\n"
       "(a PI integrator that took the NaN keeps it until reset). `threads`, `decimation`, Ctrl-C and\n"
       "`cancel` as in BatchedRobotPlant.simulate.")
          .c_str());
}

}  // namespace mobarm::bindings
