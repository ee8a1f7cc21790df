// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The identified wheel plant, eq. 6 (docs/model.md section 4): motor voltage u [V] -> wheel angular
// speed y [rad/s],
//
//     G(s) = b0 / (s^2 + a1 s + a0) = 41.83 / (s^2 + 8.699 s + 12.91)
//
// K_s = b0/a0 = 3.2401 (rad/s)/V, w_n = sqrt(a0) = 3.5930 rad/s, xi = a1/(2 w_n) = 1.2105 > 1:
// overdamped, two real poles -1.8983 and -6.8007 1/s.  The state-space form is controllable
// canonical, x = [y, y'] / b0 (see lti::tf2ss).
// An optional input dead time (`wheel.delay_s`, 0 in the paper: an identified motor may have one)
// is a DelayLine in front of the plant, exact for whole ticks like the servo's.
// Errors: "wheel.b0", "wheel.a1", "wheel.a0" not finite or <= 0 (a1, a0 > 0 is Hurwitz for a
// second-order polynomial, so every accepted plant is stable); "wheel.delay_s" < 0, not a whole
// number of ticks, or beyond kWheelDelayCapacity.

#include <array>
#include <cmath>
#include <cstddef>
#include <string_view>

#include "mobarm/core/error.hpp"
#include "mobarm/core/fields.hpp"
#include "mobarm/core/lanes.hpp"
#include "mobarm/lti/delay_line.hpp"
#include "mobarm/lti/discrete_plant.hpp"
#include "mobarm/lti/state_space.hpp"

namespace mobarm::robot {

/// Room for wheel dead times up to 51.2 ms at 0.1 ms; 2 KiB per wheel in float.
inline constexpr std::size_t kWheelDelayCapacity = 512;

/// The identified wheel plant b0/(s^2 + a1 s + a0) from voltage [V] to wheel speed [rad/s], with an optional
/// dead time (the scenario's `wheel` table).
struct WheelPlantParameters {
  double b0 = 41.83;     ///< numerator [rad/s / (V s^2)]
  double a1 = 8.699;     ///< denominator s^1 coefficient [1/s]
  double a0 = 12.91;     ///< denominator s^0 coefficient [1/s^2]
  double delay_s = 0.0;  ///< input dead time [s], a whole number of ticks

  /// The scenario table these fields are read from.
  static constexpr std::string_view kTable = "wheel";
  /// Each field's key, unit, range and source (core/fields.hpp).
  template <class Visit>
  static constexpr void fields(Visit visit) noexcept {
    using namespace mobarm::fields;
    visit(positive(
        "b0", "rad/(V s^3)", "wheel plant numerator", "eq. 6", [](auto& p) -> auto& { return p.b0; }));
    visit(positive(
        "a1", "1/s", "wheel plant s^1 coefficient", "eq. 6", [](auto& p) -> auto& { return p.a1; }));
    visit(positive(
        "a0", "1/s^2", "wheel plant s^0 coefficient", "eq. 6", [](auto& p) -> auto& { return p.a0; }));
    visit(non_negative(
        "delay_s", "s", "wheel input dead time (whole ticks; an identified motor's)", "model s14 (paper: 0)",
        [](auto& p) -> auto& { return p.delay_s; }));
  }
  /// The first invalid field, named by its key (`wheel.b0`), or nothing.
  [[nodiscard]] std::optional<Error> validate() const noexcept { return check_declared(*this); }
  [[nodiscard]] double static_gain() const noexcept { return b0 / a0; }              ///< [(rad/s)/V]
  [[nodiscard]] double natural_frequency() const noexcept { return std::sqrt(a0); }  ///< [rad/s]
  /// zeta = a1 / (2 sqrt(a0)).
  [[nodiscard]] double damping_ratio() const noexcept { return a1 / (2.0 * std::sqrt(a0)); }
  /// Time constants of the two real poles [s], slow first.  Precondition: damping_ratio() >= 1.
  [[nodiscard]] double slow_time_constant() const noexcept { return 2.0 / (a1 - std::sqrt(a1 * a1 - 4.0 * a0)); }
  /// The fast pole's time constant [s].
  [[nodiscard]] double fast_time_constant() const noexcept { return 2.0 / (a1 + std::sqrt(a1 * a1 - 4.0 * a0)); }
};

/// The continuous wheel plant b0/(s^2 + a1 s + a0) as a state space; the first invalid field otherwise.
[[nodiscard]] inline Expected<lti::StateSpace<2, 1, 1>> wheel_plant_model(const WheelPlantParameters& p) noexcept {
  if (auto e = p.validate()) return *e;
  const std::array<double, 1> num{p.b0};
  const std::array<double, 3> den{1.0, p.a1, p.a0};
  return lti::tf2ss<2>(num, den);
}

/// The discrete wheel's coefficients (see WheelPlant) as one wheel's Scalar or a vector of
/// wheels' lanes (core/lanes.hpp): what wheel_step() reads.
template <typename V>
struct WheelLaw {
  V a00{};  ///< (Ad - I)(0, 0)
  V a01{};  ///< (Ad - I)(0, 1)
  V a10{};  ///< (Ad - I)(1, 0)
  V a11{};  ///< (Ad - I)(1, 1)
  V b0{};   ///< Bd(0)
  V b1{};   ///< Bd(1)
  V c0{};   ///< Cd(0) [rad/s per state unit]
  V c1{};   ///< Cd(1)
  V g0{};   ///< the angle increment's row dphi = g x + h u: g(0) [rad per state unit]
  V g1{};   ///< g(1)
  V h{};    ///< h [rad/V]

