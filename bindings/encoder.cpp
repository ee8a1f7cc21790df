// SPDX-License-Identifier: BSD-3-Clause
// One wheel encoder (robot/encoder.hpp) on its own, as the scenario's sensors.encoder.* fields
// describe it.
#include "mobarm/robot/encoder.hpp"
#include "common.hpp"
#include "mobarm/robot/scenario.hpp"

namespace mobarm::bindings {

using robot::Scenario;

void bind_encoder(py::module_& m) {
  using PyEncoder = robot::Encoder<double>;
  py::class_<PyEncoder>(m, "Encoder",
                        "One wheel encoder as the scenario's sensors.encoder.* fields describe it, at the\n"
                        "scenario's dt: the count from the continuous wheel angle and the speed estimate.")
      .def(py::init([](const py::object& scenario) {
             const Scenario s = scenario_arg(scenario);
             return unwrap(PyEncoder::create(s.robot.sensors, s.robot.plant.dt));
           }),
           py::arg("scenario") = "paper")
      .def(
          "run",
          [](PyEncoder& self, const py::object& wheel_angle, const py::object& voltage) {
            const auto a = column_of(wheel_angle, "wheel_angle (N,)");
            const auto u = column_of(voltage, "voltage (N,)");
            const py::ssize_t n = a.shape(0);
            if (u.shape(0) != n)
              throw ParameterError(Error{ErrorCode::kWrongSize, "voltage rows", double(u.shape(0)), double(n)});
            const double *pa = a.data(), *pu = u.data();
            // 1e12 rad is 1.6e11 turns: beyond it a double no longer resolves an edge of any disk.
            constexpr double kMaxAngle = 1e12;
            for (py::ssize_t k = 0; k < n; ++k) {
              if (!(std::abs(pa[k]) <= kMaxAngle))
                reject_argument(("wheel_angle[" + std::to_string(k) + "]").c_str(), py::float_(pa[k]),
                                "a finite angle within +-1e12 rad");
              if (!std::isfinite(pu[k]))
                reject_argument(("voltage[" + std::to_string(k) + "]").c_str(), py::float_(pu[k]), "a finite number");
            }
            py::array_t<std::int64_t> count(n);
            py::array_t<double> speed(n);
            std::int64_t* pc = count.mutable_data();
            double* ps = speed.mutable_data();
            {
              py::gil_scoped_release release;
              for (py::ssize_t k = 0; k < n; ++k) {
                pc[k] = self.update(pa[k], pu[k]);
                ps[k] = self.speed();
              }
            }
            py::dict out;
            out["count"] = count;
            out["speed"] = speed;
            return out;
          },
          py::arg("wheel_angle"), py::arg("voltage"),
          "Ticks k = 1..N: the wheel at wheel_angle[k] [rad] after voltage[k] [V] was applied over the\n"
          "tick (its sign is a single channel's direction); returns count (N,) and speed (N,) [rad/s].\n"
          "A non-finite angle, or one beyond +-1e12 rad, is refused.")
      .def(
          "reset",
          [](PyEncoder& self, const py::object& angle_arg) {
            const double angle = real_arg("angle", angle_arg);
            if (!(std::abs(angle) <= 1e12)) reject_argument("angle", angle_arg, "a finite angle within +-1e12 rad");
            self.reset(angle);
          },
          py::arg("angle") = 0.0, "At rest at `angle` [rad]: count and estimate zero.")
      .def_property_readonly("count", &PyEncoder::count, "Edges counted since reset.")
      .def_property_readonly("speed", &PyEncoder::speed, "The speed estimate in force [rad/s].")
      .def_property_readonly("resolution", &PyEncoder::resolution, "The counts-per-sample step 2 pi / (E Ts) [rad/s].")
      .def_property_readonly("edges_per_revolution", &PyEncoder::edges_per_revolution,
                             "Edges per revolution E = slots x edges_per_slot.")
      .def_property_readonly("sample_ticks", &PyEncoder::sample_ticks, "The speed estimate's sample period in ticks.");
}

}  // namespace mobarm::bindings
