// The main job: runs a scenario preset (the paper's by default) on the embedded defaults, prints
// the summary the paper reports, and writes the recorded signals as CSV.
//
//   mobarm_demo [--scenario paper|battery] [--out DIR] [--decimation N] [--robust] [--plants]
//               [--verify]     (then prints the SUNDIALS verification report)
//               [--raw FILE]   (binary float64 rows, for bit-for-bit comparison with the Python run:
//                               time, x, y, heading, wheel_speed[2], wheel_voltage[2], joint_angle[4], tool_arm[3])
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "mobarm/kinematics/angles.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/recorder.hpp"
#include "mobarm/host/run_summary.hpp"
#include "mobarm/robot/scenario.hpp"
#include "mobarm/robot/servo_plant.hpp"
#include "mobarm/robot/wheel_plant.hpp"
#include "mobarm/verify/verification.hpp"
#include "signals_csv.hpp"

namespace {

using mobarm::robot::MobileManipulator;
using mobarm::robot::RunSummary;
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
  auto servo = mobarm::robot::make_servo_plant<double>(sp, dt).value();
  std::printf("\nServo plant %g e^{-%g s}/(1 + %g s): lag by ZOH, then a %zu-sample delay line\n", sp.gain,
              sp.delay_s, sp.time_constant_s, servo.delay().samples());
  std::printf("%10s %8s %16s\n", "t [ms]", "k", "y/K");
  double y = 0.0;
  k = 0;
  for (long at : {100L, 128L, 129L, 200L, 399L, 407L, 1000L}) {
    for (; k <= at; ++k) y = servo.step(1.0);
    std::printf("%10.1f %8ld %16.12f\n", static_cast<double>(at) * dt * 1e3, at, y / sp.gain);
  }
  std::printf("\n");
}

void print_summary(const Scenario& s, const host::RunSummary& r, double wall_s, std::size_t ticks) {
  std::printf("Scenario '%s': %.1f s simulated at dt = %g s (%zu ticks) in %.3f s wall (%.0f x real time)\n",
              s.name, s.duration_s, s.robot.plant.dt, ticks, wall_s, s.duration_s / wall_s);
  std::printf("  voltage limit: %s, v_max = %.3f m/s, servo reading %s, supervisor %s\n",
              std::isinf(s.robot.voltage_limit_v) ? "none" : (std::to_string(s.robot.voltage_limit_v) + " V").c_str(),
              s.robot.base.v_max, s.robot.servo_reading == mobarm::robot::ServoReading::kOuterLoop ? "(b) outer PI" : "(a) unit gain",
              s.robot.supervisor.robust ? "robust" : "paper (no recovery at rest)");
  std::printf("  waypoints reached:");
  for (std::size_t i = 1; i < r.waypoint_count; ++i) std::printf(" %zu@%.2fs", i, r.waypoint_time_s[i]);
  std::printf("\n  last waypoint accepted at %.3f s; base at rest, arm switched on at %.3f s\n", r.braking_time_s,
              r.switch_time_s);
  for (std::size_t t = 0; t < r.target_count; ++t) {
    const auto& target = s.arm_targets[t];
    std::printf("  arm target %zu (%.0f, %.0f, %.0f) mm: closest %.4f mm at %.3f s %s\n", t + 1, target.x * 1e3,
                target.y * 1e3, target.z * 1e3, r.target_error_m[t] * 1e3, r.target_reached_s[t],
                r.target_error_m[t] < 1e-3 ? "reached" : "NOT reached");
  }
  std::printf("  all targets done at %.3f s\n", r.done_time_s);
  std::printf("  peak wheel voltage: right %.3f V, left %.3f V\n", r.peak_voltage_v[0], r.peak_voltage_v[1]);
  for (const auto& p : s.pushes) std::printf("  push (%+.2f, %+.2f) m at %.1f s\n", p.dx_m, p.dy_m, p.time_s);
  std::printf("  final base position (%.4f, %.4f) m, %.4f m from the last waypoint (%s); mode %s; faults 0x%x\n",
              r.final_x, r.final_y, r.final_distance_to_goal_m,
              r.final_distance_to_goal_m < s.robot.base.final_accept_radius_m ? "recovered" : "displaced",
              mobarm::control::mode_name(r.final_mode), r.faults);
}

}  // namespace

int main(int argc, char** argv) {
  std::string scenario_name = "paper", out_dir = "results";
  std::size_t decimation = 100;
  bool robust = false, plants = false, verify = false;
  std::string raw_path;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const auto value = [&]() -> std::string { return i + 1 < argc ? argv[++i] : ""; };
    if (arg == "--scenario") scenario_name = value();
    else if (arg == "--out") out_dir = value();
    else if (arg == "--decimation") decimation = std::strtoul(value().c_str(), nullptr, 10);
    else if (arg == "--robust") robust = true;
    else if (arg == "--plants") plants = true;
    else if (arg == "--verify") verify = true;
    else if (arg == "--raw") raw_path = value();
    else return fail("unknown argument '" + arg + "' (use --scenario, --out, --decimation, --robust, --plants)");
  }
  auto preset = mobarm::robot::scenario_by_name(scenario_name);
  if (!preset) return fail("unknown scenario '" + scenario_name + "' (paper, battery)");
  Scenario scenario = *preset;
  scenario.robot.supervisor.robust = robust;
  if (decimation == 0) return fail("--decimation must be a positive integer");
  if (plants) print_plant_tables(scenario.robot.plant.dt);

  auto robot = MobileManipulator<double>::create(scenario);
  if (!robot) return fail(mobarm::describe(robot.error()));
  const auto ticks = static_cast<std::size_t>(std::llround(scenario.duration_s / scenario.robot.plant.dt));
  std::vector<Record> storage(mobarm::robot::Recorder<Record>::capacity_for(ticks, decimation));
  mobarm::robot::Recorder<Record> recorder(storage, decimation);
  host::RunSummary summary(scenario);
  const auto start = std::chrono::steady_clock::now();
  robot->run(scenario.duration_s, [&](const Record& r) noexcept {
    recorder(r);
    summary(r);
  });
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  print_summary(scenario, summary, wall, ticks);

  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) return fail("cannot create '" + out_dir + "': " + ec.message());
  const std::string path = out_dir + "/" + scenario_name + "_signals.csv";
  if (!mobarm::apps::write_signals_csv(path, recorder.records())) return fail("cannot write '" + path + "': " + std::strerror(errno));
  std::printf("  signals (every %zu ticks, %zu rows): %s\n", decimation, recorder.size(), path.c_str());
  if (!raw_path.empty()) {
    std::FILE* f = std::fopen(raw_path.c_str(), "wb");
    if (!f) return fail("cannot write '" + raw_path + "'");
    for (const Record& r : recorder.records()) {
      const double row[] = {r.time_s, r.x, r.y, r.heading, r.wheel_speed[0], r.wheel_speed[1], r.wheel_voltage[0],
                            r.wheel_voltage[1], r.joint_angle[0], r.joint_angle[1], r.joint_angle[2], r.joint_angle[3],
                            r.tool_arm[0], r.tool_arm[1], r.tool_arm[2]};
      std::fwrite(row, sizeof row, 1, f);
    }
    if (std::fclose(f) != 0) return fail("cannot write '" + raw_path + "'");
  }
  if (verify) std::printf("\n%s", mobarm::verify::full_report(scenario).c_str());
  return 0;
}
