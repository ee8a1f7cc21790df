// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The SUNDIALS reference for the fixed-step core (host only; link mobarm::verify).
//
// 1. sampled_data(): controllers, supervisor and delay lines at the samples exactly as in the core;
//    between samples SUNDIALS integrates the continuous plants with the inputs held.  The core's
//    states must agree to ~1e-9 relative: this checks the ZOH discretization, the wheel-angle
//    increments and the exact-arc pose update.
// 2. continuous(): a fully continuous closed loop (continuous PI, Padé delay, pose ODE; waypoint and
//    supervisor logic evaluated on the sample grid) against the fixed-step core with the same Padé
//    servo, plus the convergence of the fixed-step error over dt.
// 3. switch_event(): CVODE root finding on the supervisor's switch condition in the continuous
//    model, against the fixed-step switch tick.
// Every report records the method, table, tolerances and horizon so that it can be reproduced.

#include <functional>
#include <optional>
#include <stdexcept>
#include <stop_token>
#include <string>
#include <vector>

#include "mobarm/core/error.hpp"

#include "mobarm/robot/scenario.hpp"
#include "mobarm/verify/integrator.hpp"

namespace mobarm::verify {

/// Thrown by a verification whose stop token was triggered (Ctrl-C in the bindings and the demo).
/// Every stage looks at its token every few hundred samples, a few milliseconds of work.
struct Cancelled : std::runtime_error {
  Cancelled() : std::runtime_error("verification cancelled") {}
};

/// One signal's error, core against the reference.
struct SignalError {
  std::string name;      ///< the signal compared
  double max_abs = 0.0;  ///< max_k |core - reference|
  double rms = 0.0;      ///< sqrt(mean_k (core - reference)^2)
  double at_s = 0.0;     ///< time of the maximum
  double scale = 0.0;    ///< max_k |reference|
  /// max_abs / scale (max_abs when the reference is 0 throughout).
  [[nodiscard]] double relative() const noexcept { return scale > 0 ? max_abs / scale : max_abs; }
};

/// One integrator's part in a verification: method, tolerances and what it did.
struct IntegratorReport {
  Method method{};          ///< the method
  Tolerances tolerances{};  ///< its tolerances
  IntegratorStats stats{};  ///< its statistics
};

/// A verification's result: the setup, the integrators used and each signal's error.
struct Report {
  std::string title;                          ///< which verification
  std::string setup;                          ///< horizon, dt, model choices
  std::vector<IntegratorReport> integrators;  ///< the integrators used
  std::vector<SignalError> signals;           ///< each compared signal's error
  double core_wall_s = 0.0;                   ///< wall time of the fixed-step core's run [s]
  /// The largest relative error over the signals.
  [[nodiscard]] double worst_relative() const noexcept;
};

/// Verification 1 over `horizon_s` (<= 0: the scenario's duration).  With `instantaneous_twist`
/// the reference pose follows the continuous wheels (the report then includes the odometry model
/// error); without, it uses the core's held step-mean twist, so the check is of the implementation.
[[nodiscard]] Report sampled_data(const robot::Scenario& scenario, Method method, Tolerances tolerances,
                                  double horizon_s = 0.0, bool instantaneous_twist = false, std::stop_token stop = {});

/// Options of verifications 2 and 3 (the continuous closed loop).
struct ContinuousOptions {
  int pade_order = 3;                   ///< order of the Padé servo delay in the continuous model
  double horizon_s = 0.0;               ///< <= 0: the scenario's duration
  double compare_every_s = 1e-3;        ///< time between compared samples [s]
  Tolerances tolerances{1e-10, 1e-12};  ///< the integrator's tolerances
  std::stop_token stop;                 ///< stop_requested(): the study throws Cancelled
};

/// Verification 2 with one integrator: the continuous closed loop against the core at dt.
[[nodiscard]] Report continuous(const robot::Scenario& scenario, Method method, const ContinuousOptions& options,
                                double dt);

/// One row of the convergence study.
struct ConvergenceRow {
  double dt = 0.0;              ///< the core's step [s]
  double max_error = 0.0;       ///< worst relative error over the compared signals
  double observed_order = 0.0;  ///< log(e_prev / e) / log(dt_prev / dt); 0 on the first row
};

/// Verification 2's convergence study over `dts` against one continuous reference (CVODE BDF).
[[nodiscard]] std::vector<ConvergenceRow> convergence(const robot::Scenario& scenario, const ContinuousOptions& options,
                                                      const std::vector<double>& dts);

/// Verification 3's result: the base -> arm switch in the fixed-step core and as the continuous model's root.
struct SwitchEvent {
  double fixed_step_s = 0.0;        ///< first tick in arm mode
  double continuous_s = 0.0;        ///< CVODE root of the switch condition
  double difference_samples = 0.0;  ///< their difference in ticks
  IntegratorReport integrator;      ///< the integrator that found the root
};

/// Verification 3.
[[nodiscard]] SwitchEvent switch_event(const robot::Scenario& scenario, const ContinuousOptions& options);

/// A verification report as text.
[[nodiscard]] std::string format(const Report& r);
/// The convergence study as a table.
[[nodiscard]] std::string format(const std::vector<ConvergenceRow>& rows);
/// Verification 3's result as text.
[[nodiscard]] std::string format(const SwitchEvent& e);

/// Every stage integrates each 0.1 ms sample with SUNDIALS (about a second of CPU per simulated
/// second), so a horizon of days would run for days: full_report refuses more than this [s].
inline constexpr double kMaxHorizonS = 3600.0;
/// What full_report refuses before any work: a horizon over kMaxHorizonS, encoder feedback, a
/// wheel dead time.
[[nodiscard]] std::optional<Error> check_horizon(const robot::Scenario& scenario) noexcept;

/// Called before each stage of full_report with what it is about to do (progress, and the place
/// where a caller may stop the work by throwing).
using Progress = std::function<void(const char* stage)>;

/// All three on `scenario` with the defaults of the verify tests; what `mobarm_demo --verify` and
/// `python -m mobarm verify` print.  The eight independent stages run on `threads` threads (0: one
/// per core); the report lists them in a fixed order, whatever the number of threads.  `stop`
/// cancels every running stage within milliseconds (full_report then throws Cancelled).
[[nodiscard]] std::string full_report(const robot::Scenario& scenario, const Progress& progress = {},
                                      unsigned threads = 0, std::stop_token stop = {});

}  // namespace mobarm::verify
