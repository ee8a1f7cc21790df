// SPDX-License-Identifier: BSD-3-Clause
// Scenario files, --set assignments and the schema, and the CSV of the signal table.
#include "mobarm/host/scenario_file.hpp"

#include <catch2/catch.hpp>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "mobarm/host/signal_table.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"

using namespace mobarm;
using Catch::Matchers::Contains;

namespace {

std::filesystem::path write_file(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() / ("mobarm_test_" + name);
  std::ofstream(path) << text;
  return path;
}

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace

TEST_CASE("a scenario file overrides its preset by dotted keys, tables and lists", "[host]") {
  const auto path = write_file("override.toml",
                               "preset = \"battery\"\nduration_s = 50.0\npushes = [[5.0, 0.5, 0.0]]\n"
                               "arm_targets = [[0.1, 0.05, 0.1], [0.08, 0.07, 0.02, 1.2]]\n"
                               "base.law = \"polar_pose\"\nmount_m = [0.01, 0, 0.05]\n[supervisor]\nrobust = true\n"
                               "[wheel_gains]\nkc = 0.5\n");
  const std::vector<std::string> sets{"base.v_max=0.25", "servo_closed_loop_time_constant_s=0.02"};
  const auto named = host::load_scenario(path.string(), sets);
  const auto& s = named.scenario;
  CHECK(named.name == "mobarm_test_override");
  CHECK(s.robot.voltage_limit_v == 8.4);  // from the battery preset
  CHECK(s.duration_s == 50.0);
  CHECK(s.robot.base.v_max == 0.25);
  CHECK(s.robot.base.law == control::BaseControlLaw::kPolarPose);
  CHECK(s.robot.supervisor.robust);
  CHECK(s.robot.mount_m == std::array<double, 3>{0.01, 0.0, 0.05});
  REQUIRE(s.pushes.size() == 1);
  CHECK(s.pushes[0].dx_m == 0.5);
  REQUIRE(s.arm_targets.size() == 2);
  CHECK(std::isnan(s.arm_targets[0].gripper_rad));
  CHECK(s.arm_targets[1].gripper_rad == 1.2);
  CHECK(s.robot.servo_closed_loop_time_constant_s == 0.02);
  // One member of a gain pair: the other keeps the tuning rule's value.
  REQUIRE(s.robot.wheel_gains);
  CHECK(s.robot.wheel_gains->kc == 0.5);
  CHECK(s.robot.wheel_gains->ti_s == robot::battery_scenario().robot.wheel_pi_gains().value().ti_s);
}

TEST_CASE("every schema field reads back what it was set to", "[host]") {
  robot::Scenario s = robot::paper_scenario();
  for (const auto& f : robot::kScenarioFields) {
    INFO(f.key);
    auto v = f.get(s);
    if (f.type == robot::FieldType::kReal || f.type == robot::FieldType::kTriple) v.numbers[0] += 0.125;
    if (f.type == robot::FieldType::kBool) v.flag = !v.flag;
    if (f.type == robot::FieldType::kChoice) v.choice = f.choices.size() - 1;
    if (f.type == robot::FieldType::kGain || f.type == robot::FieldType::kOptionalReal) v = {{0.75, 0, 0}};
    if (f.type == robot::FieldType::kInteger) v.numbers[0] = f.min + 1;
    f.set(s, v);
    const auto back = f.get(s);
    CHECK(back.numbers == v.numbers);
    CHECK(back.flag == v.flag);
    CHECK(back.choice == v.choice);
    CHECK(back.none == v.none);
    CHECK(robot::find_field(f.key) == &f);
  }
  // Keys are unique and never shadow a list.
  for (const auto& l : robot::kScenarioLists) CHECK(robot::find_field(l.key) == nullptr);
  const std::string table = host::describe_parameters(robot::paper_scenario());
  for (const auto& f : robot::kScenarioFields) CHECK_THAT(table, Contains(std::string(f.key)));
}

TEST_CASE("bad files and assignments name the key and the value", "[host][errors]") {
  const auto load = [](const std::string& text) {
    return error_of([&] { (void)host::load_scenario(write_file("bad.toml", text).string()); });
  };
  CHECK_THAT(load("[base]\nvmax = 1.0\n"), Contains("unknown scenario key 'base.vmax'"));
  CHECK_THAT(load("[base]\nv_max = 'fast'\n"), Contains("'base.v_max' = 'fast': expected a number"));
  CHECK_THAT(load("[base]\nv_max = -0.1\n"), Contains("base.v_max = -0.1"));
  CHECK_THAT(load("[supervisor]\nrobust = 1\n"), Contains("expected true or false"));
  CHECK_THAT(load("base.law = 'zigzag'\n"), Contains("'move_to_point'"));
  CHECK_THAT(load("preset = 'moon'\n"), Contains("preset = 'moon'"));
  CHECK_THAT(load("duration_s = \n"), Contains("not valid TOML"));
  CHECK_THAT(load("duration_s = nan\n"), Contains("duration_s = nan"));
  CHECK_THAT(load("duration_s = inf\n"), Contains("duration_s = inf"));
  CHECK_THAT(load("voltage_limit_v = inf\n"), Contains("(no error)"));  // inf means none here
  CHECK_THAT(load("mount_m = [1, 2]\n"), Contains("expected 3 numbers"));
  CHECK_THAT(load("pushes = [[1.0, 2.0]]\n"), Contains("pushes[0]"));
  CHECK_THAT(load("waypoints = 3\n"), Contains("expected a list of rows"));
  std::string many = "pushes = [";
  for (int i = 0; i < 17; ++i) many += "[1.0, 0.0, 0.0],";
  CHECK_THAT(load(many + "]\n"), Contains("pushes"));
  CHECK_THAT(error_of([] { (void)host::load_scenario("/nonexistent/x.toml"); }), Contains("cannot read"));
  const std::vector<std::string> no_equals{"base.v_max"};
  CHECK_THAT(error_of([&] { (void)host::load_scenario("paper", no_equals); }), Contains("expected key=value"));
  const std::vector<std::string> unknown{"nope=1"};
  CHECK_THAT(error_of([&] { (void)host::load_scenario("paper", unknown); }), Contains("unknown scenario key 'nope'"));
}

TEST_CASE("a table another reader owns is skipped only when named, and only at the top level", "[host]") {
  const auto path = write_file("with_sweep.toml", "duration_s = 7.0\n[sweep]\nsamples = 3\n[base]\nv_max = 0.3\n");
  const std::vector<std::string> sweep{"sweep"};
  const auto named = host::load_scenario(path.string(), {}, sweep);
  CHECK(named.scenario.duration_s == 7.0);
  CHECK(named.scenario.robot.base.v_max == 0.3);
  CHECK_THAT(error_of([&] { (void)host::load_scenario(path.string()); }),
             Contains("unknown scenario key 'sweep.samples'"));
  const auto nested = write_file("nested_sweep.toml", "[base.sweep]\nsamples = 3\n");
  CHECK_THAT(error_of([&] { (void)host::load_scenario(nested.string(), {}, sweep); }),
             Contains("unknown scenario key 'base.sweep.samples'"));
}

TEST_CASE("a file and the same scenario built in code run bit-identically", "[host]") {
  const auto path = write_file("same.toml", "duration_s = 5.0\n[base]\nv_max = 0.3\n");
  const auto named = host::load_scenario(path.string());
  robot::Scenario s = robot::paper_scenario();
  s.duration_s = 5.0;
  s.robot.base.v_max = 0.3;
  robot::MobileManipulator<double> a(named.scenario), b(s);
  for (int k = 0; k < 50'000; ++k) {
    const auto& ra = a.step();
    const auto& rb = b.step();
    REQUIRE(std::memcmp(&ra.pose, &rb.pose, sizeof ra.pose) == 0);
    REQUIRE(ra.wheel_voltage == rb.wheel_voltage);
  }
}

TEST_CASE("the CSV has one column per signal component and round-trips the doubles", "[host]") {
  robot::MobileManipulator<double> robot(robot::paper_scenario());
  host::SignalTable<double> table;
  std::vector<robot::Signals<double>> records;
  for (int k = 0; k < 3000; ++k) {
    const auto& r = robot.step();
    if (k % 7 == 0) {
      table.append(r);
      records.push_back(r);
    }
  }
  const auto path = std::filesystem::temp_directory_path() / "mobarm_test_signals.csv";
  REQUIRE(table.write_csv(path).empty());
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  CHECK(static_cast<std::size_t>(std::count(line.begin(), line.end(), ',')) + 1 ==
        robot::signal_column_count<double>());
  for (const auto& r : records) {
    REQUIRE(std::getline(in, line));
    std::stringstream fields(line);
    std::string cell;
    std::vector<double> values;
    while (std::getline(fields, cell, ',')) values.push_back(std::strtod(cell.c_str(), nullptr));
    REQUIRE(values.size() == robot::signal_column_count<double>());
    CHECK(values[0] == r.time);
    CHECK(values[1] == r.pose[0]);  // bit-exact, not approximately
    CHECK(values[4] == r.pose[3]);
  }
  CHECK_FALSE(std::getline(in, line));
  // A file that cannot be written leaves nothing behind.
  CHECK_THAT(table.write_csv("/nonexistent/dir/x.csv"), Contains("cannot write"));
}
