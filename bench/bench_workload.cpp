// SPDX-License-Identifier: BSD-3-Clause
// Workload W (issue: 1.2e6 steps at 0.1 ms): two ZOH wheel plants driven with 1.0 and 0.8 V, four
// servo plants 0.001/(1 + 0.0271 s) each with the exact 128-sample delay, driven with 1000, the pose
// from the wheels; all 6 outputs and the pose recorded every step.  Once through mobarm's
// RobotPlant, once as a hand-written loop of the same arithmetic in this executable; the outputs
// must agree to 1e-12 so that the ratio compares the same work.
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "harness.hpp"
#include "mobarm/core/numeric.hpp"
#include "mobarm/robot/robot_plant.hpp"

namespace {

long kSteps = 1'200'000;
int kRepeats = 7;
constexpr int kColumns = 9;  // wheel R, wheel L, servo 0..3, x, y, theta

using Plant = mobarm::robot::RobotPlant<double>;

void run_mobarm(Plant& plant, std::vector<double>& out) {
  mobarm::robot::PlantInputs<double> in;
  in.voltage_right = 1.0;
  in.voltage_left = 0.8;
  in.servo_command = {1000.0, 1000.0, 1000.0, 1000.0};
  plant.reset(mobarm::kinematics::Pose<double>{}, {0.0, 0.0, 0.0, 0.0});
  double* row = out.data();
  for (long k = 0; k < kSteps; ++k, row += kColumns) {
    plant.step(in);
    const auto& o = plant.outputs();
    row[0] = o.wheel_speed_right;
    row[1] = o.wheel_speed_left;
    for (int j = 0; j < 4; ++j) row[2 + j] = o.joint_angle[j];
    row[6] = o.pose.x;
    row[7] = o.pose.y;
    row[8] = o.pose.theta;
  }
}

/// The same arithmetic with plain doubles, as a C++ programmer would write it for this one workload:
/// the same safety work as RobotPlant (finite checks on inputs and outputs, the subnormal flush of
/// the plant states, wrapped and continuous heading in compensated sums), but no abstraction, and
/// one ring index shared by the four equal delays.
struct HandWritten {
  // Wheel: increment form of the ZOH, the angle-increment row, the output row.
  double a00, a01, a10, a11, b0, b1, c0, c1, g0, g1, h;
  double lag_a, lag_b, lag_c;  // lag: x += lag_a x + lag_b u, y = lag_c x
  double radius, half_track, dt;
  std::size_t delay;

  void run(std::vector<double>& out) const {
    double w[2][2] = {{0, 0}, {0, 0}};
    const double u[2] = {1.0, 0.8};
    double lag[4] = {0, 0, 0, 0};
    std::array<std::array<double, 256>, 4> ring{};
    std::size_t head = 0;
    double x = 0, y = 0, theta = 0, heading = 0, cx = 0, cy = 0, ct = 0, ch = 0;  // Neumaier sums
    const auto flush = [](double& v) { v = std::abs(v) < mobarm::kFlushBelow<double> ? 0.0 : v; };
    double* row = out.data();
    const auto add = [](double& sum, double& comp, double v) {
      const double t = sum + v;
      comp += std::abs(sum) >= std::abs(v) ? (sum - t) + v : (v - t) + sum;
      sum = t;
    };
    for (long k = 0; k < kSteps; ++k, row += kColumns) {
      double increment[2];
      for (int s = 0; s < 2; ++s) {
        increment[s] = g0 * w[s][0] + g1 * w[s][1] + h * u[s];
        const double d0 = a00 * w[s][0] + a01 * w[s][1] + b0 * u[s];
        const double d1 = a10 * w[s][0] + a11 * w[s][1] + b1 * u[s];
        w[s][0] += d0;
        w[s][1] += d1;
        flush(w[s][0]);
        flush(w[s][1]);
      }
      double angle[4];
      for (int j = 0; j < 4; ++j) {
        const double lag_out = lag_c * lag[j];
        lag[j] += lag_a * lag[j] + lag_b * 1000.0;
        flush(lag[j]);
        angle[j] = ring[j][head];
        ring[j][head] = lag_out;
      }
      head = head + 1 == delay ? 0 : head + 1;
      for (int j = 0; j < 4; ++j) angle[j] = ring[j][head];  // the next output, as angle() reads it
      const double rim_r = radius * (increment[0] / dt), rim_l = radius * (increment[1] / dt);
      const double v = (rim_r + rim_l) / 2, omega = (rim_r - rim_l) / (2 * half_track);
      const double half_turn = omega * dt / 2;
      const double sinc = std::abs(half_turn) < 1e-3 ? 1 - half_turn * half_turn / 6 * (1 - half_turn * half_turn / 20)
                                                     : std::sin(half_turn) / half_turn;
      const double chord = v * dt * sinc, mid = (theta + ct) + half_turn;
      add(x, cx, chord * std::cos(mid));
      add(y, cy, chord * std::sin(mid));
      add(theta, ct, omega * dt);
      add(heading, ch, omega * dt);
      if (theta + ct > M_PI) add(theta, ct, -2 * M_PI);
      // RobotPlant's contract includes refusing non-finite values; the hand loop pays for it too.
      bool finite = std::isfinite(u[0]) && std::isfinite(u[1]) && std::isfinite(x + cx) && std::isfinite(y + cy) &&
                    std::isfinite(heading + ch);
      for (int j = 0; j < 4; ++j) finite = finite && std::isfinite(angle[j]);
      if (!finite) return;
      row[0] = c0 * w[0][0] + c1 * w[0][1];
      row[1] = c0 * w[1][0] + c1 * w[1][1];
      for (int j = 0; j < 4; ++j) row[2 + j] = angle[j];
      row[6] = x + cx;
      row[7] = y + cy;
      row[8] = theta + ct;
      mobarm::bench::keep(row[8]);
    }
  }
};

}  // namespace

