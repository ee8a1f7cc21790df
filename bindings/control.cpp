// SPDX-License-Identifier: BSD-3-Clause
// Controllers and tuning rules.
#include <limits>

#include "common.hpp"
#include "mobarm/control/pi_controller.hpp"

namespace mobarm::bindings {

void bind_control(py::module_& m) {
  using Pi = control::PiController<double>;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  py::class_<Pi>(m, "PiController",
                 "Discrete PI at dt [s] with output limits and conditional-integration anti-windup:\n"
                 "u = clamp(kc e + I), I += kc dt / ti e unless clamped and e pushes further.")
      .def(py::init([](const py::object& kc, const py::object& ti_s, const py::object& dt, const py::object& output_min,
                       const py::object& output_max) {
             return unwrap(Pi::create({{real_arg("kc", kc), real_arg("ti_s", ti_s)},
                                       real_arg("dt", dt),
                                       real_arg("output_min", output_min),
                                       real_arg("output_max", output_max)}));
           }),
           py::arg("kc"), py::arg("ti_s"), py::arg("dt"), py::arg("output_min") = -kInf, py::arg("output_max") = kInf)
      .def("step", &Pi::step, py::arg("error"), "One sample: the command for the error.")
      .def("hold", &Pi::hold, py::arg("u"), "Sets the integrator so that zero error gives u.")
      .def("reset", &Pi::reset, "Zeroes the integrator.")
      .def_property_readonly("integral", &Pi::integral, "The integrator state I [u].")
      .def_property_readonly("saturated", &Pi::saturated, "True when the last step's output was clamped to a limit.");
  m.def(
      "modulus_optimum",
      [](const py::object& gain, const py::object& dominant_time_constant_s, const py::object& small_time_constant_s) {
        const auto g = unwrap(control::modulus_optimum(real_arg("gain", gain),
                                                       real_arg("dominant_time_constant_s", dominant_time_constant_s),
                                                       real_arg("small_time_constant_s", small_time_constant_s)));
        return py::make_tuple(g.kc, g.ti_s);
      },
      py::arg("gain"), py::arg("dominant_time_constant_s"), py::arg("small_time_constant_s"),
      "Kessler's modulus optimum for K/((1+T1 s)(1+Ts s)): (kc = T1/(2 K Ts), ti_s = T1).");
  m.def(
      "simc_first_order_dead_time",
      [](const py::object& gain, const py::object& time_constant_s, const py::object& dead_time_s,
         const py::object& closed_loop_time_constant_s) {
        const auto g = unwrap(control::simc_first_order_dead_time(
            real_arg("gain", gain), real_arg("time_constant_s", time_constant_s), real_arg("dead_time_s", dead_time_s),
            real_arg("closed_loop_time_constant_s", closed_loop_time_constant_s)));
        return py::make_tuple(g.kc, g.ti_s);
      },
      py::arg("gain"), py::arg("time_constant_s"), py::arg("dead_time_s"), py::arg("closed_loop_time_constant_s"),
      "SIMC / lambda tuning for K e^{-theta s}/(1 + tau s): (kc = tau/(K(tau_c + theta)),\n"
      "ti_s = min(tau, 4(tau_c + theta))).");
}

}  // namespace mobarm::bindings