  /// Every member, in order (lanes::Columns stores a batch's laws by them).
  static constexpr auto members() noexcept {
    return std::array{&WheelLaw::a00, &WheelLaw::a01, &WheelLaw::a10, &WheelLaw::a11, &WheelLaw::b0, &WheelLaw::b1,
                      &WheelLaw::c0,  &WheelLaw::c1,  &WheelLaw::g0,  &WheelLaw::g1,  &WheelLaw::h};
  }
};

/// One step of the discrete wheel with the voltage `u` it sees (after its dead time): returns the
/// exact angle increment over the step and advances the state (x0, x1), flushed below kFlushBelow.
/// The increment form x += (Ad - I) x + Bd u keeps a small step's change exact.  The coefficients
/// C are the values' own type (each lane its wheel's) or their scalar (every lane's,
/// lanes::Coefficient).
template <typename C, typename V>
[[gnu::always_inline]] inline V wheel_step(const WheelLaw<C>& w, V& x0, V& x1, const V& u) noexcept {
  const V increment = (w.g0 * x0 + w.g1 * x1) + w.h * u;
  const V next0 = lanes::flush_tiny<V>(x0 + ((w.a00 * x0 + w.a01 * x1) + w.b0 * u));
  x1 = lanes::flush_tiny<V>(x1 + ((w.a10 * x0 + w.a11 * x1) + w.b1 * u));
  x0 = next0;
  return increment;
}

/// The wheel speed Cd x [rad/s] of the state (x0, x1).
template <typename C, typename V>
[[nodiscard, gnu::always_inline]] inline V wheel_speed(const WheelLaw<C>& w, const V& x0, const V& x1) noexcept {
  return w.c0 * x0 + w.c1 * x1;
}

/// The discrete wheel: ZOH of G(s) plus the exact wheel-angle increment over each step.
///
///     speed[k] = C x[k],   x[k+1] = Ad x[k] + Bd u[k],   dphi[k] = g x[k] + h u[k] = int_k^{k+1} speed dt
///
/// (g, h) is the last row of the ZOH of G augmented with the integrator phi' = speed (the matching
/// row of the Tustin discretization when that is chosen), so the increment is exact for the held
/// voltage: the odometry (eq. 4 with the mean speeds dphi / dt) then
/// integrates the heading exactly, w being linear in the wheel speeds.
template <typename ScalarT>
class WheelPlant {
 public:
  /// Arithmetic type.
  using Scalar = ScalarT;
  /// The discrete plant (ZOH or Tustin).
  using Plant = lti::DiscretePlant<Scalar, 2, 1, 1>;
  /// Its state.
  using State = typename Plant::State;
  /// The input dead time's delay line.
  using Delay = lti::DelayLine<Scalar, kWheelDelayCapacity>;

  /// What one step() returns.
  struct Step {
    Scalar speed;            ///< speed[k] [rad/s] (the measurement at the start of the step)
    Scalar angle_increment;  ///< dphi[k] [rad] over the step
  };

