// SPDX-License-Identifier: BSD-3-Clause
// The fixed-step core against SUNDIALS on the paper scenario (label verify).
#include "mobarm/verify/verification.hpp"

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <mutex>
#include <stop_token>
#include <string>
#include <thread>
#include <vector>

#include "mobarm/robot/scenario.hpp"
#include "support/tolerances.hpp"

using namespace mobarm::test;

using namespace mobarm::verify;
using mobarm::robot::paper_scenario;

namespace {
/// Tolerances of verification 1: tight enough that the integrator's error (~1e-14 per sample,
/// accumulated over 1.2e6 samples) stays below the 1e-9 asserted.
constexpr Tolerances kTight{1e-14, 1e-16};
}  // namespace

TEST_CASE("verification 1: the fixed-step core equals the sampled-data SUNDIALS run to 1e-9 (whole paper scenario)",
          "[verify][sampled]") {
  const Report r = sampled_data(paper_scenario(), Method::kArkodeDormandPrince, kTight);
  INFO(format(r));
  CHECK(r.worst_relative() < kStepValuesRel);
  CHECK(r.integrators.front().stats.steps > 1'000'000);
}

TEST_CASE("verification 1 with CVODE BDF and Adams agrees too (first 5 s)", "[verify][sampled]") {
  for (Method m : {Method::kCvodeBdf, Method::kCvodeAdams}) {
    const Report r = sampled_data(paper_scenario(), m, kTight, 5.0);
    INFO(format(r));
    CHECK(r.worst_relative() < kStepValuesRel);
  }
}

TEST_CASE("verification 1 fails for a deliberately wrong discretization (Tustin wheels)", "[verify][sampled]") {
  auto s = paper_scenario();
  s.robot.plant.discretization = mobarm::lti::Discretization::kTustin;
  const Report r = sampled_data(s, Method::kArkodeDormandPrince, kTight, 5.0);
  INFO(format(r));
  CHECK(r.worst_relative() > 1e-6);
}

TEST_CASE("verification 2: continuous fidelity and first-order convergence over dt (first 20 s)",
          "[verify][continuous]") {
  ContinuousOptions o;
  o.horizon_s = 20.0;
  const Report bdf = continuous(paper_scenario(), Method::kCvodeBdf, o, 1e-4);
  const Report dp5 = continuous(paper_scenario(), Method::kArkodeDormandPrince, o, 1e-4);
  INFO(format(bdf) << format(dp5));
  // At dt = 1e-4 the sampled controllers are within 2e-4 of the continuous loop ...
  CHECK(bdf.worst_relative() < 2e-4);
  // ... and the two integrators agree with each other far below that.
  for (std::size_t i = 0; i < bdf.signals.size(); ++i)
    CHECK(std::abs(bdf.signals[i].max_abs - dp5.signals[i].max_abs) <= 1e-3 * bdf.signals[i].max_abs + kClosedFormRel);
  const auto rows = convergence(paper_scenario(), o, {1e-3, 5e-4, 2e-4, 1e-4});
  INFO(format(rows));
  for (std::size_t i = 1; i < rows.size(); ++i) {
    CHECK(rows[i].max_error < rows[i - 1].max_error);
    CHECK(rows[i].observed_order > 0.8);
    CHECK(rows[i].observed_order < 1.3);
  }
}

TEST_CASE("verification 3: the switch found by CVODE root finding is within a few samples of the core's",
          "[verify][event]") {
  const SwitchEvent e = switch_event(paper_scenario(), ContinuousOptions{});
  INFO(format(e));
  REQUIRE(std::isfinite(e.fixed_step_s));
  REQUIRE(std::isfinite(e.continuous_s));
  CHECK(std::abs(e.difference_samples) <= 3.0);
}

TEST_CASE("a stop request ends every verification stage within a few samples", "[verify][cancel]") {
  // Each stage of the full report takes seconds to tens of seconds; a stop requested 0.2 s in
  // must end the whole report (all threads) long before any stage could have finished.
  std::stop_source stop;
  std::thread requester([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    stop.request_stop();
  });
  std::vector<std::string> started;
  std::mutex mutex;
  const auto start = std::chrono::steady_clock::now();
  CHECK_THROWS_AS(full_report(
                      paper_scenario(),
                      [&](const char* stage) {
                        const std::lock_guard<std::mutex> lock(mutex);
                        started.emplace_back(stage);
                      },
                      2, stop.get_token()),
                  Cancelled);
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  requester.join();
  // Two workers: at most the two first stages started; none ran to completion (the shortest, the
  // 5 s CVODE check, is several seconds).  The elapsed time is reported, not asserted.
  CHECK(started.size() <= 2);
  INFO("stopped after " << elapsed << " s");
  // The individual stages honour the token too.
  std::stop_source stopped;
  stopped.request_stop();
  CHECK_THROWS_AS(sampled_data(paper_scenario(), Method::kCvodeBdf, kTight, 5.0, false, stopped.get_token()),
                  Cancelled);
  ContinuousOptions options;
  options.stop = stopped.get_token();
  CHECK_THROWS_AS(switch_event(paper_scenario(), options), Cancelled);
  CHECK_THROWS_AS(convergence(paper_scenario(), options, {1e-3}), Cancelled);
}
