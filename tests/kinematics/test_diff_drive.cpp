// SPDX-License-Identifier: BSD-3-Clause
#include "mobarm/kinematics/diff_drive.hpp"

#include <array>
#include <catch2/catch.hpp>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "mobarm/kinematics/angles.hpp"
#include "support/tolerances.hpp"

using namespace mobarm::kinematics;
using Catch::Matchers::Contains;
using mobarm::test::kClosedFormRel;
using mobarm::test::kDozensOfRoundings;
using mobarm::test::kFewRoundings;
using mobarm::test::kLongSumRel;
using mobarm::test::message_of;

TEST_CASE("wrap_angle maps into (-pi, pi) plus pi itself, and sinc is finite and accurate near 0",
          "[kinematics][angles]") {
  constexpr double kPi = std::numbers::pi;
  CHECK(wrap_angle(kPi) == kPi);
  CHECK(wrap_angle(-kPi) == kPi);
  CHECK(wrap_angle(3 * kPi) == Approx(kPi));
  CHECK(wrap_angle(-3 * kPi) == Approx(kPi));
  CHECK(wrap_angle(0.5) == 0.5);
  CHECK(wrap_angle(2 * kPi + 0.5) == Approx(0.5).epsilon(kFewRoundings));
  for (double a = -50.0; a < 50.0; a += 0.137) {
    const double w = wrap_angle(a);
    CHECK(w > -kPi);
    CHECK(w <= kPi);
    CHECK(std::abs(std::remainder(w - a, 2 * kPi)) < 1e-13);
  }
  CHECK(sinc(0.0) == 1.0);
  for (double x : {1e-12, 1e-6, 9.99e-4, 1.001e-3, 0.1, 1.0})
    CHECK(sinc(x) == Approx(std::sin(x) / x).epsilon(kFewRoundings));
  CHECK(sinc(1e-20f) == 1.0f);
}

TEST_CASE("eq. 4 -> eq. 5 round trip is the identity", "[kinematics][diff_drive]") {
  const DiffDrive<double> drive;
  std::mt19937 rng(4u);
  std::uniform_real_distribution<double> uniform(-30.0, 30.0);
  for (int i = 0; i < 1000; ++i) {
    const WheelSpeeds<double> w{uniform(rng), uniform(rng)};
    const auto back = drive.wheel_speeds(drive.twist(w));
    CHECK(std::abs(back.right - w.right) <= kFewRoundings * std::max(1.0, std::abs(w.right)) * 4);
    CHECK(std::abs(back.left - w.left) <= kFewRoundings * std::max(1.0, std::abs(w.left)) * 4);
  }
  // Wheels of different radii: the round trip still holds and a straight line needs unequal speeds.
  const DiffDrive<double> uneven({0.24, 0.0095, 0.0100});
  const auto straight = uneven.wheel_speeds({0.2, 0.0});
  CHECK(straight.right * 0.0095 == Approx(straight.left * 0.0100));
  CHECK(uneven.twist(straight).omega == Approx(0.0).margin(kFewRoundings));
}

TEST_CASE("eq. 4 uses the half-track: the paper's wheel speeds give w = 0.3958 rad/s, not 0.1979",
          "[kinematics][diff_drive]") {
  const DiffDrive<double> drive;
  // phi_R - phi_L = 2 L w / R: pick w = 0.3958 and check the forward map recovers it.
  const auto wheels = drive.wheel_speeds({0.1, 0.3958});
  CHECK(drive.twist(wheels).omega == Approx(0.3958));
  CHECK((wheels.right - wheels.left) * 0.0095 / (2 * 0.24) == Approx(0.3958));
}

