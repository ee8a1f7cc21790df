// SPDX-License-Identifier: BSD-3-Clause
// The batched plant against N scalar RobotPlants (the reference): every output of every robot at
// every step over the paper's kind of inputs, each robot with its own parameters; faults per robot;
// the configuration errors; the lanes' sin and cos against libm.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <optional>
#include <random>
#include <vector>

#include "mobarm/core/lanes.hpp"
#include "mobarm/robot/batched/batched_plant.hpp"
#include "support/tolerances.hpp"

namespace {

using mobarm::robot::BatchedRobotPlant;
using mobarm::robot::RobotPlant;
using mobarm::robot::RobotPlantParameters;
using mobarm::test::kEnginesAgreeRel;
using mobarm::test::kFloatEnginesAgreeRel;
using mobarm::test::kMachineEps;

/// The paper's robot with each coefficient spread by up to +-`spread` (relative), robot by robot.
std::vector<RobotPlantParameters> spread_parameters(int n, double spread, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> f(1 - spread, 1 + spread);
  std::vector<RobotPlantParameters> out(n);
  for (auto& p : out) {
    p.wheel.b0 *= f(rng), p.wheel.a1 *= f(rng), p.wheel.a0 *= f(rng);
    p.servo.gain *= f(rng), p.servo.time_constant_s *= f(rng);
    p.drive.half_track_m *= f(rng), p.drive.wheel_radius_right_m *= f(rng), p.drive.wheel_radius_left_m *= f(rng);
  }
  return out;
}

/// Inputs of the paper's kind for robot i at step k: wheel voltages that drive, turn, reverse and
/// stop, servo commands stepping through the range.
struct Drive {
  double t(long k) const { return double(k) * 1e-4; }
  double voltage(int i, int side, long k) const {
    const double phase = 0.3 * i + (side ? 0.7 : 0.0);
    return 20.0 * std::sin(0.4 * t(k) + phase) + (t(k) > 7.0 && t(k) < 8.0 ? -30.0 : 0.0);
  }
  double servo(int i, int j, long k) const {
    return 1000.0 * (1.5 + std::sin(0.9 * t(k) + 0.5 * j + 0.1 * i)) + (long(t(k)) % 3 == 0 ? 300.0 : 0.0);
  }
};

using mobarm::lanes::InstructionLevel;

/// Every instruction level this CPU runs (the batch's kernels are compiled for each).
std::vector<InstructionLevel> levels_here() {
  std::vector<InstructionLevel> out;
  for (auto level : {InstructionLevel::kBuild, InstructionLevel::kX86_64_V3, InstructionLevel::kX86_64_V4})
    if (mobarm::lanes::supported(level)) out.push_back(level);
  return out;
}

/// What the inputs do to one robot of the batch besides the paper's driving.
enum class Hostile {
  kNone,
  kNanInput,  ///< robot 2's left voltage is NaN every 1000th step: it holds its last input
  kOverflow,  ///< robot 3 gets 1e-8 of the largest finite voltage, then the largest on and on:
              ///< its state overflows mid-run and freezes
  kSpin,      ///< robot 1 turns on the spot at +-10 kV: turns past the sinc's series branch
};

/// Runs `check(level)` at every instruction level this CPU runs, the level named in any failure.
template <class Check>
void at_every_level(Check&& check) {
  for (auto level : levels_here()) {
    INFO("instruction level " << mobarm::lanes::name(level));
    check(level);
  }
}

template <typename Scalar, int N>
double worst_difference(long steps, double spread, Hostile hostile = Hostile::kNone,
                        InstructionLevel level = mobarm::lanes::widest_supported()) {
  const auto params = spread_parameters(N, spread, 11);
  auto batch = std::make_unique<BatchedRobotPlant<Scalar, N>>();
  REQUIRE_FALSE(batch->configure(std::span<const RobotPlantParameters, N>(params.data(), N)));
  CHECK(batch->instruction_level() == mobarm::lanes::widest_supported());
  REQUIRE_FALSE(batch->select_instruction_level(level));
  CHECK(batch->instruction_level() == level);
  std::vector<RobotPlant<Scalar>> scalar;
  for (const auto& p : params) scalar.push_back(RobotPlant<Scalar>::create(p).value());
  for (int i = 0; i < N; ++i) {
    const mobarm::kinematics::Pose<Scalar> start{Scalar(0.1 * i), Scalar(-0.2 * i), Scalar(0.5), Scalar(0.5)};
    const std::array<Scalar, 4> joints{Scalar(1.5), Scalar(1.4), Scalar(1.6), Scalar(1.57)};
    batch->reset(i, start, joints);
    scalar[i].reset(start, joints);
  }
  Drive drive;
  typename BatchedRobotPlant<Scalar, N>::Inputs in;
  double worst = 0;
  const auto compare = [&](double a, double b) {
    worst = std::max(worst, std::abs(a - b) / std::max(1.0, std::abs(b)));
  };
  long fast_turns = 0;                           // steps of robot 1 past the sinc's series branch
  std::optional<Scalar> frozen_x, frozen_speed;  // robot 3's outputs when it froze
  for (long k = 0; k < steps; ++k) {
    for (int i = 0; i < N; ++i) {
      mobarm::robot::PlantInputs<Scalar> u;
      u.voltage_right = Scalar(drive.voltage(i, 0, k));
      u.voltage_left = Scalar(drive.voltage(i, 1, k));
      for (int j = 0; j < 4; ++j) u.servo_command[j] = Scalar(drive.servo(i, j, k));
      if (hostile == Hostile::kNanInput && i == 2 && k % 1000 == 500) u.voltage_left = Scalar(NAN);
      if (hostile == Hostile::kOverflow && i == 3 && (k == 700 || k >= 900))
        u.voltage_right = std::numeric_limits<Scalar>::max() / Scalar(k == 700 ? 1e8 : 1);
      if (hostile == Hostile::kSpin && i == 1) u.voltage_right = Scalar(1e4), u.voltage_left = Scalar(-1e4);
      in.voltage_right[i] = u.voltage_right;
      in.voltage_left[i] = u.voltage_left;
      for (int j = 0; j < 4; ++j) in.servo_command[j][i] = u.servo_command[j];
      scalar[i].step(u);
    }
    batch->step(in);
    const auto& o = batch->outputs();
    for (int i = 0; i < N; ++i) {
      CHECK(batch->faults(i) == scalar[i].faults());
      // A heading of 1e288 rad has ulps of many turns: robot 3's pose there is the rounding's, in
      // either, so it is held to the same freeze and the same range instead.
      if (hostile == Hostile::kOverflow && i == 3) {
        CHECK(o.theta[i] > -std::numbers::pi_v<Scalar>);
        CHECK(o.theta[i] <= std::numbers::pi_v<Scalar>);
        if (batch->faults(i) != 0) {
          if (!frozen_x) frozen_x = o.x[i], frozen_speed = o.wheel_speed_right[i];
          CHECK(o.x[i] == *frozen_x);
          CHECK(o.wheel_speed_right[i] == *frozen_speed);
        }
        continue;
      }
      const auto& s = scalar[i].outputs();
      compare(o.wheel_speed_right[i], s.wheel_speed_right);
      compare(o.wheel_speed_left[i], s.wheel_speed_left);
      for (int j = 0; j < 4; ++j) compare(o.joint_angle[j][i], s.joint_angle[j]);
      compare(o.wheel_angle[0][i], s.wheel_angle[0]);
      compare(o.wheel_angle[1][i], s.wheel_angle[1]);
      compare(o.x[i], s.pose.x);
      compare(o.y[i], s.pose.y);
      compare(o.theta[i], s.pose.theta);
      compare(o.heading[i], s.pose.heading);
      compare(o.v[i], s.twist.v);
      compare(o.omega[i], s.twist.omega);
    }
    const double series_below = std::is_same_v<Scalar, float> ? 3e-2 : 1e-3;
    if (N > 1 && std::abs(double(scalar[1].outputs().twist.omega) * 1e-4 / 2) >= series_below) ++fast_turns;
  }
  // Each hostile case reaches what it is there for.
  if (hostile == Hostile::kOverflow) CHECK(scalar[3].faults() == mobarm::robot::kFaultNonFiniteState);
  if (hostile == Hostile::kSpin) CHECK(fast_turns > steps / 2);
  if (hostile == Hostile::kNanInput) CHECK(scalar[2].faults() == mobarm::robot::kFaultNonFiniteInput);
  return worst;
}

}  // namespace

