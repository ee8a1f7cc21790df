// SPDX-License-Identifier: BSD-3-Clause
// mobarm.BatchedRobotPlant: many robots' plants stepped together (robot/batched_plant.hpp), in
// vectors of 64 robots; the last vector is filled with copies of the last robot, whose lanes are
// stepped and never shown.
#include <memory>
#include <thread>
#include <vector>

#include "common.hpp"
#include "mobarm/robot/batched_plant.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"

namespace mobarm::bindings {
namespace {

constexpr int kLanes = 64;
using Batch = robot::BatchedRobotPlant<double, kLanes>;
// A batch of 64 holds its delay rings (about 1 MiB); 16384 robots are 256 of them.
constexpr std::int64_t kMaxRobots = 16384;
// Records of simulate(): 12 doubles per robot and step, refused above the record limit's bytes.
constexpr double kMaxSimulateBytes = 4.0 * 1024 * 1024 * 1024;
constexpr std::int64_t kStepsPerSignalCheck = 2000;

struct PyBatchedPlant {
  std::vector<std::unique_ptr<Batch>> batches;
  std::int64_t robots = 0;
  BusyFlag busy;
  BusyFlag::Hold hold() { return BusyFlag::Hold(busy, "BatchedRobotPlant"); }
  Batch& batch_of(std::int64_t i) { return *batches[static_cast<std::size_t>(i / kLanes)]; }
  static int lane_of(std::int64_t i) { return static_cast<int>(i % kLanes); }
};

/// A (T, n, k) C-contiguous float64 array, or a ParameterError naming `name`.  The shape and the
/// size of the records it implies are checked before anything is converted (a broadcast view of
/// 10^7 steps would otherwise be copied whole first).
py::array_t<double, py::array::c_style | py::array::forcecast> block_of(const py::handle& values, const char* name,
                                                                        std::int64_t n, py::ssize_t k) {
  const auto raw = py::array::ensure(values);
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
  const double bytes = double(raw.shape(0)) * double(n) * 12.0 * 8.0;
  if (bytes > kMaxSimulateBytes)
    throw ParameterError(Error{ErrorCode::kExceedsCapacity, "simulate record bytes (T x n x 12 x 8)", bytes,
                               kMaxSimulateBytes});
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(raw);
  if (!a) throw py::error_already_set();
  return a;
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
  if (!py::isinstance<py::str>(value)) reject_argument("instruction_level", value, "'build', 'x86-64-v3' or 'x86-64-v4'");
  const auto text = value.cast<std::string>();
  for (auto level : {lanes::InstructionLevel::kBuild, lanes::InstructionLevel::kX86_64_V3,
                     lanes::InstructionLevel::kX86_64_V4})
    if (text == lanes::name(level)) return level;
  reject_argument("instruction_level", value, "'build', 'x86-64-v3' or 'x86-64-v4'");
}

/// Steps `steps` ticks of batches [first, last) from the rows of u and c (T, n, k), writing the
/// outputs; stops early when `stop` is set.  Returns the steps done.
std::int64_t run_batches(PyBatchedPlant& self, std::size_t first, std::size_t last, std::int64_t steps,
                         const double* u, const double* c, double* speeds, double* angles, double* joints,
                         double* pose, const std::atomic<bool>& stop, Interruption* interruption,
                         std::atomic<bool>& interrupted) {
  const std::int64_t n = self.robots;
  Batch::Inputs in;
  for (std::int64_t k = 0; k < steps; ++k) {
    if (k % kStepsPerSignalCheck == kStepsPerSignalCheck - 1) {
      if (interruption && interruption->poll()) interrupted = true;
      if (stop.load(std::memory_order_relaxed) || interrupted.load(std::memory_order_relaxed)) return k;
    }
    for (std::size_t b = first; b < last; ++b) {
      Batch& batch = *self.batches[b];
      const std::int64_t base = std::int64_t(b) * kLanes;
      const int used = static_cast<int>(std::min<std::int64_t>(kLanes, n - base));
      for (int l = 0; l < used; ++l) {
        const std::int64_t row = k * n + base + l;
        in.voltage_right[l] = u[2 * row];
        in.voltage_left[l] = u[2 * row + 1];
        for (int j = 0; j < robot::kServos; ++j) in.servo_command[j][l] = c[4 * row + j];
      }
      batch.step(in);
      const auto& o = batch.outputs();
      for (int l = 0; l < used; ++l) {
        const std::int64_t row = k * n + base + l;
        speeds[2 * row] = o.wheel_speed_right[l];
        speeds[2 * row + 1] = o.wheel_speed_left[l];
        angles[2 * row] = o.wheel_angle[0][l];
        angles[2 * row + 1] = o.wheel_angle[1][l];
        for (int j = 0; j < robot::kServos; ++j) joints[4 * row + j] = o.joint_angle[j][l];
        pose[4 * row] = o.x[l];
        pose[4 * row + 1] = o.y[l];
        pose[4 * row + 2] = o.theta[l];
        pose[4 * row + 3] = o.heading[l];
      }
    }
  }
  return steps;
}

}  // namespace

void bind_batched(py::module_& m) {
  py::class_<PyBatchedPlant>(
      m, "BatchedRobotPlant",
      "Many robots' plants stepped together with vector instructions (AVX-512, AVX2 or the baseline,\n"
      "whichever the CPU has): the robots of RobotPlant, each with its own scenario's parameters,\n"
      "inputs and outputs, equal to len(scenarios) RobotPlants within 1e-12. The scenarios must share\n"
      "dt, the discretisation and the delays (in ticks).")
      .def(py::init([](const py::object& scenarios) {
             if (py::isinstance<py::str>(scenarios) || py::isinstance<py::dict>(scenarios) ||
                 !py::isinstance<py::sequence>(scenarios))
               reject_argument("scenarios", scenarios, "a list of scenarios (preset names or dicts)");
             const auto list = py::reinterpret_borrow<py::sequence>(scenarios);
             const auto n = static_cast<std::int64_t>(py::len(list));
             if (n < 1 || n > kMaxRobots)
               throw BadArgument("len(scenarios) = " + std::to_string(n) + ": must lie in [1, " +
                                 std::to_string(kMaxRobots) + "]");
             std::vector<robot::RobotPlantParameters> params;
             params.reserve(std::size_t(n));
             for (std::int64_t i = 0; i < n; ++i) {
               try {
                 params.push_back(robot::MobileManipulator<double>::plant_parameters(scenario_arg(list[i])));
               } catch (const std::exception& e) {
                 throw BadArgument("scenarios[" + std::to_string(i) + "]: " + e.what());
               }
             }
             auto self = std::make_unique<PyBatchedPlant>();
             self->robots = n;
             for (std::int64_t base = 0; base < n; base += kLanes) {
               std::array<robot::RobotPlantParameters, kLanes> lanes;
               for (int l = 0; l < kLanes; ++l) lanes[l] = params[std::size_t(std::min(base + l, n - 1))];
               auto batch = std::make_unique<Batch>();
               if (auto e = batch->configure(lanes)) {
                 const std::int64_t robot = std::min<std::int64_t>(base + batch->failed_robot(), n - 1);
                 throw BadArgument("scenarios[" + std::to_string(robot) + "]: " + describe(*e));
               }
               self->batches.push_back(std::move(batch));
             }
             // Every batch's delays must equal the first's (configure() checks within a batch).
             for (std::size_t b = 1; b < self->batches.size(); ++b) {
               std::array<robot::RobotPlantParameters, 2> pair{params[0], params[b * kLanes]};
               auto check = std::make_unique<robot::BatchedRobotPlant<double, 2>>();
               if (auto e = check->configure(pair))
                 throw BadArgument("scenarios[" + std::to_string(b * kLanes) + "]: " + describe(*e));
             }
             return self;
           }),
           py::arg("scenarios"))
      .def("__len__", [](PyBatchedPlant& self) { return self.robots; })
      .def(
          "reset",
          [](PyBatchedPlant& self, const py::object& pose_arg, const py::object& joints_arg) {
            const auto pose = per_robot(pose_arg, "pose (x, y, heading)", self.robots, 3);
            const auto joints = per_robot(joints_arg, "joint_angles", self.robots, 4);
            const auto hold = self.hold();
            for (std::int64_t i = 0; i < self.robots; ++i) {
              const double* p = &pose[std::size_t(3 * i)];
              const double* q = &joints[std::size_t(4 * i)];
              self.batch_of(i).reset(PyBatchedPlant::lane_of(i), kinematics::Pose<double>::at(p[0], p[1], p[2]),
                                     {q[0], q[1], q[2], q[3]});
            }
          },
          py::arg("pose"), py::arg("joint_angles"),
          "Every robot at rest at its pose (x, y, heading), servos holding its joint_angles [rad]: rows\n"
          "(n, 3) and (n, 4), or one row for all. A non-finite value raises FAULT_NON_FINITE_STATE for\n"
          "that robot and freezes its outputs.")
      .def(
          "simulate",
          [](PyBatchedPlant& self, const py::object& voltages, const py::object& servo_commands,
             const py::object& threads_arg, const py::object& cancel) {
            const std::int64_t n = self.robots;
            const auto u = block_of(voltages, "voltages (T, n, 2)", n, 2);
            const auto c = block_of(servo_commands, "servo_commands (T, n, 4)", n, 4);
            const py::ssize_t steps = u.shape(0);
            if (c.shape(0) != steps)
              throw ParameterError(Error{ErrorCode::kWrongSize, "servo_commands steps", double(c.shape(0)), double(steps)});
            const auto threads = static_cast<int>(count_arg("threads", threads_arg, 1, 256));
            Interruption interruption(cancel);
            const auto hold = self.hold();
            py::array_t<double> speeds({steps, py::ssize_t(n), py::ssize_t(2)}),
                angles({steps, py::ssize_t(n), py::ssize_t(2)}), joints({steps, py::ssize_t(n), py::ssize_t(4)}),
                pose({steps, py::ssize_t(n), py::ssize_t(4)});
            std::atomic<bool> stop{false}, interrupted{false};
            {
              py::gil_scoped_release release;
              const std::size_t batches = self.batches.size();
              const std::size_t workers = std::min<std::size_t>(std::size_t(threads), batches);
              std::vector<std::thread> others;
              const auto range = [&](std::size_t w) { return std::pair{w * batches / workers, (w + 1) * batches / workers}; };
              const auto work = [&](std::size_t w, Interruption* poll) {
                const auto [first, last] = range(w);
                if (run_batches(self, first, last, steps, u.data(), c.data(), speeds.mutable_data(),
                                angles.mutable_data(), joints.mutable_data(), pose.mutable_data(), stop, poll,
                                interrupted) < steps)
                  stop = true;
              };
              for (std::size_t w = 1; w < workers; ++w) others.emplace_back(work, w, nullptr);
              work(0, &interruption);  // this thread also answers Ctrl-C and `cancel`
              for (auto& t : others) t.join();
            }
            if (interrupted) interruption.raise("BatchedRobotPlant.simulate");
            py::array_t<std::uint32_t> faults(static_cast<py::ssize_t>(n));
            for (std::int64_t i = 0; i < n; ++i) faults.mutable_at(i) = self.batch_of(i).faults(PyBatchedPlant::lane_of(i));
            py::dict out;
            out["wheel_speeds"] = speeds;
            out["wheel_angles"] = angles;
            out["joint_angles"] = joints;
            out["pose"] = pose;
            out["faults"] = faults;
            return out;
          },
          py::arg("voltages"), py::arg("servo_commands"), py::arg("threads") = 1, py::arg("cancel") = py::none(),
          "Open-loop run of every robot (RobotPlant.simulate for n robots): voltages[k, i] (T, n, 2) [V]\n"
          "and servo_commands[k, i] (T, n, 4) are robot i's inputs at step k; returns the outputs after\n"
          "each step as wheel_speeds (T, n, 2), wheel_angles (T, n, 2), joint_angles (T, n, 4), pose\n"
          "(T, n, 4: x, y, theta, heading) and every robot's fault bits since its reset, faults (n,).\n"
          "`threads` (1 .. 256) step disjoint groups of 64 robots in parallel. Runs in C++ with the GIL\n"
          "released; Ctrl-C or setting `cancel` stops it.")
      .def_property_readonly(
          "faults",
          [](PyBatchedPlant& self) {
            py::array_t<std::uint32_t> out(static_cast<py::ssize_t>(self.robots));
            for (std::int64_t i = 0; i < self.robots; ++i)
              out.mutable_at(i) = self.batch_of(i).faults(PyBatchedPlant::lane_of(i));
            return out;
          },
          "Every robot's fault bits since its reset (FAULT_*), (n,).")
      .def_property_readonly(
          "instruction_level",
          [](PyBatchedPlant& self) { return std::string(lanes::name(self.batches.front()->instruction_level())); },
          "The vector code the robots are stepped with: 'x86-64-v4' (AVX-512), 'x86-64-v3' (AVX2, FMA)\n"
          "or 'build' (the package's own level, x86-64 baseline); the widest this CPU has unless chosen.")
      .def(
          "select_instruction_level",
          [](PyBatchedPlant& self, const py::object& level_arg_value) {
            const auto level = level_arg(level_arg_value);
            const auto hold = self.hold();
            for (auto& b : self.batches)
              if (auto e = b->select_instruction_level(level)) throw ParameterError(*e);
          },
          py::arg("instruction_level"),
          "Steps with the vector code of 'build', 'x86-64-v3' or 'x86-64-v4' from now on (to compare\n"
          "them); one this CPU lacks is refused. The results agree to rounding (v3 and v4 fuse\n"
          "multiply-adds).");
}

}  // namespace mobarm::bindings
