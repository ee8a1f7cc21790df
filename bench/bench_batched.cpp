// SPDX-License-Identifier: BSD-3-Clause
// The batched plant against the scalar one: 64 robots with their own parameters (the paper's
// spread by up to 10 %), each driven with W's inputs, stepped once as 64 RobotPlants and once as one
// BatchedRobotPlant<double, 64>; then two such batches on two threads against one thread stepping
// both; and the inner loops at the setpoints level, 64 RobotControllers each in front of its
// RobotPlant against one BatchedManipulator<double, 64>.  Throughput ratios in one run, interleaved so
// that both see the same machine load; the outputs must agree to 1e-12 so that the ratio compares
// the same work.
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "harness.hpp"
#include "mobarm/robot/batched/batched_manipulator.hpp"
#include "mobarm/robot/batched/batched_plant.hpp"
#include "mobarm/robot/robot_controller.hpp"

namespace {

constexpr int kRobots = 64;
long kSteps = 20'000;
int kRepeats = 7;

using Batch = mobarm::robot::BatchedRobotPlant<double, kRobots>;
using mobarm::robot::RobotPlant;
using mobarm::robot::RobotPlantParameters;

std::vector<RobotPlantParameters> parameters(unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> f(0.9, 1.1);
  std::vector<RobotPlantParameters> out(kRobots);
  for (auto& p : out) {
    p.wheel.b0 *= f(rng), p.wheel.a1 *= f(rng), p.wheel.a0 *= f(rng);
    p.servo.gain *= f(rng), p.servo.time_constant_s *= f(rng), p.drive.half_track_m *= f(rng);
  }
  return out;
}

struct Scalars {
  std::vector<RobotPlant<double>> plants;
  double checksum = 0;
  void run() {
    mobarm::robot::PlantInputs<double> in;
    in.servo_command = {1000.0, 1000.0, 1000.0, 1000.0};
    for (auto& p : plants) p.reset({}, {0.0, 0.0, 0.0, 0.0});
    for (long k = 0; k < kSteps; ++k) {
      for (std::size_t i = 0; i < plants.size(); ++i) {
        in.voltage_right = 1.0 + 0.01 * double(i);
        in.voltage_left = 0.8;
        plants[i].step(in);
      }
    }
    checksum = plants.back().outputs().pose.x;
    mobarm::bench::keep(checksum);
  }
};

struct Batched {
  std::unique_ptr<Batch> batch = std::make_unique<Batch>();
  double checksum = 0;
  void run() {
    Batch::Inputs in;
    for (int i = 0; i < kRobots; ++i) in.voltage_right[i] = 1.0 + 0.01 * double(i);
    in.voltage_left.setConstant(0.8);
    for (auto& c : in.servo_command) c.setConstant(1000.0);
    batch->reset_all();
    for (long k = 0; k < kSteps; ++k) batch->step(in);
    checksum = batch->outputs().x[kRobots - 1];
    mobarm::bench::keep(checksum);
  }
};

/// The setpoints every robot tracks: its own wheel speeds, the arm held a little off home.
double right_reference(int i) { return 10.0 + 0.1 * double(i); }
constexpr double kLeftReference = 8.0, kJointReference = 1.6, kHome = 1.5;

struct ScalarLoops {
  std::vector<mobarm::robot::RobotController<double>> controllers;
  std::vector<RobotPlant<double>> plants;
  double checksum = 0;
  void run() {
    mobarm::robot::Command<double> c;
    c.level = mobarm::robot::CommandLevel::kSetpoints;
    c.joint_reference = {kJointReference, kJointReference, kJointReference, kJointReference};
    for (std::size_t i = 0; i < plants.size(); ++i) {
      plants[i].reset({}, {kHome, kHome, kHome, kHome});
      const double hold = plants[i].servo_command_for(0, kHome);
      controllers[i].reset({hold, hold, hold, hold});
    }
    for (long k = 0; k < kSteps; ++k) {
      for (std::size_t i = 0; i < plants.size(); ++i) {
        c.wheel_reference = {right_reference(int(i)), kLeftReference};
        plants[i].step(controllers[i].step(plants[i].outputs(), c));
      }
    }
    checksum = plants.back().outputs().pose.x + plants.back().outputs().joint_angle[2];
    mobarm::bench::keep(checksum);
  }
};

struct BatchedLoops {
  using Loops = mobarm::robot::BatchedManipulator<double, kRobots>;
  std::unique_ptr<Loops> batch = std::make_unique<Loops>();
  double checksum = 0;
  void run() {
    Loops::Setpoints r;
    for (int i = 0; i < kRobots; ++i) r.wheel_reference_right[i] = right_reference(i);
    r.wheel_reference_left.setConstant(kLeftReference);
    for (auto& q : r.joint_reference) q.setConstant(kJointReference);
    for (int i = 0; i < kRobots; ++i) batch->reset(i, {}, {kHome, kHome, kHome, kHome});
    for (long k = 0; k < kSteps; ++k) batch->step(r);
    const auto& o = batch->plant().outputs();
    checksum = o.x[kRobots - 1] + o.joint_angle[2][kRobots - 1];
    mobarm::bench::keep(checksum);
  }
};

}  // namespace

