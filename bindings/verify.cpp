// The SUNDIALS verification report.
#include "common.hpp"
#include "mobarm/verify/verification.hpp"

namespace mobarm::bindings {

void bind_verify(py::module_& m) {
  m.def(
      "verify",
      [](const py::object& scenario) {
        const robot::Scenario s = scenario_arg(scenario);
        py::gil_scoped_release release;
        return verify::full_report(s);
      },
      py::arg("scenario") = "paper",
      "Runs the three SUNDIALS verifications (sampled-data exactness with ARKODE Dormand-Prince and\n"
      "CVODE BDF/Adams, continuous-time fidelity with its convergence study, the switch event by\n"
      "CVODE root finding) and returns the report as text.");
}

}  // namespace mobarm::bindings