  /// `method` is ZOH (exact for the held voltage, the default) or Tustin (for comparison).
  [[nodiscard]] static Expected<WheelPlant> create(
      const WheelPlantParameters& p, double dt,
      lti::Discretization method = lti::Discretization::kZeroOrderHold) noexcept {
    auto m = model(p, dt, method);
    if (!m) return m.error();
    return WheelPlant(m.value());
  }

  /// The wheel without its state: the discrete plant, the angle's row and the dead time in ticks
  /// (small: the delay line it sizes is built in place by WheelPlant(model)).
  struct Model {
    Plant plant;                            ///< the discrete plant
    Eigen::Matrix<Scalar, 1, 2> angle_row;  ///< g of dphi[k] = g x[k] + h u[k]
    Scalar angle_input;                     ///< h [rad/V]
    std::size_t delay_samples;              ///< the dead time [ticks], within the delay line's capacity
  };
  /// Validates `p`, discretises the plant at `dt` [s] with `method`; the first error otherwise.
  [[nodiscard]] static Expected<Model> model(
      const WheelPlantParameters& p, double dt,
      lti::Discretization method = lti::Discretization::kZeroOrderHold) noexcept {
    auto model = wheel_plant_model(p);
    if (!model) return blamed(model.error(), p, dt);
    auto discrete = lti::c2d(model.value(), dt, method);
    if (!discrete) return blamed(discrete.error(), p, dt);
    lti::StateSpace<3, 1, 1> with_angle;
    with_angle.a.template topLeftCorner<2, 2>() = model->a;
    with_angle.a.template block<1, 2>(2, 0) = model->c;
    with_angle.b.template topRows<2>() = model->b;
    with_angle.b(2, 0) = model->d(0, 0);
    with_angle.c(0, 2) = 1.0;
    auto augmented = lti::c2d(with_angle, dt, method);
    if (!augmented) return blamed(augmented.error(), p, dt);
    auto samples = lti::delay_samples(p.delay_s, dt);
    if (!samples) {
      Error e = samples.error();
      e.parameter = "wheel.delay_s";
      return e;
    }
    if (!Delay::fits(samples.value()))
      return Error{ErrorCode::kExceedsCapacity, "wheel.delay_s", static_cast<double>(samples.value()),
                   static_cast<double>(Delay::kCapacity)};
    return Model{Plant(discrete.value()), augmented->a.template block<1, 2>(2, 0).template cast<Scalar>(),
                 static_cast<Scalar>(augmented->b(2, 0)), samples.value()};
  }
  /// An error of the derived model or its discretisation, named by the coefficient that drives
  /// it: the largest of |a1| dt, |a0| dt^2 and |b0| dt^2 (the entries of A dt and of the angle's
  /// augmented matrix), a validation error of the coefficients as it is.
  [[nodiscard]] static Error blamed(const Error& e, const WheelPlantParameters& p, double dt) noexcept {
    const std::string_view name = e.parameter;
    if (name.starts_with("wheel.")) return e;
    const double a1 = std::abs(p.a1) * dt, a0 = std::abs(p.a0) * dt * dt, b0 = std::abs(p.b0) * dt * dt;
    if (a1 >= a0 && a1 >= b0) return blamed_on(e, "wheel.a1", p.a1);
    return a0 >= b0 ? blamed_on(e, "wheel.a0", p.a0) : blamed_on(e, "wheel.b0", p.b0);
  }

#if MOBARM_HAS_EXCEPTIONS
  /// Host builds: as create(), throwing ParameterError instead of returning the error.
  explicit WheelPlant(const WheelPlantParameters& p = {}, double dt = 1e-4)
      : WheelPlant(value_or_throw(create(p, dt))) {}
#endif

  /// Applies `voltage` [V] for one step (the plant sees it after the dead time).
  Step step(Scalar voltage) noexcept {
    const Scalar u = delay_.step(voltage);
    State x = plant_.state();
    const Scalar speed = wheel_speed(law_, x(0), x(1)) + plant_.d()(0, 0) * u;
    const Scalar increment = wheel_step(law_, x(0), x(1), u);
    plant_.set_state(x);
    return {speed, increment};
  }
  /// speed[k] [rad/s] without advancing.
  [[nodiscard]] Scalar speed() const noexcept { return (plant_.c() * plant_.state())(0); }

