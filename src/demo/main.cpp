// The main job: step-response tables of the wheel and servo plants at the embedded defaults.
#include <cmath>
#include <cstdio>

#include "mobarm/robot/servo_plant.hpp"
#include "mobarm/robot/wheel_plant.hpp"

namespace {

constexpr double kDt = 1e-4;

int report(const mobarm::Error& e) {
  char message[256];
  mobarm::describe(e, message, sizeof message);
  std::fprintf(stderr, "mobarm_demo: %s\n", message);
  return 2;
}

}  // namespace

int main() {
  const mobarm::robot::WheelPlantParameters wheel_parameters;
  auto wheel = mobarm::robot::make_wheel_plant<double>(wheel_parameters, kDt);
  if (!wheel) return report(wheel.error());
  std::printf("Wheel plant 41.83/(s^2+8.699s+12.91), ZOH at dt = %g s, unit step [V] -> [rad/s]\n", kDt);
  std::printf("K_s = %.9f (rad/s)/V, w_n = %.9f rad/s, xi = %.9f\n", wheel_parameters.static_gain(),
              wheel_parameters.natural_frequency(), wheel_parameters.damping_ratio());
  std::printf("%10s %16s\n", "t [s]", "y [rad/s]");
  const double wheel_times[] = {0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 5.0};
  long k = 0;
  for (double t : wheel_times) {
    const long until = std::lround(t / kDt);
    for (; k < until; ++k) wheel->step(1.0);
    std::printf("%10.3f %16.12f\n", t, wheel->speed());
  }

  const mobarm::robot::ServoPlantParameters servo_parameters;
  auto servo = mobarm::robot::make_servo_plant<double>(servo_parameters, kDt);
  if (!servo) return report(servo.error());
  std::printf("\nServo plant %g e^{-%g s}/(1 + %g s): lag by ZOH, then a %zu-sample delay line\n",
              servo_parameters.gain, servo_parameters.delay_s, servo_parameters.time_constant_s,
              servo->delay().samples());
  std::printf("%10s %8s %16s\n", "t [ms]", "k", "y/K");
  const long servo_samples[] = {100, 128, 129, 200, 399, 407, 1000};
  double y = 0.0;
  k = 0;
  for (long at : servo_samples) {
    for (; k <= at; ++k) y = servo->step(1.0);
    std::printf("%10.1f %8ld %16.12f\n", static_cast<double>(at) * kDt * 1e3, at, y / servo_parameters.gain);
  }
  return 0;
}
