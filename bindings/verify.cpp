// The SUNDIALS verification report.
#include <cstdio>

#include "common.hpp"
#include "mobarm/verify/verification.hpp"

namespace mobarm::bindings {

void bind_verify(py::module_& m) {
  m.attr("VERIFY_MAX_HORIZON_S") = verify::kMaxHorizonS;
  m.def(
      "verify",
      [](const py::object& scenario, const py::object& progress) {
        const robot::Scenario s = scenario_arg(scenario);
        throw_if(verify::check_horizon(s));
        py::gil_scoped_release release;
        // Between stages: report progress and look at Ctrl-C (a stage is tens of seconds at most).
        return verify::full_report(s, [&](const char* stage) {
          py::gil_scoped_acquire acquire;
          if (PyErr_CheckSignals() != 0) throw py::error_already_set();
          if (!progress.is_none()) progress(stage);
        });
      },
      py::arg("scenario") = "paper", py::arg("progress") = py::none(),
      "Runs the three SUNDIALS verifications (sampled-data exactness with ARKODE Dormand-Prince and\n"
      "CVODE BDF/Adams, continuous-time fidelity with its convergence study, the switch event by\n"
      "CVODE root finding) and returns the report as text. `progress(stage)` is called before each\n"
      "stage; Ctrl-C stops between stages.");
}

}  // namespace mobarm::bindings
