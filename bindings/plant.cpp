// SPDX-License-Identifier: BSD-3-Clause
// The plant-only robot (RobotPlant), its inputs' and outputs' schemas, and its stepper.
// Marshalling only: the schemas are robot/robot_plant.hpp's.
#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "common.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/robot_plant.hpp"
#include "runs.hpp"
#include "steppers.hpp"

namespace mobarm::bindings {
namespace {

using robot::Scenario;
using Manipulator = robot::MobileManipulator<double>;
using Plant = robot::RobotPlant<double>;

struct PyPlant {
  Plant plant;
  BusyFlag busy;
  robot::PlantInputs<double> inputs;  // what step() without arguments applies (the `inputs` view)
  explicit PyPlant(Plant&& p) : plant(std::move(p)) {}
  BusyFlag::Hold hold() { return {busy, "RobotPlant"}; }
};

// The zero-copy views below read these structs as arrays of doubles, the components of their
// schemas in order (tests/robot/test_robot_plant.cpp checks the order).
constexpr py::ssize_t kInputWidth =
    py::ssize_t(plant_width<robot::PlantInputs<double>>(robot::plant_input_fields<double>()));
constexpr py::ssize_t kOutputWidth =
    py::ssize_t(plant_width<robot::PlantOutputs<double>>(robot::plant_output_fields<double>()));
static_assert(sizeof(robot::PlantInputs<double>) == std::size_t(kInputWidth) * sizeof(double));
static_assert(sizeof(robot::PlantOutputs<double>) == std::size_t(kOutputWidth) * sizeof(double));

/// The plant inputs component by component as the schema names them ("voltages[right]", ...,
/// "servo_commands[gripper]"), in PlantInputs' memory order (what the inputs view relies on).
const std::array<std::string, kInputWidth>& plant_input_names() {
  static const auto names = [] {
    std::array<std::string, kInputWidth> out;
    std::size_t i = 0;
    std::apply(
        [&](const auto&... f) {
          (
              [&] {
                constexpr std::size_t n = robot::plant_width_v<decltype(f), robot::PlantInputs<double>>;
                for (std::size_t k = 0; k < n; ++k)
                  out[i++] = std::string(f.name) + "[" + std::string(f.labels[k]) + "]";
              }(),
              ...);
        },
        robot::plant_input_fields<double>());
    return out;
  }();
  return names;
}

PyObject* step_plant(PyObject* self, PyObject* const* args, size_t nargsf, PyObject* kwnames) {
  auto& s = *reinterpret_cast<Stepper*>(self);
  auto& p = *static_cast<PyPlant*>(s.target);
  const Py_ssize_t n = PyVectorcall_NARGS(nargsf);
  const auto& names = plant_input_names();
  if ((kwnames && PyTuple_GET_SIZE(kwnames)) || (n != 0 && n != kInputWidth)) {
    std::string listed;
    for (const auto& name : names) listed += (listed.empty() ? "" : ", ") + name;
    PyErr_SetString(PyExc_TypeError, ("step(): expected no arguments (the inputs view) or " +
                                      std::to_string(kInputWidth) + " numbers (" + listed + ")")
                                         .c_str());
    return nullptr;
  }
  double v[kInputWidth];
  for (Py_ssize_t i = 0; i < n; ++i)
    if (!read_number(args[i], names[std::size_t(i)].c_str(), v[i])) return nullptr;
  if (!p.busy.try_acquire()) {
    PyErr_SetString(PyExc_RuntimeError, BusyFlag::in_use_message("RobotPlant").c_str());
    return nullptr;
  }
  // Written as the inputs view writes them: the record is kInputWidth doubles in schema order.
  if (n == kInputWidth) std::copy(v, v + kInputWidth, reinterpret_cast<double*>(&p.inputs));
  const std::uint32_t faults = p.plant.step(p.inputs);
  p.busy.release();
  return PyLong_FromUnsignedLong(faults);
}

}  // namespace

void bind_plant(py::module_& m) {
  py::class_<PyPlant>(m, "RobotPlant",
                      "The robot without controllers: wheel voltages [V] and servo commands in; wheel speeds\n"
                      "[rad/s], servo angles [rad] and pose out. Close the loop with your own controller.")
      .def(py::init([](const py::object& scenario) {
             return std::make_unique<PyPlant>(
                 unwrap(Plant::create(Manipulator::plant_parameters(scenario_arg(scenario)))));
           }),
           py::arg("scenario") = "paper")
      .def(
          "step",
          [](PyPlant& self) {
            const auto hold = self.hold();
            return self.plant.step(self.inputs);
          },
          "One step with the values in the `inputs` view; returns the fault bits raised. The fast path\n"
          "for a Python controller: write plant.inputs[:] = u (or single entries), step(), read\n"
          "plant.outputs.")
      .def(
          "step",
          [](PyPlant& self, const py::object& voltages_arg, const py::object& servo_commands_arg) {
            const auto voltages = one_row(voltages_arg, "voltages (right, left)", 2);
            const auto servo_commands = one_row(servo_commands_arg, "servo_commands (4)", robot::kServos);
            const auto hold = self.hold();
            robot::PlantInputs<double> in;
            in.voltage_right = voltages[0];
            in.voltage_left = voltages[1];
            for (int j = 0; j < robot::kServos; ++j) in.servo_command[j] = servo_commands[std::size_t(j)];
            return self.plant.step(in);
          },
          py::arg("voltages"), py::arg("servo_commands"),
          "One step with voltages (right, left) [V] and four servo commands; returns the fault bits raised\n"
          "(1: non-finite input, held the last valid one).")
      .def(
          "reset",
          [](PyPlant& self, const py::object& pose_arg, const py::object& joints_arg) {
            const auto pose = one_row(pose_arg, "pose (x, y, heading)", 3);
            const auto joints = one_row(joints_arg, "joint_angles", 4);
            const auto hold = self.hold();
            self.plant.reset(kinematics::Pose<double>::at(pose[0], pose[1], pose[2]),
                             {joints[0], joints[1], joints[2], joints[3]});
          },
          py::arg("pose"), py::arg("joint_angles"),
          "At rest at pose (x, y, heading), servos holding joint_angles [rad]. A non-finite value\n"
          "raises FAULT_NON_FINITE_STATE and freezes the outputs.")
      .def(
          "simulate",
          [](PyPlant& self, const py::object& voltages, const py::object& servo_commands, const py::object& cancel) {
            const auto hold = self.hold();
            Interruption interruption(cancel);
            auto& plant = self.plant;
            const auto u = rows_of(voltages, "voltages (N, 2)", 2);
            const auto c = rows_of(servo_commands, "servo_commands (N, 4)", 4);
            const py::ssize_t n = u.shape(0);
            if (c.shape(0) != n)
              throw ParameterError(Error{ErrorCode::kWrongSize, "servo_commands rows", double(c.shape(0)), double(n)});
            // One (N, k) array per field of the plant's output schema, filled from each step's outputs.
            PlantColumns<robot::PlantOutputs<double>, decltype(robot::plant_output_fields<double>())> columns(
                robot::plant_output_fields<double>(), n);
            py::array_t<std::uint32_t> faults(n);
            const double* pu = u.data();
            const double* pc = c.data();
            std::uint32_t* pf = faults.mutable_data();
            bool interrupted = false;
            {
              py::gil_scoped_release release;
              robot::PlantInputs<double> in;
              for (py::ssize_t k = 0; k < n; ++k) {
                if (k % kTicksPerSignalCheck == kTicksPerSignalCheck - 1 && interruption.poll()) {
                  interrupted = true;
                  break;
                }
                in.voltage_right = pu[2 * k];
                in.voltage_left = pu[2 * k + 1];
                for (int j = 0; j < robot::kServos; ++j) in.servo_command[j] = pc[4 * k + j];
                pf[k] = plant.step(in);
                columns.write(k, plant.outputs());
              }
            }
            if (interrupted) interruption.raise("simulate");
            py::dict out = columns.dict();
            out["faults"] = faults;
            return out;
          },
          py::arg("voltages"), py::arg("servo_commands"), py::arg("cancel") = py::none(),
          ("Open-loop run (python-control's forced_response for the robot): row k of voltages (N, 2) [V]\n"
           "and servo_commands (N, 4) is applied at step k; returns the outputs after each step, one\n"
           "(N, k) array per plant output (" +
           plant_fields_text<robot::PlantOutputs<double>>(robot::plant_output_fields<double>(), "N") +
           "), and faults (N,).\nRuns in C++ with the GIL released; Ctrl-C or setting `cancel` stops it.")
              .c_str())
      .def(
          "stepper", [](const py::object& self) { return make_stepper(self, &self.cast<PyPlant&>(), step_plant); },
          "The step as a native callable for per-step loops: step = plant.stepper(); then step(vr, vl,\n"
          "c0, c1, c2, c3) with six numbers, or step() with the `inputs` view; returns the fault bits.\n"
          "Costs about one bare call more than the C++ step.")
      .def_property_readonly(
          "inputs",
          [](py::object self) {
            auto& p = self.cast<PyPlant&>();
            return double_view(self, &p.inputs.voltage_right, kInputWidth, true);
          },
          ("Writable float64 view (" + std::to_string(kInputWidth) + ",) of what step() applies: " +
           plant_fields_text<robot::PlantInputs<double>>(robot::plant_input_fields<double>(), "") + ".")
              .c_str())
      .def_property_readonly(
          "outputs",
          [](py::object self) {
            auto& p = self.cast<PyPlant&>();
            return double_view(self, &p.plant.outputs().wheel_speed_right, kOutputWidth, false);
          },
          ("Read-only float64 view (" + std::to_string(kOutputWidth) +
           ",) of the measurements, updated in place by every step: " +
           plant_fields_text<robot::PlantOutputs<double>>(robot::plant_output_fields<double>(), "") + ".")
              .c_str())
      .def_property_readonly(
          "wheel_speeds",
          [](PyPlant& self) {
            const auto hold = self.hold();
            const auto& p = self.plant;
            return Eigen::Vector2d(p.outputs().wheel_speed_right, p.outputs().wheel_speed_left);
          },
          "Wheel speeds (right, left) [rad/s].")
      .def_property_readonly(
          "joint_angles",
          [](PyPlant& self) {
            const auto hold = self.hold();
            const auto& p = self.plant;
            const auto& a = p.outputs().joint_angle;
            return Eigen::Vector4d(a[0], a[1], a[2], a[3]);
          },
          "Servo angles (theta1, theta2, theta3, gripper) [rad].")
      .def_property_readonly(
          "pose",
          [](PyPlant& self) {
            const auto hold = self.hold();
            const auto& p = self.plant;
            const auto& q = p.outputs().pose;
            return Eigen::Vector4d(q.x, q.y, q.theta, q.heading);
          },
          "Pose (x [m], y [m], theta wrapped [rad], heading continuous [rad]).")
      .def(
          "servo_command_for",
          [](PyPlant& self, const py::object& joint, const py::object& angle) {
            const auto joint_index = static_cast<int>(count_arg("joint", joint, 0, robot::kServos - 1));
            const double value = real_arg("angle", angle);
            const auto hold = self.hold();
            return self.plant.servo_command_for(joint_index, value);
          },
          py::arg("joint"), py::arg("angle"), "Steady servo command that holds `angle` [rad] on joint 0..3.")
      .def_property_readonly(
          "faults",
          [](PyPlant& self) {
            const auto hold = self.hold();
            return self.plant.faults();
          },
          "Fault bits raised so far (FAULT_*).");

  const auto plant_fields = [](const auto& fields) {
    py::list out;
    robot::for_each_plant_field(fields, [&](const auto& f) {
      py::list labels;
      for (auto l : f.labels)
        if (!l.empty()) labels.append(std::string(l));
      out.append(py::make_tuple(std::string(f.name), std::string(f.signal), std::string(f.unit),
                                std::string(f.description), labels));
    });
    return out;
  };
  m.def(
      "plant_input_fields", [plant_fields] { return plant_fields(robot::plant_input_fields<double>()); },
      "The plant's inputs as (name, signal, unit, description, component labels), in the order of\n"
      "RobotPlant.inputs.");
  m.def(
      "plant_output_fields", [plant_fields] { return plant_fields(robot::plant_output_fields<double>()); },
      "The plant's outputs as (name, signal, unit, description, component labels), in the order of\n"
      "RobotPlant.outputs; RobotPlant.simulate returns one (N, k) array per field by name.");
}

}  // namespace mobarm::bindings
