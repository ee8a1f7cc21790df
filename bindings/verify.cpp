// SPDX-License-Identifier: BSD-3-Clause
// The SUNDIALS verification report.
#include <chrono>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <stop_token>
#include <thread>

#include "common.hpp"
#include "mobarm/verify/verification.hpp"

namespace mobarm::bindings {

void bind_verify(py::module_& m) {
  m.attr("VERIFY_MAX_HORIZON_S") = verify::kMaxHorizonS;
  m.def(
      "verify",
      [](const py::object& scenario, const py::object& progress, const py::object& cancel) {
        const robot::Scenario s = scenario_arg(scenario);
        throw_if(verify::check_horizon(s));
        Interruption interruption(cancel);
        std::string report;
        std::exception_ptr failure;
        bool stopped = false;
        {
          py::gil_scoped_release release;
          // The stages run on worker threads; this thread waits for them and looks at Ctrl-C and
          // `cancel` every 20 ms, so a stop reaches every stage within its next few samples.
          std::stop_source stop;
          std::mutex mutex;
          std::condition_variable finished_cv;
          bool finished = false;
          std::thread work([&] {
            try {
              report = verify::full_report(
                  s,
                  [&](const char* stage) {
                    if (progress.is_none()) return;
                    py::gil_scoped_acquire acquire;
                    progress(stage);
                  },
                  0, stop.get_token());
            } catch (...) {
              failure = std::current_exception();
            }
            const std::lock_guard<std::mutex> lock(mutex);
            finished = true;
            finished_cv.notify_one();
          });
          std::unique_lock<std::mutex> lock(mutex);
          while (!finished_cv.wait_for(lock, std::chrono::milliseconds(20), [&] { return finished; })) {
            if (stopped) continue;
            lock.unlock();
            stopped = interruption.poll();
            if (stopped) stop.request_stop();
            lock.lock();
          }
          lock.unlock();
          work.join();
        }
        if (stopped) interruption.raise("verify");
        if (failure) std::rethrow_exception(failure);
        return report;
      },
      py::arg("scenario") = "paper", py::arg("progress") = py::none(), py::arg("cancel") = py::none(),
      "Runs the three SUNDIALS verifications (sampled-data exactness with ARKODE Dormand-Prince and\n"
      "CVODE BDF/Adams, continuous-time fidelity with its convergence study, the switch event by\n"
      "CVODE root finding) and returns the report as text. `progress(stage)` is called before each\n"
      "stage. Ctrl-C stops every stage within milliseconds (KeyboardInterrupt); so does setting\n"
      "`cancel` (a threading.Event; mobarm.Cancelled).");
}

}  // namespace mobarm::bindings
