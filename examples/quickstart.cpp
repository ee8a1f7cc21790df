// SPDX-License-Identifier: BSD-3-Clause
#include <cstdio>
#include <mobarm/robot/wheel_plant.hpp>

int main() {
  // The wheel plant 41.83 / (s^2 + 8.699 s + 12.91), zero-order hold at dt = 0.1 ms.
  auto wheel = mobarm::robot::WheelPlant<double>::create({}, 1e-4);
  if (!wheel) return 1;
  for (int k = 0; k < 10000; ++k) wheel->step(1.0);  // 1 V held for 1 s
  std::printf("wheel speed after 1 s at 1 V: %.9f rad/s\n", wheel->speed());
  return 0;
}
