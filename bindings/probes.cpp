// SPDX-License-Identifier: BSD-3-Clause
// Benchmark probes (private): the same work timed inside C++, so that bench/bench_python.py reports
// ratios measured in one process.
#include <chrono>
#include <vector>

#include "common.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/robot_plant.hpp"

namespace mobarm::bindings {

void bind_probes(py::module_& m) {
  using Manipulator = robot::MobileManipulator<double>;
  using Plant = robot::RobotPlant<double>;
  m.def(
      "_noop", [] {}, "A trivial function: the cost of a bare pybind11 call.");
  m.def(
      "_time_core_run",
      [](const py::object& scenario, std::optional<double> duration_s) {
        const robot::Scenario s = scenario_arg(scenario);
        auto robot = unwrap(Manipulator::create(s));
        py::gil_scoped_release release;
        const auto start = std::chrono::steady_clock::now();
        double sink = 0.0;
        robot.run(duration_s.value_or(s.duration_s),
                  [&](const robot::Signals<double>& r) noexcept { sink += r.pose[0]; });
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        return sink == sink ? wall : -wall;
      },
      py::arg("scenario"), py::arg("duration_s") = py::none(), "Seconds for robot.run() in C++ with a no-op sink.");
  m.def(
      "_time_plant_run",
      [](const py::object& scenario, long steps) {
        auto plant = unwrap(Plant::create(scenario_arg(scenario).robot.plant));
        plant.reset(kinematics::Pose<double>{}, {0.0, 0.0, 0.0, 0.0});
        robot::PlantInputs<double> in;
        in.voltage_right = 1.0;
        in.voltage_left = 0.8;
        in.servo_command = {1000.0, 1000.0, 1000.0, 1000.0};
        std::vector<double> out(static_cast<std::size_t>(steps) * 10);
        py::gil_scoped_release release;
        const auto start = std::chrono::steady_clock::now();
        for (long k = 0; k < steps; ++k) {
          plant.step(in);
          const auto& o = plant.outputs();
          double* row = out.data() + 10 * k;
          row[0] = o.wheel_speed_right;
          row[1] = o.wheel_speed_left;
          for (int j = 0; j < 4; ++j) row[2 + j] = o.joint_angle[j];
          row[6] = o.pose.x;
          row[7] = o.pose.y;
          row[8] = o.pose.theta;
          row[9] = o.pose.heading;
        }
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      },
      py::arg("scenario"), py::arg("steps"), "Seconds for workload W through RobotPlant in C++ (outputs stored).");
}

}  // namespace mobarm::bindings