TEST_CASE("the exact arc agrees with a 1e-7 s RK4 integration over a 1 s arc", "[kinematics][diff_drive]") {
  const BodyTwist<double> twist{0.3, 0.9};
  const auto start = Pose<double>::at(1.0, -2.0, 2.5);
  const auto exact = propagate(start, twist, 1.0);
  // The reference runs in long double: 1e7 additions in double would round off ~1e-9 by themselves.
  using Long = long double;
  using Vector3L = Eigen::Matrix<Long, 3, 1>;
  Vector3L q(start.x, start.y, start.heading);
  const BodyTwist<Long> twist_l{twist.v, twist.omega};
  const Long h = 1e-7L;
  const auto rhs = [&](const Vector3L& s) { return pose_derivative(Pose<Long>::at(s.x(), s.y(), s.z()), twist_l); };
  for (int i = 0; i < 10'000'000; ++i) {
    const Vector3L k1 = rhs(q), k2 = rhs(q + h / 2 * k1), k3 = rhs(q + h / 2 * k2), k4 = rhs(q + h * k3);
    q += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  CHECK(std::hypot(exact.x - static_cast<double>(q.x()), exact.y - static_cast<double>(q.y())) < 1e-9);
  CHECK(std::abs(exact.heading - static_cast<double>(q.z())) < 1e-11);
}

TEST_CASE("straight line, pure rotation and w = 1e-12 are exact and finite", "[kinematics][diff_drive]") {
  const auto start = Pose<double>::at(0.5, 0.25, 0.0);
  const auto line = propagate(start, BodyTwist<double>{0.2, 0.0}, 2.0);
  CHECK(line.x == 0.5 + 0.4);
  CHECK(line.y == 0.25);
  CHECK(line.theta == 0.0);
  const auto spin = propagate(start, BodyTwist<double>{0.0, 1.5}, 1.0);
  CHECK(spin.x == 0.5);
  CHECK(spin.y == 0.25);
  CHECK(spin.theta == 1.5);
  const auto tiny = propagate(start, BodyTwist<double>{0.2, 1e-12}, 1e-4);
  CHECK(std::isfinite(tiny.x));
  CHECK(tiny.x == Approx(0.5 + 0.2e-4).epsilon(kFewRoundings));
  CHECK(std::abs(tiny.y - 0.25 - 0.2e-4 * 0.5e-16) < 1e-20);
  const auto tiny_f = propagate(Pose<float>{}, BodyTwist<float>{0.2f, 1e-12f}, 1e-4f);
  CHECK(std::isfinite(tiny_f.x));
}

TEST_CASE("wrapped theta stays within pi of zero while heading is continuous", "[kinematics][diff_drive]") {
  auto pose = Pose<double>::at(0.0, 0.0, 3.0);
  for (int k = 0; k < 100'000; ++k) pose = propagate(pose, BodyTwist<double>{0.1, 1.0}, 1e-4);
  // 1e5 rounded additions of 1e-4: ~1e-11 relative.
  CHECK(pose.heading == Approx(13.0).epsilon(kLongSumRel));
  CHECK(pose.theta == Approx(wrap_angle(13.0)).epsilon(kLongSumRel));
  CHECK(pose.theta > -std::numbers::pi);
  CHECK(pose.theta <= std::numbers::pi);
}

TEST_CASE("the integrated theta stays in (-pi, pi] when one step turns by more than a turn",
          "[kinematics][diff_drive]") {
  // |omega| h beyond 2 pi (a spin past 6e4 rad/s at 0.1 ms, or a hostile twist of 1e290 rad/s):
  // one subtraction of 2 pi is not enough, the rest is wrapped at once.
  for (const double omega : {7e4, -7e4, 1e6, -3e8, 1e290, -1e300}) {
    INFO("omega = " << omega);
    PoseIntegrator<double> integrator(Pose<double>::at(0.0, 0.0, 3.0));
    double heading = 3.0;
    for (int k = 0; k < 5; ++k) {
      const auto d = arc_increment(integrator.pose().theta, BodyTwist<double>{0.1, omega}, 1e-4);
      integrator.apply(d);
      heading += d.z();
      const auto& q = integrator.pose();
      CHECK(q.theta > -std::numbers::pi);
      CHECK(q.theta <= std::numbers::pi);
      CHECK(q.heading == Approx(heading).epsilon(kClosedFormRel));
      // The wrapped value is the continuous heading's, to its rounding (an ulp of 1e290 is far
      // more than a turn: there only the range is asked of it).
      if (std::abs(heading) < 1e6) CHECK(std::abs(std::remainder(q.theta - heading, 2 * std::numbers::pi)) < 1e-9);
    }
  }
  PoseIntegrator<float> f(Pose<float>::at(0.0f, 0.0f, -3.0f));
  f.apply(arc_increment(f.pose().theta, BodyTwist<float>{0.1f, -3e5f}, 1e-4f));
  CHECK(f.pose().theta > -std::numbers::pi_v<float>);
  CHECK(f.pose().theta <= std::numbers::pi_v<float>);
}

TEST_CASE("chassis <-> world transforms invert each other and rotate velocities", "[kinematics][diff_drive]") {
  const auto pose = Pose<double>::at(2.0, 3.0, 0.7);
  const Eigen::Vector2d p(0.3, -0.1);
  const Eigen::Vector2d w = chassis_to_world(pose, p);
  CHECK((world_to_chassis(pose, w) - p).norm() < kFewRoundings);
  const Eigen::Vector3d v = twist_to_world(0.7, BodyTwist<double>{0.5, 0.2});
  CHECK(v.x() == Approx(0.5 * std::cos(0.7)));
  CHECK(v.y() == Approx(0.5 * std::sin(0.7)));
  CHECK(v.z() == 0.2);
}

TEST_CASE("wheel-speed limiting keeps the curvature", "[kinematics][diff_drive]") {
  const DiffDrive<double> drive;
  const BodyTwist<double> wanted{0.4, 0.8};
  const auto raw = drive.wheel_speeds(wanted);
  const auto limited = limit_wheel_speeds(raw, 24.5);
  CHECK(std::max(std::abs(limited.speeds.right), std::abs(limited.speeds.left)) == Approx(24.5));
  CHECK(limited.factor < 1.0);
  const auto got = drive.twist(limited.speeds);
  CHECK(got.omega / got.v == Approx(wanted.omega / wanted.v).epsilon(kDozensOfRoundings));
  const auto untouched = limit_wheel_speeds(WheelSpeeds<double>{1.0, -2.0}, 24.5);
  CHECK(untouched.factor == 1.0);
  CHECK(untouched.speeds.left == -2.0);
}

TEST_CASE("diff-drive parameters are validated", "[kinematics][diff_drive][errors]") {
  CHECK_THAT(message_of(DiffDrive<double>::create({0.0, 0.0095, 0.0095}).error()), Contains("half_track_m = 0"));
  CHECK_THAT(message_of(DiffDrive<float>::create({0.24, -1.0, 0.0095}).error()), Contains("wheel_radius_right_m = -1"));
  CHECK_THAT(message_of(DiffDrive<double>::create({0.24, 0.0095, std::nan("")}).error()),
             Contains("wheel_radius_left_m = nan"));
  CHECK_THROWS_AS(DiffDrive<double>({-0.24, 0.0095, 0.0095}), mobarm::ParameterError);
}

TEST_CASE("compensated sums keep the exact rounding error: Neumaier's sum bit for bit, and a float pose to its ulps",
          "[kinematics][diff_drive]") {
  // Neumaier's form, written out as the reference: TwoSum must shed exactly the same error, also
  // where the increment outweighs the running sum (the branch Neumaier's form takes the other way).
  const auto neumaier = [](double& sum, double& compensation, double v) {
    const double t = sum + v;
    compensation += std::abs(sum) >= std::abs(v) ? (sum - t) + v : (v - t) + sum;
    sum = t;
  };
  std::mt19937_64 rng(19u);
  std::uniform_real_distribution<double> mantissa(-1.0, 1.0);
  std::uniform_int_distribution<int> exponent(-60, 60);
  CompensatedSums<double, 4> sums;
  std::array<double, 4> sum{}, compensation{};
  for (int k = 0; k < 100000; ++k) {
    std::array<double, 4> v;
    for (auto& x : v) x = std::ldexp(mantissa(rng), exponent(rng));
    sums.add(v);
    for (std::size_t i = 0; i < 4; ++i) neumaier(sum[i], compensation[i], v[i]);
    if (k % 7 == 0) {  // one sum alone, the others untouched
      const double w = std::ldexp(mantissa(rng), exponent(rng));
      sums.add(1, w);
      neumaier(sum[1], compensation[1], w);
    }
  }
  for (std::size_t i = 0; i < 4; ++i) {
    CHECK(sums.value(i) == sum[i] + compensation[i]);
    CHECK(sums.values()[i] == sums.value(i));
  }
  // A float build's pose: 0.1 ms steps of 4e-5 m from 10 m, a million of them (40 m in 100 s).
  // Plain float accumulation loses 2 % of each step there (0.8 m in all).  The compensated
  // sum keeps millimetres: what remains is the float rounding of the compensation itself, which
  // grows with the steps (1.8 mm here; n ulp(c) / 2 = 3 cm bounds it).
  CompensatedSums<float, 2> position(std::array<float, 2>{10.0f, -10.0f});
  float plain = 10.0f;
  for (int k = 0; k < 1000000; ++k) {
    position.add({4e-5f, -4e-5f});
    plain += 4e-5f;
  }
  const double exact = 10.0 + 1e6 * double(4e-5f);
  CHECK(std::abs(position.value(0) - exact) < 5e-3);
  CHECK(position.value(1) == -position.value(0));
  CHECK(std::abs(plain - exact) > 0.1);  // what the compensation is there for
}

TEST_CASE("the wheel speeds and their limit in lanes equal wheel_speeds and limit_wheel_speeds",
          "[kinematics][diff_drive][lanes]") {
  using L = mobarm::lanes::Lanes<double, 4>;
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-1.0, 1.0), size(0.5, 1.5);
  for (int rep = 0; rep < 50'000; ++rep) {
    L::Vector v, omega, half_track, right_radius, left_radius, limit, right, left;
    std::vector<mobarm::kinematics::DiffDrive<double>> drives;
    for (int i = 0; i < 4; ++i) {
      mobarm::kinematics::DiffDriveParameters p;
      p.half_track_m *= size(rng), p.wheel_radius_right_m *= size(rng), p.wheel_radius_left_m *= size(rng);
      drives.push_back(mobarm::kinematics::DiffDrive<double>::create(p).value());
      v[i] = 0.5 * u(rng), omega[i] = 3.0 * u(rng), limit[i] = 20.0 * size(rng);
      if (rep % 7 == 0) v[i] = std::nan("");
      half_track[i] = p.half_track_m, right_radius[i] = p.wheel_radius_right_m, left_radius[i] = p.wheel_radius_left_m;
    }
    auto speeds = mobarm::kinematics::wheel_speeds<L::Vector>({v, omega}, right_radius, left_radius, half_track);
    mobarm::kinematics::limit_wheel_speeds_in_place(speeds, limit);
    right = speeds.right, left = speeds.left;
    for (int i = 0; i < 4; ++i) {
      const auto want =
          mobarm::kinematics::limit_wheel_speeds(drives[i].wheel_speeds({v[i], omega[i]}), limit[i]).speeds;
      if (std::isnan(want.right)) {
        REQUIRE(std::isnan(right[i]));
        continue;
      }
      // Equal but for a fused multiply-add where the build contracts one.
      REQUIRE(std::abs(right[i] - want.right) <= kFewRoundings * std::abs(want.right) + 1e-300);
      REQUIRE(std::abs(left[i] - want.left) <= kFewRoundings * std::abs(want.left) + 1e-300);
    }
  }
}
