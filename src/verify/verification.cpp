// SPDX-License-Identifier: BSD-3-Clause
// The three verifications of the fixed-step core against SUNDIALS (see verification.hpp).
#include "mobarm/verify/verification.hpp"

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <functional>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <thread>
#include <type_traits>

#include "continuous_loop.hpp"
#include "mobarm/host/parallel.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/signals.hpp"
#include "mobarm/verify/sampled_data_plant.hpp"

namespace mobarm::verify {

std::optional<Error> check_horizon(const robot::Scenario& scenario) noexcept {
  // The continuous references close the wheel loop on the exact speed; a quantised feedback has no
  // continuous counterpart to converge to.
  if (scenario.robot.sensors.wheel_feedback != robot::WheelFeedback::kExact)
    return Error{ErrorCode::kOutOfRange, "sensors.wheel_feedback (the verification needs 'exact', 0)",
                 static_cast<double>(scenario.robot.sensors.wheel_feedback), 0.0, 0.0};
  // The continuous closed loop evaluates the controller at every instant; a wheel dead time would
  // make it a delay differential equation, which it does not integrate.
  if (scenario.robot.plant.wheel.delay_s != 0.0)
    return Error{ErrorCode::kOutOfRange, "wheel.delay_s (the verification needs 0)", scenario.robot.plant.wheel.delay_s,
                 0.0, 0.0};
  if (scenario.duration_s <= kMaxHorizonS) return std::nullopt;
  return Error{ErrorCode::kOutOfRange, "duration_s (verification horizon)", scenario.duration_s, 0.0, kMaxHorizonS};
}

double Report::worst_relative() const noexcept {
  double worst = 0.0;
  for (const auto& s : signals) worst = std::max(worst, s.relative());
  return worst;
}

namespace {

using Record = robot::Signals<double>;

/// The signals every comparison looks at: components of the signal schema (robot/signals.hpp).
struct Probe {
  std::string_view signal;
  std::size_t component;
};
constexpr Probe kProbes[] = {
    {"pose", 0},          {"pose", 1},          {"pose", 3},        {"wheel_speed", 0}, {"wheel_speed", 1},
    {"wheel_voltage", 0}, {"wheel_voltage", 1}, {"joint_angle", 0}, {"joint_angle", 1}, {"joint_angle", 2},
    {"tool_arm", 0},      {"tool_arm", 1},      {"tool_arm", 2},
};
constexpr std::size_t kProbeCount = sizeof(kProbes) / sizeof(kProbes[0]);
using ProbeValues = std::array<double, kProbeCount>;

/// The probe's column label and unit, as the CSV names it.
std::string probe_name(const Probe& p) {
  std::string name;
  robot::for_each_signal<double>([&](const auto& f) {
    if (f.name == p.signal) name = std::string(f.labels[p.component]);
  });
  return name;
}

ProbeValues probe_values(const Record& r) {
  ProbeValues v{};
  for (std::size_t i = 0; i < kProbeCount; ++i)
    robot::for_each_signal<double>([&](const auto& f) {
      if (f.name == kProbes[i].signal) v[i] = static_cast<double>(robot::signal_component(f, r, kProbes[i].component));
    });
  return v;
}

class Comparison {
 public:
  Comparison() {
    for (const Probe& p : kProbes) errors_.push_back({probe_name(p)});
    squares_.assign(kProbeCount, 0.0);
  }
  void add(double t, const ProbeValues& core, const ProbeValues& reference) {
    ++count_;
    for (std::size_t i = 0; i < kProbeCount; ++i) {
      const double e = std::abs(core[i] - reference[i]);
      auto& s = errors_[i];
      if (e > s.max_abs || !std::isfinite(e)) {
        s.max_abs = e;
        s.at_s = t;
      }
      s.scale = std::max(s.scale, std::abs(reference[i]));
      squares_[i] += e * e;
    }
  }
  std::vector<SignalError> result() const {
    auto out = errors_;
    for (std::size_t i = 0; i < kProbeCount; ++i)
      out[i].rms = count_ ? std::sqrt(squares_[i] / static_cast<double>(count_)) : 0.0;
    return out;
  }

