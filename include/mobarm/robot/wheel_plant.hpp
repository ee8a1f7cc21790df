#pragma once
// The identified wheel plant, eq. 6 (MODEL.md section 4): motor voltage u [V] -> wheel angular
// speed y [rad/s],
//
//     G(s) = b0 / (s^2 + a1 s + a0) = 41.83 / (s^2 + 8.699 s + 12.91)
//
// K_s = b0/a0 = 3.2401 (rad/s)/V, w_n = sqrt(a0) = 3.5930 rad/s, xi = a1/(2 w_n) = 1.2105 > 1:
// overdamped, two real poles -1.8983 and -6.8007 1/s.  The state-space form is controllable
// canonical, x = [y, y'] / b0 (see lti::tf2ss).
// Errors: "wheel.b0", "wheel.a1", "wheel.a0" not finite or <= 0 (a1, a0 > 0 is Hurwitz for a
// second-order polynomial, so every accepted plant is stable).

#include <cmath>

#include "mobarm/core/error.hpp"
#include "mobarm/lti/discrete_plant.hpp"
#include "mobarm/lti/state_space.hpp"

namespace mobarm::robot {

struct WheelPlantParameters {
  double b0 = 41.83;   ///< numerator [rad/s / (V s^2)]
  double a1 = 8.699;   ///< denominator s^1 coefficient [1/s]
  double a0 = 12.91;   ///< denominator s^0 coefficient [1/s^2]

  [[nodiscard]] std::optional<Error> validate() const noexcept {
    Checks checks;
    checks.positive("wheel.b0", b0).positive("wheel.a1", a1).positive("wheel.a0", a0);
    return checks.result();
  }
  [[nodiscard]] double static_gain() const noexcept { return b0 / a0; }          ///< [(rad/s)/V]
  [[nodiscard]] double natural_frequency() const noexcept { return std::sqrt(a0); }  ///< [rad/s]
  [[nodiscard]] double damping_ratio() const noexcept { return a1 / (2.0 * std::sqrt(a0)); }
  /// Time constants of the two real poles [s], slow first.  Precondition: damping_ratio() >= 1.
  [[nodiscard]] double slow_time_constant() const noexcept {
    return 2.0 / (a1 - std::sqrt(a1 * a1 - 4.0 * a0));
  }
  [[nodiscard]] double fast_time_constant() const noexcept {
    return 2.0 / (a1 + std::sqrt(a1 * a1 - 4.0 * a0));
  }
};

[[nodiscard]] inline Expected<lti::StateSpace<2, 1, 1>> wheel_plant_model(
    const WheelPlantParameters& p) noexcept {
  if (auto e = p.validate()) return *e;
  const std::array<double, 1> num{p.b0};
  const std::array<double, 3> den{1.0, p.a1, p.a0};
  return lti::tf2ss<2>(num, den);
}

template <typename Scalar>
using WheelPlant = lti::DiscretePlant<Scalar, 2, 1, 1>;

/// ZOH-discretized wheel plant at `dt` [s].
template <typename Scalar>
[[nodiscard]] Expected<WheelPlant<Scalar>> make_wheel_plant(const WheelPlantParameters& p,
                                                            double dt) noexcept {
  auto model = wheel_plant_model(p);
  if (!model) return model.error();
  return WheelPlant<Scalar>::create(model.value(), dt);
}

}  // namespace mobarm::robot