TEST_CASE("lanes: sincos is within 2 ulp of libm for |x| < 1e4 (1e-30 absolute at the zeros)") {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> wide(-1e4, 1e4), narrow(-4.0, 4.0);
  double worst = 0;
  for (int rep = 0; rep < 4000; ++rep) {
    std::array<double, 32> x, s, c;
    for (int i = 0; i < 32; ++i) x[i] = rep % 2 ? wide(rng) : narrow(rng);
    if (rep == 0) x[0] = 0.0, x[1] = -0.0, x[2] = std::numbers::pi, x[3] = -std::numbers::pi / 2;
    using One = mobarm::lanes::Lanes<double, 1>;
    for (int i = 0; i < 32; ++i) {
      One::Vector vs, vc;
      One::sincos(One::splat(x[i]), vs, vc);
      s[i] = vs[0], c[i] = vc[0];
    }
    for (int i = 0; i < 32; ++i) {
      // At a zero of sin or cos the value is the reduction's residue (1e-16 at x = pi): measured
      // absolutely there, against 1e-30.
      const auto ulps = [](double a, double b) {
        if (std::abs(a - b) < 1e-30) return 0.0;
        return std::abs(a - b) / std::ldexp(1.0, std::ilogb(std::max(std::abs(b), 1e-300)) - 52);
      };
      worst = std::max({worst, ulps(s[i], std::sin(x[i])), ulps(c[i], std::cos(x[i]))});
    }
  }
  CHECK(worst <= 2.0);
}