  /// The discrete plant.
  [[nodiscard]] const Plant& plant() const noexcept { return plant_; }
  /// Its state.
  [[nodiscard]] const State& state() const noexcept { return plant_.state(); }
  /// Sets its state.
  void set_state(const State& x) noexcept { plant_.set_state(x); }
  /// At rest: the state and the voltages in the dead time zero.
  void reset() noexcept {
    plant_.reset();
    delay_.reset();
  }
  /// The input dead time's delay line.
  [[nodiscard]] const Delay& delay() const noexcept { return delay_; }
  /// The angle increment's row: dphi[k] = g x[k] + h u[k] (g [rad per state unit]).
  [[nodiscard]] const Eigen::Matrix<Scalar, 1, 2>& increment_state() const noexcept { return increment_state_; }
  /// The angle increment's input coefficient h [rad/V].
  [[nodiscard]] Scalar increment_input() const noexcept { return increment_input_; }
  /// The step's coefficients (the discrete plant's and the increment row).
  [[nodiscard]] const WheelLaw<Scalar>& law() const noexcept { return law_; }

  /// The wheel of `m` at rest, built in place.
  explicit WheelPlant(const Model& m) noexcept
      : plant_(m.plant),
        increment_state_(m.angle_row),
        increment_input_(m.angle_input),
        delay_(lti::Checked{}, m.delay_samples) {
    const auto& a = m.plant.a_minus_identity();
    const auto& g = m.angle_row;
    law_ = {a(0, 0),        a(0, 1),        a(1, 0), a(1, 1), m.plant.b()(0), m.plant.b()(1),
            m.plant.c()(0), m.plant.c()(1), g(0),    g(1),    m.angle_input};
  }

 private:
  WheelLaw<Scalar> law_;
  Plant plant_;
  Eigen::Matrix<Scalar, 1, 2> increment_state_;
  Scalar increment_input_;
  Delay delay_;
};

/// A robot's two wheels (right, left) of one model, stepped side by side: wheel_step() on a vector
/// of the two (the dead time on one shared ring), so each wheel's sequence is WheelPlant's bit for
/// bit.
template <typename ScalarT>
class WheelPair {
 public:
  /// Arithmetic type.
  using Scalar = ScalarT;
  /// Right, left.
  using Pair = std::array<Scalar, 2>;

  /// Two wheels of `model` (its coefficients and dead time; its own state is not used).
  explicit WheelPair(const WheelPlant<Scalar>& model) noexcept
      : model_(model), law_(lanes::splat_record<Vector>(model.law())), samples_(model.delay().samples()) {}
  /// Two wheels of `model`, built in place.
  explicit WheelPair(const typename WheelPlant<Scalar>::Model& model) noexcept
      : model_(model), law_(lanes::splat_record<Vector>(model_.law())), samples_(model.delay_samples) {}

  /// Applies `voltage` [V] to each wheel for one step (seen after the dead time); returns each
  /// wheel's exact angle increment over the step [rad].
  Pair step(Scalar voltage_right, Scalar voltage_left) noexcept {
    Vector u{voltage_right, voltage_left};
    if (samples_ != 0) {
      auto& slot = ring_[head_];
      const Vector delayed = L::load(slot.data());
      L::store(slot.data(), u);
      head_ = head_ + 1 == samples_ ? 0 : head_ + 1;
      u = delayed;
    }
    const Vector increment = wheel_step(law_, x0_, x1_, u);
    return {increment[0], increment[1]};
  }
  /// Each wheel's speed [rad/s] at the current tick.
  [[nodiscard]] Pair speeds() const noexcept {
    const Vector y = wheel_speed(law_, x0_, x1_);
    return {y[0], y[1]};
  }
  /// Both at rest: the states and the voltages in the dead time zero.
  void reset() noexcept {
    x0_ = x1_ = Vector{};
    for (auto& slot : ring_) slot = {};
    head_ = 0;
  }
  /// The wheel model (coefficients and dead time; the states are speeds()'s).
  [[nodiscard]] const WheelPlant<Scalar>& model() const noexcept { return model_; }

 private:
  using L = lanes::Lanes<Scalar, 2>;
  using Vector = typename L::Vector;
  WheelPlant<Scalar> model_;
  WheelLaw<lanes::Coefficient<Vector>> law_;  // the model's coefficients, for both lanes
  std::size_t samples_;
  std::size_t head_ = 0;
  Vector x0_{}, x1_{};  // the state's two components, right and left in each
  std::array<Pair, kWheelDelayCapacity> ring_{};
};

}  // namespace mobarm::robot
