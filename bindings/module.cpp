// SPDX-License-Identifier: BSD-3-Clause
// mobarm._core: the module definition only; each layer binds itself in its own file.
#include "common.hpp"

PYBIND11_MODULE(_core, m) {
  namespace py = pybind11;
  m.doc() = "mobarm C++ core (private; import mobarm instead)";
  m.attr("__version__") = MOBARM_VERSION;
  static py::exception<mobarm::ParameterError> parameter_error(m, "ParameterError", PyExc_ValueError);
  static py::exception<mobarm::UnreachableError> unreachable_error(m, "UnreachableError", parameter_error.ptr());
  static py::exception<mobarm::bindings::Cancelled> cancelled(m, "Cancelled", PyExc_RuntimeError);
  parameter_error.attr("__doc__") =
      "A parameter or input failed validation; the message names it and its value (a ValueError).";
  unreachable_error.attr("__doc__") =
      "An arm target lies outside the workspace; the message names the limit, the quantity and its bound.";
  cancelled.attr("__doc__") = "A long run or verification was stopped through its `cancel` event.";
  // Translators run newest first, so the derived type is tried before its base.
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const mobarm::bindings::Cancelled& e) {
      py::set_error(cancelled, e.what());
    } catch (const mobarm::bindings::BadArgument& e) {
      py::set_error(parameter_error, e.what());
    } catch (const mobarm::UnreachableError& e) {
      py::set_error(unreachable_error, e.what());
    } catch (const mobarm::ParameterError& e) {
      py::set_error(parameter_error, e.what());
    }
  });
  m.def(
      "is_real_number", [](const py::handle& value) { return mobarm::bindings::is_real_number(value); },
      py::arg("value"),
      "Whether `value` is a number as every mobarm function takes one: int, float, numpy integer and\n"
      "floating scalars, anything else with __float__; not bool, complex, str, None or an array.");
  mobarm::bindings::bind_lti(m);
  mobarm::bindings::bind_kinematics(m);
  mobarm::bindings::bind_control(m);
  mobarm::bindings::bind_scenario(m);
  mobarm::bindings::bind_path(m);
  mobarm::bindings::bind_records(m);
  mobarm::bindings::bind_robot(m);
  mobarm::bindings::bind_encoder(m);
  mobarm::bindings::bind_plant(m);
  mobarm::bindings::bind_verify(m);
  mobarm::bindings::bind_tasks(m);
  mobarm::bindings::bind_probes(m);
  mobarm::bindings::bind_batched(m);
  mobarm::bindings::bind_hil(m);
}
