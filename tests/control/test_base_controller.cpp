// SPDX-License-Identifier: BSD-3-Clause
#include "mobarm/control/base_controller.hpp"

#include <catch2/catch.hpp>

#include <random>
#include <vector>

#include "mobarm/control/supervisor.hpp"
#include "support/tolerances.hpp"

using namespace mobarm::control;
using Catch::Matchers::Contains;
using mobarm::kinematics::Pose;
using mobarm::test::kDozensOfRoundings;
using mobarm::test::message_of;

namespace {
/// Drives an ideal unicycle with the controller until it arrives or time runs out.
Pose<double> drive(BaseController<double>& c, Pose<double> q, double t_max, double* arrived_at = nullptr) {
  const double dt = 1e-3;
  for (double t = 0; t < t_max; t += dt) {
    const auto twist = c.command(q);
    if (c.arrived()) {
      if (arrived_at) *arrived_at = t;
      return q;
    }
    q = mobarm::kinematics::propagate(q, twist, dt);
  }
  return q;
}
}  // namespace

TEST_CASE("move-to-point visits the waypoints in order and stops inside the final radius", "[control][base]") {
  const WaypointList w{{0, 0}, {2, 3}, {10, 3}, {12, 2}};
  auto c = BaseController<double>::create({}, w).value();
  std::size_t last_index = c.waypoint_index();
  double t = 0;
  auto q = Pose<double>::at(0, 0, 0);
  const double dt = 1e-3;
  double closest[4] = {1e9, 1e9, 1e9, 1e9};
  while (!c.arrived() && t < 200) {
    const auto twist = c.command(q);
    CHECK(c.waypoint_index() >= last_index);
    last_index = c.waypoint_index();
    CHECK(twist.v <= 0.2 + 1e-12);
    CHECK(std::abs(twist.omega) <= 1.0 + 1e-12);
    for (int i = 1; i < 4; ++i) closest[i] = std::min(closest[i], std::hypot(q.x - w[i].x, q.y - w[i].y));
    q = mobarm::kinematics::propagate(q, twist, dt);
    t += dt;
  }
  REQUIRE(c.arrived());
  CHECK(closest[1] < 0.05);
  CHECK(closest[2] < 0.05);
  CHECK(c.distance_to_final(q) < 0.01);
}

TEST_CASE("the polar pose controller reaches the goal with the goal heading", "[control][base][polar]") {
  BaseControllerParameters p;
  p.law = BaseControlLaw::kPolarPose;
  p.final_heading_rad = 1.0;
  p.v_max = 1.0;
  p.omega_max = 10.0;
  p.final_accept_radius_m = 1e-4;
  auto c = BaseController<double>::create(p, WaypointList{{0, 0}, {2, 1}}).value();
  const auto q = drive(c, Pose<double>::at(0, 0, 0), 60);
  REQUIRE(c.arrived());
  CHECK(std::abs(mobarm::kinematics::wrap_angle(q.theta - 1.0)) < 0.05);
}

TEST_CASE("base controller parameters and waypoints are validated", "[control][base][errors]") {
  CHECK_THAT(message_of(BaseController<double>::create({}, WaypointList{{0, 0}}).error()),
             Contains("waypoints has 1 points, needs at least 2"));
  CHECK_THAT(message_of(BaseController<double>::create({}, WaypointList{}).error()), Contains("has 0 points"));
  CHECK_THAT(message_of(BaseController<double>::create({}, WaypointList{{0, 0}, {std::nan(""), 1}}).error()),
             Contains("waypoints[].x = nan"));
  BaseControllerParameters p;
  p.v_max = 0;
  CHECK_THAT(message_of(BaseController<double>::create(p, WaypointList{{0, 0}, {1, 1}}).error()),
             Contains("base.v_max = 0"));
  p = {};
  p.law = BaseControlLaw::kPolarPose;
  p.polar_k_beta = 0.5;
  CHECK_THAT(message_of(BaseController<double>::create(p, WaypointList{{0, 0}, {1, 1}}).error()),
             Contains("base.polar_k_beta = 0.5"));
  p.polar_k_beta = -1.5;
  p.polar_k_alpha = 1.0;  // must exceed k_rho = 3
  CHECK_THAT(message_of(BaseController<double>::create(p, WaypointList{{0, 0}, {1, 1}}).error()),
             Contains("base.polar_k_rho"));
}

TEST_CASE("supervisor latches on arrival AND still wheels, then steps through the targets", "[control][supervisor]") {
  const double dt = 1e-4;
  auto s = Supervisor<double>::create({}, dt, 2).value();
  SupervisorInputs<double> in;
  // At t = 0 the wheels are still, but the base has not arrived: no switch (the paper's bug).
  CHECK(s.update(in) == Mode::kDriving);
  in.base_arrived = true;
  in.peak_wheel_speed = 0.5;
  CHECK(s.update(in) == Mode::kBraking);
  CHECK_FALSE(s.latched());
  in.peak_wheel_speed = 5e-4;
  CHECK(s.update(in) == Mode::kArm);
  CHECK(s.latched());
  in.peak_joint_error = 0.1;  // far from the target
  for (int k = 0; k < 5000; ++k) s.update(in);
  CHECK(s.target_index() == 0);
  in.peak_joint_error = 1e-3;  // within 0.5 deg
  for (int k = 0; k < 999; ++k) s.update(in);
  CHECK(s.target_index() == 0);
  s.update(in);  // the 1000th settled tick: 0.1 s held
  CHECK(s.target_index() == 1);
  for (int k = 0; k < 1000; ++k) s.update(in);
  CHECK(s.mode() == Mode::kDone);
  // Paper behaviour: a push at rest is ignored.
  in.distance_to_goal = 1.0;
  in.goal_radius = 0.01;
  CHECK(s.update(in) == Mode::kDone);
}