// Usage: bench_batched [steps repeats]
int main(int argc, char** argv) {
  if (argc >= 3) kSteps = std::atol(argv[1]), kRepeats = std::atoi(argv[2]);
  const auto p = parameters(5);
  Scalars scalars;
  for (const auto& q : p) scalars.plants.push_back(RobotPlant<double>::create(q).value());
  Batched batched[2];
  for (auto& b : batched)
    if (auto e = b.batch->configure(std::span<const RobotPlantParameters, kRobots>(p.data(), kRobots))) {
      std::printf("FAILED: %s\n", mobarm::describe(*e).c_str());
      return 1;
    }

  // The same robots as whole scenarios, for the inner loops (no pushes: only the loops are timed).
  std::vector<mobarm::robot::Scenario> scenarios(kRobots, mobarm::robot::paper_scenario());
  ScalarLoops scalar_loops;
  BatchedLoops batched_loops;
  for (int i = 0; i < kRobots; ++i) {
    scenarios[i].robot.plant = p[i];
    scenarios[i].pushes = {};
    scalar_loops.controllers.push_back(mobarm::robot::RobotController<double>::create(scenarios[i]).value());
    scalar_loops.plants.push_back(RobotPlant<double>::create(p[i]).value());
  }
  // No encoders: the scalar loops run none either (what the Python BatchedRobot configures).
  if (auto e =
          batched_loops.batch->configure(std::span<const mobarm::robot::Scenario, kRobots>(scenarios.data(), kRobots),
                                         /*every_encoder=*/false)) {
    std::printf("FAILED: %s\n", mobarm::describe(*e).c_str());
    return 1;
  }

  // Every instruction level this CPU runs, the widest (what configure() picks) last.
  using mobarm::lanes::InstructionLevel;
  std::vector<InstructionLevel> levels;
  for (auto level : {InstructionLevel::kBuild, InstructionLevel::kX86_64_V3, InstructionLevel::kX86_64_V4})
    if (mobarm::lanes::supported(level)) levels.push_back(level);
  const auto widest = batched[0].batch->instruction_level();
  std::vector<std::vector<double>> t_level(levels.size());
  double worst_level_difference = 0;

  std::vector<double> t_scalar, t_batch, t_one_thread, t_two_threads, t_scalar_loops, t_batched_loops;
  const double robot_steps = double(kSteps) * kRobots;
  for (int r = 0; r < kRepeats; ++r) {
    t_scalar.push_back(mobarm::bench::seconds([&] { scalars.run(); }) / robot_steps * 1e9);
    for (std::size_t l = 0; l < levels.size(); ++l) {
      (void)batched[1].batch->select_instruction_level(levels[l]);
      t_level[l].push_back(mobarm::bench::seconds([&] { batched[1].run(); }) / robot_steps * 1e9);
      worst_level_difference = std::max(worst_level_difference, std::abs(batched[1].checksum - scalars.checksum));
    }
    (void)batched[1].batch->select_instruction_level(widest);
    t_scalar_loops.push_back(mobarm::bench::seconds([&] { scalar_loops.run(); }) / robot_steps * 1e9);
    t_batched_loops.push_back(mobarm::bench::seconds([&] { batched_loops.run(); }) / robot_steps * 1e9);
    t_batch.push_back(mobarm::bench::seconds([&] { batched[0].run(); }) / robot_steps * 1e9);
    t_one_thread.push_back(mobarm::bench::seconds([&] { batched[0].run(), batched[1].run(); }) / (2 * robot_steps) *
                           1e9);
    t_two_threads.push_back(mobarm::bench::seconds([&] {
                              std::thread other([&] { batched[1].run(); });
                              batched[0].run();
                              other.join();
                            }) /
                            (2 * robot_steps) * 1e9);
  }
  const double difference =
      std::abs(scalars.checksum - batched[0].checksum) / std::max(1.0, std::abs(scalars.checksum));
  std::printf("batched plant: robot 64's x %.15g (batch) vs %.15g (RobotPlant), relative %.2e\n", batched[0].checksum,
              scalars.checksum, difference);
  std::printf("every instruction level: robot 64's x within %.2e of RobotPlant's\n", worst_level_difference);
  const double loops_difference =
      std::abs(scalar_loops.checksum - batched_loops.checksum) / std::max(1.0, std::abs(scalar_loops.checksum));
  std::printf(
      "batched loops: robot 64's x + joint 2 %.15g (batch) vs %.15g (RobotController + RobotPlant), "
      "relative %.2e\n",
      batched_loops.checksum, scalar_loops.checksum, loops_difference);
  if (!(difference < 1e-12) || !(worst_level_difference < 1e-12 * std::max(1.0, std::abs(scalars.checksum))) ||
      !(loops_difference < 1e-12)) {
    std::printf("FAILED: the batch and the scalar plants do not compute the same thing\n");
    return 1;
  }
  mobarm::bench::JsonLog log("batched_plant");
  const auto scalar = mobarm::bench::distribution(t_scalar), batch = mobarm::bench::distribution(t_batch);
  const auto one = mobarm::bench::distribution(t_one_thread), two = mobarm::bench::distribution(t_two_threads);
  log.add("64 RobotPlants, one thread (ns per robot-step)", scalar, "ns");
  for (std::size_t l = 0; l < levels.size(); ++l) {
    const auto level = mobarm::bench::distribution(t_level[l]);
    log.add(
        std::string("BatchedRobotPlant<double, 64>, ") + mobarm::lanes::name(levels[l]) + " code (ns per robot-step)",
        level, "ns", scalar.median / level.median, "speed-up over RobotPlant");
  }
  log.add(std::string("BatchedRobotPlant<double, 64>, as configured (") + mobarm::lanes::name(widest) +
              "), one thread (ns per robot-step)",
          batch, "ns", scalar.median / batch.median, "speed-up over RobotPlant");
  const auto loops_scalar = mobarm::bench::distribution(t_scalar_loops);
  const auto loops_batch = mobarm::bench::distribution(t_batched_loops);
  log.add("64 RobotControllers + RobotPlants at the setpoints level (ns per robot-step)", loops_scalar, "ns");
  log.add(std::string("BatchedManipulator<double, 64> at the setpoints level, ") + mobarm::lanes::name(widest) +
              " (ns per robot-step)",
          loops_batch, "ns", loops_scalar.median / loops_batch.median, "speed-up over the scalar loops");
  log.add("two batches of 64, one thread (ns per robot-step)", one, "ns");
  log.add("two batches of 64, two threads (ns per robot-step)", two, "ns", one.median / two.median,
          "speed-up over one thread");
  return 0;
}
