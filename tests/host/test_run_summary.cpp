// SPDX-License-Identifier: BSD-3-Clause
// host::RunSummary folded from hand-made records (each figure against what the records say), and
// its schema: every figure named once, its entries in use, the text printed one line per figure.
#include <catch2/catch.hpp>

#include <cmath>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "mobarm/host/run_summary.hpp"
#include "support/tolerances.hpp"

using mobarm::test::kClosedFormRel;

using mobarm::control::Mode;
using mobarm::host::format_summary;
using mobarm::host::RunSummary;
using mobarm::host::SummaryLength;
using mobarm::robot::Signals;

namespace {

Signals<double> record(double t, Mode mode, double x, double y) {
  Signals<double> r;
  r.time = t;
  r.mode = mode;
  r.pose = {x, y, 0.0, 0.0};
  return r;
}

}  // namespace

TEST_CASE("run summary: each figure from the records", "[host][summary]") {
  auto s = mobarm::robot::paper_scenario();
  RunSummary sum(s);
  REQUIRE(sum.waypoint_count == s.waypoints.size());
  REQUIRE(sum.target_count == s.arm_targets.size());
  auto r = record(1.0, Mode::kDriving, 0.1, 0.2);
  r.waypoint = 2;  // steering to 2: waypoint 1 was passed
  r.wheel_voltage = {-7.0, 3.0};
  r.wheel_speed = {4.0, -9.0};
  sum(r);
  CHECK(sum.waypoint_time_s[1] == 1.0);
  CHECK(std::isnan(sum.waypoint_time_s[2]));
  r = record(2.0, Mode::kBraking, 0.3, 0.4);
  r.wheel_voltage = {5.0, -2.0};
  r.wheel_speed = {-6.0, 1.0};
  sum(r);
  CHECK(sum.braking_time_s == 2.0);
  CHECK(sum.waypoint_time_s[s.waypoints.size() - 1] == 2.0);
  // The arm phase: the tool 3 mm from target 0, then 1 mm.
  const auto& t0 = s.arm_targets[0];
  r = record(3.0, Mode::kArm, 0.5, 0.6);
  r.tool_arm = {t0.x + 0.003, t0.y, t0.z};
  sum(r);
  r.time = 3.5;
  r.tool_arm = {t0.x, t0.y - 0.001, t0.z};
  sum(r);
  r.time = 3.7;
  r.tool_arm = {t0.x, t0.y - 0.002, t0.z};  // further again: the closest stays
  sum(r);
  CHECK(sum.switch_time_s == 3.0);
  CHECK(sum.target_error_m[0] == Approx(0.001).epsilon(kClosedFormRel));
  CHECK(sum.target_reached_s[0] == 3.5);
  CHECK(std::isinf(sum.target_error_m[1]));
  r = record(4.0, Mode::kDone, 1.0, 2.0);
  r.faults = 0x4;
  sum(r);
  CHECK(sum.done_time_s == 4.0);
  CHECK(sum.duration_s == 4.0);
  CHECK(sum.peak_voltage_v == std::array<double, 2>{7.0, 3.0});
  CHECK(sum.peak_wheel_speed_rad_s == std::array<double, 2>{6.0, 9.0});
  CHECK(sum.final_position_m == std::array<double, 2>{1.0, 2.0});
  const auto& goal = s.waypoints.back();
  CHECK(sum.final_distance_to_goal_m == Approx(std::hypot(1.0 - goal.x, 2.0 - goal.y)));
  CHECK(sum.final_mode == Mode::kDone);
  CHECK(sum.faults == 0x4);
}

TEST_CASE("run summary schema: every figure named once, its entries in use", "[host][summary]") {
  auto s = mobarm::robot::paper_scenario();
  const auto all = s.waypoints;
  s.waypoints.clear();
  for (std::size_t i = 0; i < 3; ++i) REQUIRE(s.waypoints.push_back(all[i]));
  RunSummary sum(s);
  std::set<std::string> names;
  std::size_t fields = 0;
  mobarm::host::for_each_summary_field([&](const auto& f) {
    ++fields;
    CHECK(names.insert(std::string(f.name)).second);
    CHECK_FALSE(f.description.empty());
    const std::size_t n = mobarm::host::summary_entries(f, sum);
    if (f.length == SummaryLength::kWaypoints) CHECK(n == 3);
    if (f.length == SummaryLength::kTargets) CHECK(n == s.arm_targets.size());
  });
  CHECK(fields == names.size());
  for (const char* name : {"switch_time_s", "waypoint_time_s", "target_error_m", "peak_wheel_speed_rad_s"})
    CHECK(names.count(name) == 1);
}

TEST_CASE("format_summary: the scenario, then one line per figure with its values and unit", "[host][summary]") {
  const auto s = mobarm::robot::paper_scenario();
  RunSummary sum(s);
  auto r = record(2.5, Mode::kArm, 0.25, -0.5);
  r.wheel_voltage = {1.5, -2.25};
  sum(r);
  const std::string text = format_summary(s, sum);
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  REQUIRE(lines.size() == 1 + std::tuple_size_v<decltype(mobarm::host::summary_fields())>);
  CHECK(lines[0].find("scenario 'paper'") == 0);
  std::size_t i = 1;
  mobarm::host::for_each_summary_field([&](const auto& f) {
    INFO(lines[i]);
    std::string head("  ");
    head.append(f.description).append(": ");
    CHECK(lines[i].rfind(head, 0) == 0);
    std::string tail(" ");
    tail.append(f.unit);
    if (!f.unit.empty()) CHECK(lines[i].substr(lines[i].size() - tail.size()) == tail);
    ++i;
  });
  CHECK(text.find("base at rest, arm switched on: 2.5 s") != std::string::npos);
  CHECK(text.find("peak wheel voltage right, left: 1.5, 2.25 V") != std::string::npos);
  CHECK(text.find("final base position x, y: 0.25, -0.5 m") != std::string::npos);
  CHECK(text.find("final supervisor mode: arm") != std::string::npos);
  CHECK(text.find("every arm target reached: nan s") != std::string::npos);  // not yet
}
