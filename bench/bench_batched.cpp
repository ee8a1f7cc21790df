// SPDX-License-Identifier: BSD-3-Clause
// The batched plant against the scalar one: 64 robots with their own parameters (the paper's
// spread by up to 10 %), each driven with W's inputs, stepped once as 64 RobotPlants and once as one
// BatchedRobotPlant<double, 64>; then two such batches on two threads against one thread stepping
// both.  Throughput ratios in one run, interleaved so that both see the same machine load; the
// outputs must agree to 1e-12 so that the ratio compares the same work.
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "harness.hpp"
#include "mobarm/robot/batched_plant.hpp"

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

  // Every instruction level this CPU runs, the widest (what configure() picks) last.
  using mobarm::lanes::InstructionLevel;
  std::vector<InstructionLevel> levels;
  for (auto level : {InstructionLevel::kBuild, InstructionLevel::kX86_64_V3, InstructionLevel::kX86_64_V4})
    if (mobarm::lanes::supported(level)) levels.push_back(level);
  const auto widest = batched[0].batch->instruction_level();
  std::vector<std::vector<double>> t_level(levels.size());
  double worst_level_difference = 0;

  std::vector<double> t_scalar, t_batch, t_one_thread, t_two_threads;
  const double robot_steps = double(kSteps) * kRobots;
  for (int r = 0; r < kRepeats; ++r) {
    t_scalar.push_back(mobarm::bench::seconds([&] { scalars.run(); }) / robot_steps * 1e9);
    for (std::size_t l = 0; l < levels.size(); ++l) {
      (void)batched[1].batch->select_instruction_level(levels[l]);
      t_level[l].push_back(mobarm::bench::seconds([&] { batched[1].run(); }) / robot_steps * 1e9);
      worst_level_difference = std::max(worst_level_difference, std::abs(batched[1].checksum - scalars.checksum));
    }
    (void)batched[1].batch->select_instruction_level(widest);
    t_batch.push_back(mobarm::bench::seconds([&] { batched[0].run(); }) / robot_steps * 1e9);
    t_one_thread.push_back(mobarm::bench::seconds([&] { batched[0].run(), batched[1].run(); }) / (2 * robot_steps) * 1e9);
    t_two_threads.push_back(mobarm::bench::seconds([&] {
      std::thread other([&] { batched[1].run(); });
      batched[0].run();
      other.join();
    }) / (2 * robot_steps) * 1e9);
  }
  const double difference = std::abs(scalars.checksum - batched[0].checksum) / std::max(1.0, std::abs(scalars.checksum));
  std::printf("batched plant: robot 64's x %.15g (batch) vs %.15g (RobotPlant), relative %.2e\n", batched[0].checksum,
              scalars.checksum, difference);
  std::printf("every instruction level: robot 64's x within %.2e of RobotPlant's\n", worst_level_difference);
  if (!(difference < 1e-12) || !(worst_level_difference < 1e-12 * std::max(1.0, std::abs(scalars.checksum)))) {
    std::printf("FAILED: the batch and the scalar plants do not compute the same thing\n");
    return 1;
  }
  mobarm::bench::JsonLog log("batched_plant");
  const auto scalar = mobarm::bench::distribution(t_scalar), batch = mobarm::bench::distribution(t_batch);
  const auto one = mobarm::bench::distribution(t_one_thread), two = mobarm::bench::distribution(t_two_threads);
  log.add("64 RobotPlants, one thread (ns per robot-step)", scalar, "ns");
  for (std::size_t l = 0; l < levels.size(); ++l) {
    const auto level = mobarm::bench::distribution(t_level[l]);
    log.add(std::string("BatchedRobotPlant<double, 64>, ") + mobarm::lanes::name(levels[l]) + " code (ns per robot-step)",
            level, "ns", scalar.median / level.median, "speed-up over RobotPlant");
  }
  log.add(std::string("BatchedRobotPlant<double, 64>, as configured (") + mobarm::lanes::name(widest) +
              "), one thread (ns per robot-step)",
          batch, "ns", scalar.median / batch.median, "speed-up over RobotPlant");
  log.add("two batches of 64, one thread (ns per robot-step)", one, "ns");
  log.add("two batches of 64, two threads (ns per robot-step)", two, "ns", one.median / two.median,
          "speed-up over one thread");
  return 0;
}