TEST_CASE("lanes: sincos beyond 1e4 rad, at inf and NaN is libm's, lane by lane beside reduced lanes") {
  using L = mobarm::lanes::Lanes<double, 4>;
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> exponent(4.0, 308.0), near(-3.0, 3.0);
  for (int rep = 0; rep < 2000; ++rep) {
    // Two lanes far out (either sign), two reduced; the far ones at 1e4 exactly, inf and NaN too.
    L::Vector x{std::pow(10.0, exponent(rng)) * (rep % 2 ? -1 : 1), near(rng), near(rng),
                -std::pow(10.0, exponent(rng))};
    if (rep == 0) x[0] = 1e4, x[3] = -1e4;
    if (rep == 1) x[0] = INFINITY, x[3] = NAN;
    L::Vector s, c;
    L::sincos(x, s, c);
    for (int k : {0, 3}) {
      INFO("x = " << x[k]);
      if (std::isnan(std::sin(x[k]))) {
        CHECK(std::isnan(s[k]));
        CHECK(std::isnan(c[k]));
      } else {
        CHECK(s[k] == std::sin(x[k]));
        CHECK(c[k] == std::cos(x[k]));
      }
    }
    for (int k : {1, 2}) {
      CHECK(std::abs(s[k] - std::sin(x[k])) <= 2 * kMachineEps);
      CHECK(std::abs(c[k] - std::cos(x[k])) <= 2 * kMachineEps);
    }
  }
}

