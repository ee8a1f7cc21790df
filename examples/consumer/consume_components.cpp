// SPDX-License-Identifier: BSD-3-Clause
// Links mobarm::host and mobarm::verify from the installed package: loads a preset with an
// override, runs two seconds of the sampled-data check and prints its worst relative error.
#include <cstdio>
#include <string>
#include <vector>

#include <mobarm/host/scenario_file.hpp>
#include <mobarm/verify/verification.hpp>

int main() {
  const std::vector<std::string> sets{"base.v_max=0.3"};
  const auto named = mobarm::host::load_scenario("paper", sets);
  const auto report =
      mobarm::verify::sampled_data(named.scenario, mobarm::verify::Method::kArkodeDormandPrince, {1e-12, 1e-14}, 2.0);
  std::printf("v_max %.2f m/s, worst relative error %.3e\n", named.scenario.robot.base.v_max, report.worst_relative());
  return report.worst_relative() < 1e-8 ? 0 : 1;
}
