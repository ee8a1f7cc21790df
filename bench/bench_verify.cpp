// SPDX-License-Identifier: BSD-3-Clause
// One verification run: sampled-data exactness over 5 s with ARKODE Dormand-Prince, against the
// fixed-step core over the same horizon.
#include <cstdio>

#include "harness.hpp"
#include "mobarm/verify/verification.hpp"

int main() {
  const auto s = mobarm::robot::paper_scenario();
  mobarm::verify::Report report;
  const double wall = mobarm::bench::seconds([&] {
    report = mobarm::verify::sampled_data(s, mobarm::verify::Method::kArkodeDormandPrince, {1e-14, 1e-16}, 5.0);
  });
  const auto& stats = report.integrators.front().stats;
  std::printf("%s", mobarm::verify::format(report).c_str());
  mobarm::bench::JsonLog log("verify");
  log.add("verification 1, 5 s, ARKODE DP5 (s wall)", {wall, wall, wall, wall, 1}, "s",
          stats.wall_s / report.core_wall_s, "fixed-step core (integration time)");
  return 0;
}