TEST_CASE("lanes: atan2 is within 2 ulp of libm over every quadrant and 600 decades, with its zeros and infinities") {
  using L = mobarm::lanes::Lanes<double, 4>;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> unit(-1.0, 1.0), exponent(-300.0, 300.0);
  const auto ulps = [](double a, double b) -> double {
    if (std::signbit(a) != std::signbit(b)) return INFINITY;
    if (a == b) return 0.0;
    return std::abs(a - b) / (std::nextafter(std::abs(b), INFINITY) - std::abs(b));
  };
  double worst = 0;
  for (int rep = 0; rep < 200'000; ++rep) {
    L::Vector y, x;
    for (int k = 0; k < 4; ++k) {
      y[k] = unit(rng), x[k] = unit(rng);
      if (rep % 3 == 0) y[k] *= std::pow(10.0, exponent(rng)), x[k] *= std::pow(10.0, exponent(rng));
    }
    const L::Vector r = L::atan2(y, x);
    for (int k = 0; k < 4; ++k) worst = std::max(worst, ulps(r[k], std::atan2(y[k], x[k])));
  }
  CHECK(worst <= 2.0);
  // Signed zeros, the axes, subnormals, infinities and NaN: libm's values exactly.
  const double inf = INFINITY, tiny = 5e-324;
  const double cases[][2] = {{0.0, 0.0},  {-0.0, 0.0},  {0.0, -0.0}, {-0.0, -0.0}, {1.0, 0.0},    {-1.0, -0.0},
                             {0.0, -1.0}, {-0.0, -1.0}, {tiny, 1.0}, {1.0, tiny},  {tiny, -tiny}, {1e308, -1e308},
                             {inf, 1.0},  {1.0, -inf},  {-inf, inf}, {inf, -inf},  {NAN, 1.0},    {1.0, NAN}};
  for (const auto& c : cases) {
    INFO("atan2(" << c[0] << ", " << c[1] << ")");
    const L::Vector r = L::atan2(L::splat(c[0]), L::splat(c[1]));
    const double want = std::atan2(c[0], c[1]);
    if (std::isnan(want))
      CHECK(std::isnan(r[0]));
    else
      CHECK(ulps(r[0], want) <= 1.0);
  }
  // Float lanes: within 2 float ulp.
  using F = mobarm::lanes::Lanes<float, 8>;
  float worst_float = 0;
  for (int rep = 0; rep < 20'000; ++rep) {
    F::Vector y, x;
    for (int k = 0; k < 8; ++k) y[k] = float(unit(rng)), x[k] = float(unit(rng));
    const F::Vector r = F::atan2(y, x);
    for (int k = 0; k < 8; ++k) {
      const float want = std::atan2(y[k], x[k]);
      worst_float =
          std::max(worst_float, std::abs(r[k] - want) / (std::nextafter(std::abs(want), INFINITY) - std::abs(want)));
    }
  }
  CHECK(worst_float <= 2.0f);
}