 private:
  std::vector<SignalError> errors_;
  std::vector<double> squares_;
  std::size_t count_ = 0;
};

/// Samples between two looks at the stop token: a few ms of SUNDIALS work, microseconds of core.
constexpr long long kSamplesPerStopCheck = 256;

void throw_if_stopped(const std::stop_token& stop, long long k) {
  if (k % kSamplesPerStopCheck == 0 && stop.stop_requested()) throw Cancelled();
}

double horizon_of(const robot::Scenario& s, double horizon_s) { return horizon_s > 0 ? horizon_s : s.duration_s; }

std::string describe_tolerances(const Tolerances& t) {
  char buffer[96];
  std::snprintf(buffer, sizeof buffer, "rtol %.0e, atol %.0e", t.relative, t.absolute);
  return buffer;
}

}  // namespace

Report sampled_data(const robot::Scenario& scenario, Method method, Tolerances tolerances, double horizon_s,
                    bool instantaneous_twist, std::stop_token stop) {
  using Core = robot::MobileManipulator<double>;
  using Reference = robot::MobileManipulator<double, robot::ServoPlant<double>, SampledDataPlant>;
  const SampledDataPlant::Options options{method, tolerances,
                                          instantaneous_twist ? SampledDataPlant::PoseModel::kInstantaneousTwist
                                                              : SampledDataPlant::PoseModel::kHeldMeanTwist};
  Core core = value_or_throw(Core::create(scenario));
  Reference reference = value_or_throw(
      Reference::create(scenario, value_or_throw(SampledDataPlant::create(Core::plant_parameters(scenario), options))));
  const double horizon = horizon_of(scenario, horizon_s);
  const auto ticks = std::llround(horizon / scenario.robot.plant.dt);
  Comparison comparison;
  double core_wall = 0.0;
  for (long long k = 0; k < ticks; ++k) {
    throw_if_stopped(stop, k);
    const auto start = std::chrono::steady_clock::now();
    const Record& a = core.step();
    core_wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const Record& b = reference.step();
    // The step is noexcept: a SUNDIALS failure arrives as a fault bit and stops the check here.
    if (b.faults & robot::kFaultIntegratorFailed)
      throw std::runtime_error(std::string("verification 1 stopped: ") + reference.plant().failure());
    comparison.add(a.time, probe_values(a), probe_values(b));
  }
  Report r;
  r.title = "Verification 1: sampled-data exactness (controllers at the samples, plants by SUNDIALS)";
  char setup[256];
  std::snprintf(setup, sizeof setup,
                "scenario '%s', %.1f s, dt = %g s, %lld samples; inputs held over each sample, integrator "
                "restarted at every sample; pose from the %s",
                scenario.name, horizon, scenario.robot.plant.dt, ticks,
                instantaneous_twist ? "instantaneous twist (odometry model error included)"
                                    : "step-mean twist held (the core's model)");
  r.setup = setup;
  r.integrators.push_back({method, tolerances, reference.plant().stats()});
  r.signals = comparison.result();
  r.core_wall_s = core_wall;
  return r;
}

namespace {

/// Runs the continuous loop of Padé order N, sampling every `every` s.
template <int N, class Sink>
double run_continuous(const robot::Scenario& s, Method method, Tolerances tol, bool exact_switch, double horizon,
                      double every, Sink&& sink, IntegratorStats* stats, const std::stop_token& stop) {
  detail::ContinuousLoop<N> loop(s, method, tol, exact_switch);
  const double switch_time = loop.run(horizon, every, sink, [&](long long k) { throw_if_stopped(stop, k); });
  if (stats) *stats = loop.stats();
  return switch_time;
}

/// Calls f(std::integral_constant<int, N>) for the Padé order N the options ask for.
template <class F>
decltype(auto) with_pade_order(int order, F&& f) {
  switch (order) {
    case 1: return f(std::integral_constant<int, 1>{});
    case 2: return f(std::integral_constant<int, 2>{});
    case 3: return f(std::integral_constant<int, 3>{});
    case 4: return f(std::integral_constant<int, 4>{});
    case 5: return f(std::integral_constant<int, 5>{});
    default: throw ParameterError(Error{ErrorCode::kOutOfRange, "pade_order", double(order), 1.0, 5.0});
  }
}

template <class Sink>
double run_continuous_order(int order, const robot::Scenario& s, Method method, Tolerances tol, bool exact_switch,
                            double horizon, double every, Sink&& sink, IntegratorStats* stats,
                            const std::stop_token& stop) {
  return with_pade_order(order, [&](auto n) {
    return run_continuous<decltype(n)::value>(s, method, tol, exact_switch, horizon, every, sink, stats, stop);
  });
}

/// The fixed-step core with the Padé servo of the same order, sampled like the continuous loop.
template <int N>
std::vector<ProbeValues> run_core_pade(const robot::Scenario& s, double horizon, double every, double* wall,
                                       const std::stop_token& stop) {
  using Core = robot::MobileManipulator<double, robot::ServoPlantPade<double, N>>;
  Core core = value_or_throw(Core::create(s));
  std::vector<ProbeValues> out;
  const auto ticks = std::llround(horizon / s.robot.plant.dt);
  const auto stride = std::max<long long>(1, std::llround(every / s.robot.plant.dt));
  const auto start = std::chrono::steady_clock::now();
  for (long long k = 0; k <= ticks; ++k) {
    throw_if_stopped(stop, k);
    const Record& r = core.step();
    if (k % stride == 0) out.push_back(probe_values(r));
  }
  if (wall) *wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

std::vector<ProbeValues> run_core_pade_order(int order, const robot::Scenario& s, double horizon, double every,
                                             double* wall, const std::stop_token& stop) {
  return with_pade_order(order,
                         [&](auto n) { return run_core_pade<decltype(n)::value>(s, horizon, every, wall, stop); });
}

struct Reference {
  std::vector<double> t;
  std::vector<ProbeValues> values;
  IntegratorStats stats;
};

Reference continuous_reference(const robot::Scenario& s, Method method, const ContinuousOptions& o, double horizon) {
  Reference ref;
  run_continuous_order(
      o.pade_order, s, method, o.tolerances, false, horizon, o.compare_every_s,
      [&](const Record& r) {
        ref.t.push_back(r.time);
        ref.values.push_back(probe_values(r));
      },
      &ref.stats, o.stop);
  return ref;
}

std::vector<SignalError> compare(const Reference& ref, const std::vector<ProbeValues>& core) {
  Comparison c;
  const std::size_t n = std::min(ref.values.size(), core.size());
  for (std::size_t i = 0; i < n; ++i) c.add(ref.t[i], core[i], ref.values[i]);
  return c.result();
}

robot::Scenario with_dt(robot::Scenario s, double dt) {
  s.robot.plant.dt = dt;
  return s;
}

}  // namespace

Report continuous(const robot::Scenario& scenario, Method method, const ContinuousOptions& o, double dt) {
  const double horizon = horizon_of(scenario, o.horizon_s);
  const Reference ref = continuous_reference(scenario, method, o, horizon);
  Report r;
  r.title = "Verification 2: continuous-time fidelity (continuous PI, Pade delay, pose ODE)";
  char setup[320];
  std::snprintf(setup, sizeof setup,
                "scenario '%s', %.1f s; continuous loop with Pade(%d) servos, logic on the %g s grid; "
                "fixed-step core at dt = %g s with the same Pade servo; compared every %g s",
                scenario.name, horizon, o.pade_order, scenario.robot.plant.dt, dt, o.compare_every_s);
  r.setup = setup;
  r.integrators.push_back({method, o.tolerances, ref.stats});
  r.signals = compare(ref, run_core_pade_order(o.pade_order, with_dt(scenario, dt), horizon, o.compare_every_s,
                                               &r.core_wall_s, o.stop));
  return r;
}

std::vector<ConvergenceRow> convergence(const robot::Scenario& scenario, const ContinuousOptions& o,
                                        const std::vector<double>& dts) {
  const double horizon = horizon_of(scenario, o.horizon_s);
  const Reference ref = continuous_reference(scenario, Method::kCvodeBdf, o, horizon);
  std::vector<ConvergenceRow> rows;
  for (double dt : dts) {
    const auto errors = compare(
        ref, run_core_pade_order(o.pade_order, with_dt(scenario, dt), horizon, o.compare_every_s, nullptr, o.stop));
    // The base signals carry the sampling error; the arm ones are exact zeros while it is at home.
    double worst = 0.0;
    for (std::size_t i = 0; i < 7; ++i) worst = std::max(worst, errors[i].relative());
    ConvergenceRow row{dt, worst, 0.0};
    if (!rows.empty()) row.observed_order = std::log(rows.back().max_error / worst) / std::log(rows.back().dt / dt);
    rows.push_back(row);
  }
  return rows;
}

SwitchEvent switch_event(const robot::Scenario& scenario, const ContinuousOptions& o) {
  SwitchEvent e;
  // Fixed-step: the first tick in arm mode.
  robot::MobileManipulator<double> core = value_or_throw(robot::MobileManipulator<double>::create(scenario));
  const auto ticks = std::llround(horizon_of(scenario, o.horizon_s) / scenario.robot.plant.dt);
  e.fixed_step_s = std::numeric_limits<double>::quiet_NaN();
  for (long long k = 0; k < ticks; ++k) {
    throw_if_stopped(o.stop, k);
    if (core.step().mode == control::Mode::kArm) {
      e.fixed_step_s = core.last().time;
      break;
    }
  }
  IntegratorStats stats;
  e.continuous_s = run_continuous_order(
      o.pade_order, scenario, Method::kCvodeBdf, o.tolerances, true, horizon_of(scenario, o.horizon_s), 1e9,
      [](const Record&) {}, &stats, o.stop);
  e.difference_samples = (e.fixed_step_s - e.continuous_s) / scenario.robot.plant.dt;
  e.integrator = {Method::kCvodeBdf, o.tolerances, stats};
  return e;
}

std::string format(const std::vector<ConvergenceRow>& rows) {
  std::ostringstream out;
  out << "Convergence of the fixed-step error against the continuous reference (CVODE BDF)\n";
  char line[160];
  std::snprintf(line, sizeof line, "  %10s %16s %16s\n", "dt [s]", "worst rel. err", "observed order");
  out << line;
  for (const auto& r : rows) {
    std::snprintf(line, sizeof line, "  %10.1e %16.3e %16.2f\n", r.dt, r.max_error, r.observed_order);
    out << line;
  }
  return out.str();
}

std::string format(const SwitchEvent& e) {
  char out[512];
  std::snprintf(out, sizeof out,
                "Verification 3: base -> arm switch event\n  fixed-step core: %.4f s (first tick in arm mode)\n"
                "  continuous model, CVODE root finding: %.6f s (%s, rtol %.0e)\n  difference: %+.1f samples\n",
                e.fixed_step_s, e.continuous_s, method_name(e.integrator.method), e.integrator.tolerances.relative,
                e.difference_samples);
  return out;
}

std::string full_report(const robot::Scenario& scenario, const Progress& progress, unsigned threads,
                        std::stop_token stop) {
  throw_if(check_horizon(scenario));
  ContinuousOptions o;
  o.stop = stop;
  // The convergence study covers the driving phase with the 10 s push (20 s): over the whole run
  // the arm's step setpoints advance on different ticks at different dt, which dominates the error.
  ContinuousOptions driving = o;
  driving.horizon_s = std::min(20.0, scenario.duration_s);
  const robot::Scenario& s = scenario;
  struct Stage {
    const char* what;
    std::function<std::string()> run;
  };
  const std::vector<Stage> stages = {
      {"verification 1: sampled-data exactness, ARKODE Dormand-Prince, whole run",
       [&] {
         return format(sampled_data(s, Method::kArkodeDormandPrince, {1e-14, 1e-16}, 0.0, false, stop));
       }},
      {"verification 1: CVODE BDF, first 5 s",
       [&] {
         return format(sampled_data(s, Method::kCvodeBdf, {1e-14, 1e-16}, 5.0, false, stop));
       }},
      {"verification 1: CVODE Adams, first 5 s",
       [&] {
         return format(sampled_data(s, Method::kCvodeAdams, {1e-14, 1e-16}, 5.0, false, stop));
       }},
      {"verification 1: instantaneous-twist pose model, whole run",
       [&] {
         return format(sampled_data(s, Method::kArkodeDormandPrince, {1e-14, 1e-16}, 0.0, true, stop));
       }},
      {"verification 2: continuous fidelity, ARKODE Dormand-Prince",
       [&] { return format(continuous(s, Method::kArkodeDormandPrince, o, s.robot.plant.dt)); }},
      {"verification 2: continuous fidelity, CVODE BDF",
       [&] { return format(continuous(s, Method::kCvodeBdf, o, s.robot.plant.dt)); }},
      {"verification 2: convergence over dt",
       [&] {
         return format(convergence(s, driving, {1e-3, 5e-4, 2e-4, 1e-4}));
       }},
      {"verification 3: switch event by CVODE root finding", [&] { return format(switch_event(s, o)); }},
  };
  // The stages are independent: workers take the next one in turn.  `progress` is called (on the
  // worker) before each; if it or a stage throws, no further stage starts and the exception is
  // rethrown here.
  std::vector<std::string> parts(stages.size());
  std::mutex guard;
  host::parallel_for(
      stages.size(), 1, threads, [&](unsigned) { return stop.stop_requested(); },
      [&](std::size_t i, unsigned) {
        if (progress) {
          const std::lock_guard<std::mutex> lock(guard);
          progress(stages[i].what);
        }
        parts[i] = stages[i].run();
      });
  if (stop.stop_requested()) throw Cancelled();
  std::string out;
  for (std::size_t i = 0; i < parts.size(); ++i) out += (i ? "\n" : "") + parts[i];
  return out;
}

std::string format(const Report& r) {
  std::ostringstream out;
  out << r.title << "\n  " << r.setup << "\n";
  for (const auto& i : r.integrators) {
    char line[256];
    std::snprintf(line, sizeof line, "  %s, %s: %ld steps, %ld RHS evaluations, %ld restarts, %.2f s wall\n",
                  method_name(i.method), describe_tolerances(i.tolerances).c_str(), i.stats.steps,
                  i.stats.rhs_evaluations, i.stats.reinitialisations, i.stats.wall_s);
    out << line;
  }
  char line[256];
  std::snprintf(line, sizeof line, "  fixed-step core: %.3f s wall\n", r.core_wall_s);
  out << line;
  std::snprintf(line, sizeof line, "  %-24s %12s %12s %12s %10s\n", "signal", "max |err|", "rms err", "relative",
                "at [s]");
  out << line;
  for (const auto& s : r.signals) {
    std::snprintf(line, sizeof line, "  %-24s %12.3e %12.3e %12.3e %10.4f\n", s.name.c_str(), s.max_abs, s.rms,
                  s.relative(), s.at_s);
    out << line;
  }
  std::snprintf(line, sizeof line, "  worst relative error: %.3e\n", r.worst_relative());
  out << line;
  return out.str();
}

}  // namespace mobarm::verify