// Usage: bench_workload [steps repeats [mobarm|hand]]; the last form runs one loop only, for
// instruction counts under callgrind (which are repeatable where wall time on a shared machine is not).
int main(int argc, char** argv) {
  if (argc >= 3) {
    kSteps = std::atol(argv[1]);
    kRepeats = std::atoi(argv[2]);
  }
  const std::string only = argc >= 4 ? argv[3] : "";
  Plant plant;
  const auto& wheel = plant.wheel(0).plant();
  const auto& servo = plant.servo(0);
  // The increment row is private to WheelPlant; recover it from two probe steps.
  mobarm::robot::WheelPlant<double> probe;
  const double h = probe.step(1.0).angle_increment;
  probe.set_state({1.0, 0.0});
  const double g0 = probe.step(0.0).angle_increment;
  probe.set_state({0.0, 1.0});
  const double g1 = probe.step(0.0).angle_increment;
  const auto dA = wheel.a_minus_identity();
  HandWritten hand{dA(0, 0),
                   dA(0, 1),
                   dA(1, 0),
                   dA(1, 1),
                   wheel.b()(0),
                   wheel.b()(1),
                   wheel.c()(0),
                   wheel.c()(1),
                   g0,
                   g1,
                   h,
                   servo.lag().a_minus_identity()(0, 0),
                   servo.lag().b()(0, 0),
                   servo.lag().c()(0, 0),
                   0.0095,
                   0.24,
                   1e-4,
                   servo.delay().samples()};

  std::vector<double> ours(kSteps * kColumns), theirs(kSteps * kColumns);
  std::vector<double> t_ours, t_hand;
  if (only == "mobarm") return run_mobarm(plant, ours), 0;
  if (only == "hand") return hand.run(theirs), 0;
  for (int r = 0; r < kRepeats; ++r) {  // interleaved, so both see the same machine load
    t_ours.push_back(mobarm::bench::seconds([&] { run_mobarm(plant, ours); }) / static_cast<double>(kSteps) * 1e9);
    t_hand.push_back(mobarm::bench::seconds([&] { hand.run(theirs); }) / static_cast<double>(kSteps) * 1e9);
  }
  double worst = 0;
  for (std::size_t i = 0; i < ours.size(); ++i)
    worst = std::max(worst, std::abs(ours[i] - theirs[i]) / std::max(1.0, std::abs(theirs[i])));
  std::printf("W: outputs of mobarm and the hand-written loop agree to %.2e (relative)\n", worst);
  if (worst > 1e-12) {
    std::printf("FAILED: the two loops do not compute the same thing\n");
    return 1;
  }
  mobarm::bench::JsonLog log("workload_w");
  const auto d_ours = mobarm::bench::distribution(t_ours), d_hand = mobarm::bench::distribution(t_hand);
  log.add("W hand-written loop (ns/step)", d_hand, "ns");
  log.add("W through mobarm RobotPlant (ns/step)", d_ours, "ns", d_ours.median / d_hand.median, "hand-written");
  return 0;
}