TEST_CASE(
    "batched plant: 16 robots with their own parameters equal 16 RobotPlants within 1e-12 (double, every level)") {
  at_every_level([](InstructionLevel level) {
    CHECK(worst_difference<double, 16>(100'000, 0.2, Hostile::kNone, level) < kEnginesAgreeRel);
  });
}

TEST_CASE("batched plant: 64 robots equal 64 RobotPlants within 1e-12 (double, 2 s, every level)") {
  at_every_level([](InstructionLevel level) {
    CHECK(worst_difference<double, 64>(20'000, 0.1, Hostile::kNone, level) < kEnginesAgreeRel);
  });
}

TEST_CASE("batched plant: a batch that is no multiple of the vector width (13 robots: 8 + 4 + 1) at every level") {
  at_every_level([](InstructionLevel level) {
    CHECK(worst_difference<double, 13>(20'000, 0.2, Hostile::kNone, level) < kEnginesAgreeRel);
  });
}

TEST_CASE("batched plant: float lanes follow RobotPlant<float> (pose within 1e-5 relative, every level)") {
  // float's sin and cos here and in libm differ by an ulp, and the pose integrates them.
  at_every_level([](InstructionLevel level) {
    CHECK(worst_difference<float, 16>(50'000, 0.2, Hostile::kNone, level) < kFloatEnginesAgreeRel);
    CHECK(worst_difference<float, 7>(20'000, 0.2, Hostile::kNone, level) < kFloatEnginesAgreeRel);
  });
}

TEST_CASE("batched plant: an instruction level outside the enumeration is refused, naming it") {
  auto batch = std::make_unique<BatchedRobotPlant<double, 4>>();
  std::array<RobotPlantParameters, 4> p{};
  REQUIRE_FALSE(batch->configure(p));
  const auto before = batch->instruction_level();
  for (int bad : {1, 2, 5, -1, 1 << 30}) {
    auto e = batch->select_instruction_level(static_cast<InstructionLevel>(bad));
    REQUIRE(e);
    CHECK(e->code == mobarm::ErrorCode::kUnsupported);
    CHECK(std::string(e->parameter) == "instruction_level");
    CHECK(e->value == double(bad));
    CHECK(batch->instruction_level() == before);
  }
  CHECK(mobarm::describe(*batch->select_instruction_level(static_cast<InstructionLevel>(9))) ==
        "instruction_level = 9: not supported by this CPU or build");
}

TEST_CASE("batched plant: a non-finite input holds that robot's last input and flags that robot only") {
  at_every_level([](InstructionLevel level) {
    CHECK(worst_difference<double, 8>(20'000, 0.1, Hostile::kNanInput, level) < kEnginesAgreeRel);
  });
}

TEST_CASE("batched plant: a robot whose state overflows mid-run freezes alone, its outputs those of RobotPlant") {
  // 1.8e300 V is a finite input: the wheel's state takes it and its pose turns by about 1e292 rad
  // in a step (past the lanes' sine reduction: libm's there; theta wrapped whole); 1.8e308 V held
  // then overflows the state.  The other seven robots stay RobotPlant's to 1e-12.
  at_every_level([](InstructionLevel level) {
    CHECK(worst_difference<double, 8>(10'000, 0.1, Hostile::kOverflow, level) < kEnginesAgreeRel);
    CHECK(worst_difference<float, 8>(10'000, 0.1, Hostile::kOverflow, level) < kFloatEnginesAgreeRel);
  });
}

TEST_CASE("batched plant: a robot turning on the spot (past the sinc's series) beside robots driving") {
  at_every_level([](InstructionLevel level) {
    CHECK(worst_difference<double, 8>(20'000, 0.1, Hostile::kSpin, level) < kEnginesAgreeRel);
    // float: robot 1 turns up to 0.12 rad a step (1,240 rad/s); an ulp of that (7e-9 rad), which
    // the two round apart (fused multiply-adds), 20,000 times over is 1e-4 rad of theta.
    CHECK(worst_difference<float, 8>(20'000, 0.1, Hostile::kSpin, level) < 1e-3);
  });
}

TEST_CASE("batched plant: configure refuses an invalid robot and a batch whose delays differ, naming the robot") {
  auto batch = std::make_unique<BatchedRobotPlant<double, 4>>();
  std::array<RobotPlantParameters, 4> p{};
  p[2].wheel.b0 = -1.0;
  auto e = batch->configure(p);
  REQUIRE(e);
  CHECK(std::string(e->parameter) == "wheel.b0");
  CHECK(batch->failed_robot() == 2);
  CHECK_FALSE(batch->configured());
  p[2] = {};
  p[3].servo.delay_s = 0.0064;  // 64 samples against 128
  e = batch->configure(p);
  REQUIRE(e);
  CHECK(std::string(e->parameter).find("servo.delay_s") == 0);
  CHECK(e->value == 64.0);
  CHECK(batch->failed_robot() == 3);
  p[3] = {};
  p[1].dt = 2e-4;
  e = batch->configure(p);
  REQUIRE(e);
  CHECK(std::string(e->parameter).find("dt") == 0);
  p[1] = {};
  CHECK_FALSE(batch->configure(p));
  CHECK(batch->configured());
  CHECK(batch->failed_robot() == -1);
}

TEST_CASE("batched plant: a robot reset to a non-finite pose is frozen alone, and a push moves one robot") {
  auto batch = std::make_unique<BatchedRobotPlant<double, 4>>();
  std::array<RobotPlantParameters, 4> p{};
  REQUIRE_FALSE(batch->configure(p));
  batch->reset(1, {NAN, 0.0, 0.0, 0.0}, {1.5, 1.5, 1.5, 1.5});
  BatchedRobotPlant<double, 4>::Inputs in;
  in.voltage_right.setConstant(5.0);
  in.voltage_left.setConstant(5.0);
  for (int k = 0; k < 1000; ++k) batch->step(in);
  CHECK(batch->faults(1) == mobarm::robot::kFaultNonFiniteState);
  CHECK(batch->faults(0) == 0);
  CHECK(batch->outputs().wheel_speed_right[1] == 0.0);
  CHECK(batch->outputs().wheel_speed_right[0] > 0.0);
  const double x3 = batch->outputs().x[3];
  batch->push(3, 1.0, 0.0);
  CHECK(batch->outputs().x[3] == Approx(x3 + 1.0));
  CHECK(batch->outputs().x[0] == Approx(x3));
}
