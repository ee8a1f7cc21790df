// SPDX-License-Identifier: BSD-3-Clause
// The main job: runs a scenario (the paper's preset by default) on the embedded defaults, prints
// the summary the paper reports, and writes the recorded signals as CSV.
//
//   mobarm_demo [--scenario paper|battery|FILE.toml] [--set KEY=VALUE ...] [--out DIR]
//               [--decimation N] [--robust] [--plants] [--params] [--verify]
//
// --set overrides a field after the file (`--set base.v_max=0.3`); --params prints every field
// with its value, unit and source and exits; --verify prints the SUNDIALS verification report.
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "mobarm/host/run_summary.hpp"
#include "mobarm/host/scenario_file.hpp"
#include "mobarm/host/signal_table.hpp"
#include "mobarm/kinematics/angles.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/recorder.hpp"
#include "mobarm/robot/scenario.hpp"
#include "mobarm/robot/servo_plant.hpp"
#include "mobarm/robot/wheel_plant.hpp"
#include "mobarm/verify/verification.hpp"

namespace {

using mobarm::host::RunSummary;
using mobarm::robot::MobileManipulator;
using mobarm::robot::Scenario;
using Record = mobarm::robot::Signals<double>;

int fail(const std::string& message) {
  std::fprintf(stderr, "mobarm_demo: %s\n", message.c_str());
  return 2;
}

void print_plant_tables(double dt) {
  const mobarm::robot::WheelPlantParameters wp;
  mobarm::robot::WheelPlant<double> wheel(wp, dt);
  std::printf("Wheel plant 41.83/(s^2+8.699s+12.91), ZOH at dt = %g s, unit step [V] -> [rad/s]\n", dt);
  std::printf("K_s = %.9f (rad/s)/V, w_n = %.9f rad/s, xi = %.9f\n", wp.static_gain(), wp.natural_frequency(),
              wp.damping_ratio());
  std::printf("%10s %16s\n", "t [s]", "y [rad/s]");
  long k = 0;
  for (double t : {0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 5.0}) {
    for (const long until = std::lround(t / dt); k < until; ++k) wheel.step(1.0);
    std::printf("%10.3f %16.12f\n", t, wheel.speed());
  }
  const mobarm::robot::ServoPlantParameters sp;
  auto servo = mobarm::robot::ServoPlant<double>::create(sp, dt).value();
  std::printf("\nServo plant %g e^{-%g s}/(1 + %g s): lag by ZOH, then a %zu-sample delay line\n", sp.gain, sp.delay_s,
              sp.time_constant_s, servo.delay().samples());
  std::printf("%10s %8s %16s\n", "t [ms]", "k", "y/K");
  double y = 0.0;
  k = 0;
  for (long at : {100L, 128L, 129L, 200L, 399L, 407L, 1000L}) {
    for (; k <= at; ++k) y = servo.step(1.0);
    std::printf("%10.1f %8ld %16.12f\n", static_cast<double>(at) * dt * 1e3, at, y / sp.gain);
  }
  std::printf("\n");
}

void print_summary(const std::string& name, const Scenario& s, const RunSummary& r, double wall_s, std::size_t ticks) {
  std::printf("Scenario '%s': %zu ticks in %.3f s wall (%.0f x real time)\n", name.c_str(), ticks, wall_s,
              s.duration_s / wall_s);
  std::printf("%s", mobarm::host::format_summary(s, r).c_str());
}

int run(int argc, char** argv) {
  std::string source = "paper", out_dir = "results";
  std::vector<std::string> sets;
  std::size_t decimation = 100;
  bool robust = false, plants = false, verify = false, params = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw mobarm::host::ScenarioError(arg + " needs a value");
      return argv[++i];
    };
    if (arg == "--scenario")
      source = value();
    else if (arg == "--set")
      sets.push_back(value());
    else if (arg == "--out")
      out_dir = value();
    else if (arg == "--decimation") {
      const std::string text = value();
      char* end = nullptr;
      errno = 0;
      const unsigned long long n = std::strtoull(text.c_str(), &end, 10);
      if (text.empty() || *end != '\0' || errno == ERANGE || n == 0 || text[0] == '-')
        return fail("--decimation = '" + text + "': expected a positive integer");
      decimation = static_cast<std::size_t>(n);
    } else if (arg == "--robust")
      robust = true;
    else if (arg == "--plants")
      plants = true;
    else if (arg == "--params")
      params = true;
    else if (arg == "--verify")
      verify = true;
    else
      return fail("unknown argument '" + arg +
                  "' (use --scenario, --set, --out, --decimation, --robust, --plants, --params, --verify)");
  }
  if (robust) sets.push_back("supervisor.robust=true");
  auto named = mobarm::host::load_scenario(source, sets);
  const Scenario& scenario = named.scenario;
  if (params) {
    std::printf("%s", mobarm::host::describe_parameters(scenario).c_str());
    return 0;
  }
  if (plants) print_plant_tables(scenario.robot.plant.dt);
  if (verify) mobarm::throw_if(mobarm::verify::check_horizon(scenario));  // before the run, not after

  auto robot = MobileManipulator<double>::create(scenario);
  if (!robot) return fail(mobarm::describe(robot.error()));
  const auto ticks = static_cast<std::size_t>(
      mobarm::value_or_throw(mobarm::ticks_for("duration_s", scenario.duration_s, scenario.robot.plant.dt)));
  mobarm::host::SignalTable<double> table;
  table.reserve(mobarm::value_or_throw(mobarm::host::SignalTable<double>::plan_rows(
      static_cast<std::int64_t>(ticks), static_cast<std::int64_t>(decimation))));
  // The output folder before the run (after the memory plan, which may still refuse it): an
  // unusable --out is reported at once, not after the simulation.
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec || !std::filesystem::is_directory(out_dir))
    return fail("cannot create '" + out_dir + "': " + (ec ? ec.message() : "not a directory"));
  RunSummary summary(scenario);
  std::size_t k = 0;
  const auto start = std::chrono::steady_clock::now();
  robot->run(scenario.duration_s, [&](const Record& r) {
    if (k++ % decimation == 0) table.append(r);
    summary(r);
  });
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  print_summary(named.name, scenario, summary, wall, ticks);

  const std::string path = out_dir + "/" + named.name + "_signals.csv";
  if (auto error = table.write_csv(path); !error.empty()) return fail(error);
  std::printf("  signals (every %zu ticks, %zu rows): %s\n", decimation, table.rows(), path.c_str());
  if (verify) {
    const auto report =
        mobarm::verify::full_report(scenario, [](const char* stage) { std::fprintf(stderr, "  ... %s\n", stage); });
    std::printf("\n%s", report.c_str());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {  // a bad scenario file, --set or parameter: one line, exit 2
    return fail(e.what());
  }
}