TEST_CASE("robust supervisor pauses the arm, recovers the base, then resumes", "[control][supervisor]") {
  SupervisorParameters p;
  p.robust = true;
  auto s = Supervisor<double>::create(p, 1e-4, 3).value();
  SupervisorInputs<double> in{true, 0.0, 0.0, 0.01, 0.0};
  s.update(in);  // braking
  s.update(in);  // arm
  for (int k = 0; k < 1000; ++k) s.update(in);
  REQUIRE(s.target_index() == 1);
  in.distance_to_goal = 1.0;
  in.base_arrived = false;
  CHECK(s.update(in) == Mode::kRecovering);
  CHECK(s.base_should_drive());
  in.peak_joint_error = 0.0;
  for (int k = 0; k < 3000; ++k) s.update(in);
  CHECK(s.target_index() == 1);  // paused
  in.distance_to_goal = 0.005;
  in.base_arrived = true;
  CHECK(s.update(in) == Mode::kBraking);
  CHECK(s.update(in) == Mode::kArm);
  CHECK(s.target_index() == 1);  // resumes where it stopped
}

TEST_CASE("supervisor parameters are validated", "[control][supervisor][errors]") {
  SupervisorParameters p;
  p.wheel_still_rad_s = -1;
  CHECK_THAT(message_of(Supervisor<double>::create(p, 1e-4, 1).error()), Contains("supervisor.wheel_still_rad_s = -1"));
}

TEST_CASE("the base law on lanes gives twist_toward's twist to a few ulp, each robot its own law, gains and goal",
          "[control][base][lanes]") {
  constexpr int kN = 8;
  using L = mobarm::lanes::Lanes<double, kN>;
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> u(-1.0, 1.0), gain(0.5, 4.0);
  double worst = 0;
  for (int rep = 0; rep < 20'000; ++rep) {
    mobarm::lanes::Columns<BaseLaw, double, kN> lanes;
    std::vector<BaseController<double>> scalar;
    L::Vector dx, dy, theta, heading;
    for (int i = 0; i < kN; ++i) {
      BaseControllerParameters p;
      p.law = (rep + i) % 2 ? BaseControlLaw::kPolarPose : BaseControlLaw::kMoveToPoint;
      p.k_rho = gain(rng), p.k_alpha = gain(rng), p.polar_k_rho = gain(rng),
      p.polar_k_alpha = p.polar_k_rho + gain(rng);
      p.polar_k_beta = -gain(rng), p.v_max = 0.1 * gain(rng), p.omega_max = 0.5 * gain(rng);
      // A goal heading given in several turns: beyond the lanes' one-turn wrap.
      if (i == 5 && rep % 4 == 0) p.final_heading_rad = rep % 8 == 0 ? 7.0 : 500.0 * u(rng);
      // Goals near and far, one straight behind (alpha at +-pi), the robot on its goal (rho = 0).
      const double scale = rep % 3 == 0 ? 1e-3 : rep % 3 == 1 ? 1.0 : 50.0;
      WaypointList w{{0, 0}, {scale * u(rng), scale * u(rng)}};
      if (i == 6) w = {{0, 0}, {-1.0, 0.0}};
      if (i == 7 && rep % 5 == 0) w = {{0, 0}, {0.0, 0.0}};
      scalar.push_back(BaseController<double>::create(p, w).value());
      lanes.set(i, scalar.back().law());
      const Pose<double> q = Pose<double>::at(0.0, 0.0, i == 6 ? 0.0 : 4.0 * u(rng));
      dx[i] = w[1].x - q.x, dy[i] = w[1].y - q.y, theta[i] = q.theta, heading[i] = scalar.back().goal_heading(1);
    }
    const auto twist = base_twist<L::Vector>(lanes.load<L::Vector>(0), dx, dy, theta, heading);
    const L::Vector v = twist.v, omega = twist.omega;
    for (int i = 0; i < kN; ++i) {
      const auto want = scalar[i].twist_toward(Pose<double>::at(0.0, 0.0, theta[i]));
      INFO("robot " << i << " rep " << rep);
      // A goal heading of many turns carries its own rounding (an ulp of 400 rad is 6e-14): the
      // lanes' bearing, a few ulp from libm's, moves beta by that much; the wrap itself is exact.
      const double scale = std::max(1.0, std::abs(heading[i]));
      worst = std::max({worst, std::abs(v[i] - want.v), std::abs(omega[i] - want.omega) / scale});
      REQUIRE(std::abs(v[i] - want.v) <= kDozensOfRoundings);
      REQUIRE(std::abs(omega[i] - want.omega) <= kDozensOfRoundings * scale);
    }
  }
  INFO("worst " << worst);
  CHECK(worst <= kDozensOfRoundings);
}
