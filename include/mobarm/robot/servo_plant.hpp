// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The reduced servo model, eq. 16 (corrected sign of the delay, docs/model.md section 6):
//
//     G(s) = K e^{-lambda s} / (1 + tau s),   K = 0.001, tau = 0.0271 s, lambda = 0.0128 s
//
// Input: the servo command; output: the joint angle [rad] (the unit of K is not given by the
// source, see docs/model.md Q2).  Two discrete realisations of the same model:
//
// * ServoPlant (exact): ZOH first-order lag then a DelayLine of round(lambda/dt) samples.  At
//   dt = 1e-4 the step response equals the continuous one at every sample; the first non-zero
//   output is at k = 129.  This is what the closed loop runs.
// * ServoPlantPade<N>: the lag in series with the order-N Padé state space, both continuous,
//   discretized together by ZOH.  For comparison and linear analysis.
//
// Errors: "servo.gain" not finite or 0; "servo.time_constant_s" <= 0; "servo.delay_s" < 0 or not
// a whole number of samples of dt; the delay exceeding the buffer capacity.

#include <Eigen/LU>
#include <array>
#include <cmath>
#include <cstddef>
#include <string_view>

#include "mobarm/core/error.hpp"
#include "mobarm/core/fields.hpp"
#include "mobarm/core/lanes.hpp"
#include "mobarm/core/numeric.hpp"
#include "mobarm/lti/delay_line.hpp"
#include "mobarm/lti/discrete_plant.hpp"
#include "mobarm/lti/pade.hpp"
#include "mobarm/lti/series.hpp"
#include "mobarm/lti/state_space.hpp"

namespace mobarm::robot {

/// Room for delays up to 25.6 ms at 0.1 ms; 1 KiB per servo in float.
inline constexpr std::size_t kServoDelayCapacity = 256;

/// The servo model K/(1 + tau s) e^{-lambda s} (the scenario's `servo` table).
struct ServoPlantParameters {
  double gain = 0.001;              ///< K [rad per command unit]
  double time_constant_s = 0.0271;  ///< tau [s]
  double delay_s = 0.0128;          ///< lambda [s]

  /// The scenario table these fields are read from.
  static constexpr std::string_view kTable = "servo";
  /// Each field's key, unit, range and source (core/fields.hpp).
  template <class Visit>
  static constexpr void fields(Visit visit) noexcept {
    using namespace mobarm::fields;
    visit(any(
        "gain", "rad/unit", "servo K (nonzero)", "eq. 16", [](auto& p) -> auto& { return p.gain; }));
    visit(positive(
        "time_constant_s", "s", "servo tau", "eq. 16", [](auto& p) -> auto& { return p.time_constant_s; }));
    visit(non_negative(
        "delay_s", "s", "servo dead time lambda (an integer number of steps)", "eq. 16, sign corrected (model T15)",
        [](auto& p) -> auto& { return p.delay_s; }));
  }
  /// What a range cannot say: K is nonzero.
  [[nodiscard]] std::optional<Error> check_relations() const noexcept {
    if (gain == 0.0) return Error{ErrorCode::kNotPositive, "gain", gain};
    return std::nullopt;
  }
  /// The first invalid field, named by its key (`servo.gain`), or nothing.
  [[nodiscard]] std::optional<Error> validate() const noexcept { return check_declared(*this); }
};

/// An error of the servo's derived model or its discretisation, named by the parameter that
/// drives it: tau where 1/tau overflows or dominates, else K (a validation error as it is).
[[nodiscard]] inline Error servo_blamed(const Error& e, const ServoPlantParameters& p) noexcept {
  const std::string_view name = e.parameter;
  if (name.starts_with("servo.")) return e;
  const double inverse_tau = 1.0 / p.time_constant_s;
  if (!std::isfinite(inverse_tau) || std::abs(p.gain) <= inverse_tau)
    return blamed_on(e, "servo.time_constant_s", p.time_constant_s);
  return blamed_on(e, "servo.gain", p.gain);
}

/// The delay-free part K / (1 + tau s).
[[nodiscard]] inline Expected<lti::StateSpace<1, 1, 1>> servo_lag_model(const ServoPlantParameters& p) noexcept {
  if (auto e = p.validate()) return *e;
  const std::array<double, 1> num{p.gain};
  const std::array<double, 2> den{p.time_constant_s, 1.0};
  auto model = lti::tf2ss<1>(num, den);
  if (!model) return servo_blamed(model.error(), p);
  return model;
}

/// Lag in series with the order-N Padé delay (continuous; the lag's state comes first).
template <int N>
[[nodiscard]] Expected<lti::StateSpace<1 + N, 1, 1>> servo_pade_model(const ServoPlantParameters& p) noexcept {
  auto lag = servo_lag_model(p);
  if (!lag) return lag.error();
  auto delay = lti::pade_state_space<N>(p.delay_s);
  if (!delay) {
    Error e = delay.error();
    e.parameter = "servo.delay_s";
    return e;
  }
  return lti::series(lag.value(), delay.value());
}

/// A servo lag's discrete coefficients (x += a x + b u, y = c x + d u: `a` is Ad - 1) as one
/// servo's Scalar or a vector of servos' lanes (core/lanes.hpp): what lag_step() reads.
template <typename V>
struct LagLaw {
  V a{};  ///< Ad - 1
  V b{};  ///< Bd
  V c{};  ///< Cd
  V d{};  ///< Dd

  /// Every member, in order (lanes::Columns stores a batch's laws by them).
  static constexpr auto members() noexcept { return std::array{&LagLaw::a, &LagLaw::b, &LagLaw::c, &LagLaw::d}; }
};

/// One step of the lag with the command `u`: returns its output y[k] and advances the state,
/// flushed below kFlushBelow.  The coefficients C are the values' own type (each lane its servo's)
/// or their scalar (every lane's, lanes::Coefficient).
template <typename C, typename V>
[[gnu::always_inline]] inline V lag_step(const LagLaw<C>& g, V& x, const V& u) noexcept {
  const V y = g.c * x + g.d * u;
  x = lanes::flush_tiny<V>(x + (g.a * x + g.b * u));
  return y;
}

/// Exact servo: the lag then the delay line, one block.  `angle()` is the measurement y[k], which
/// does not depend on u[k] (the lag has no feedthrough), so a controller reads it before stepping.
/// Composed of the two blocks (lti::Series), not derived from them: its interface is the servo's.
template <typename ScalarT, std::size_t Capacity = kServoDelayCapacity>
class ServoPlant {
 public:
  /// Arithmetic type.
  using Scalar = ScalarT;
  /// The lag K/(1 + tau s), discretised.
  using Lag = lti::DiscretePlant<Scalar, 1, 1, 1>;
  /// The exact delay line.
  using Delay = lti::DelayLine<Scalar, Capacity>;

  /// A servo from its discretised lag and its delay line.
  ServoPlant(Lag lag, Delay delay) noexcept : chain_(std::move(lag), std::move(delay)) {}

  /// Discretises the lag and builds the delay line for `p` at `dt` [s] (the delay a whole number of ticks);
  /// the first error otherwise.
  [[nodiscard]] static Expected<ServoPlant> create(
      const ServoPlantParameters& p, double dt,
      lti::Discretization method = lti::Discretization::kZeroOrderHold) noexcept {
    auto m = model(p, dt, method);
    if (!m) return m.error();
    return ServoPlant(m.value());
  }

  /// The servo without its state: the discretised lag and the delay in ticks (small: the delay
  /// line it sizes is built in place by ServoPlant(model)).
  struct Model {
    Lag lag;                    ///< the discretised lag
    std::size_t delay_samples;  ///< the delay [ticks], within the delay line's capacity
  };
  /// Validates `p`, discretises the lag at `dt` [s] with `method`; the first error otherwise.
  [[nodiscard]] static Expected<Model> model(const ServoPlantParameters& p, double dt,
                                             lti::Discretization method = lti::Discretization::kZeroOrderHold) noexcept;
  /// The servo of `m` at rest, built in place.
  explicit ServoPlant(const Model& m) noexcept : chain_(m.lag, std::in_place, lti::Checked{}, m.delay_samples) {}

  /// One step with the command `u`; returns the delayed lag output.
  Scalar step(Scalar u) noexcept { return chain_.step(u); }
  /// Zeroes the lag and the delay line.
  void reset() noexcept { chain_.reset(); }
  /// The measured angle y[k] [rad] (it does not depend on the next command).
  [[nodiscard]] Scalar angle() const noexcept {
    return delay().samples() == 0 ? (lag().c() * lag().state())(0) : delay().front();
  }
  /// Puts the servo at rest at `angle`: the lag at its steady state, the delay line full of it.
  void hold(Scalar angle_value) noexcept {
    // Steady state of x+ = a x + b u with y = c x: x = y / c.
    chain_.first().set_state(typename Lag::State(angle_value / lag().c()(0, 0)));
    chain_.second().reset(angle_value);
  }
  /// The command that holds the output at `angle` in steady state (angle / K).
  [[nodiscard]] Scalar command_for(Scalar angle_value) const noexcept {
    const Scalar one_minus_a = -lag().a_minus_identity()(0, 0), b = lag().b()(0, 0), c = lag().c()(0, 0);
    return angle_value * one_minus_a / (b * c);
  }
  /// The lag block.
  [[nodiscard]] const Lag& lag() const noexcept { return chain_.first(); }
  /// The lag's coefficients.
  [[nodiscard]] LagLaw<Scalar> lag_law() const noexcept {
    return {lag().a_minus_identity()(0, 0), lag().b()(0, 0), lag().c()(0, 0), lag().d()(0, 0)};
  }
  /// The delay line.
  [[nodiscard]] const Delay& delay() const noexcept { return chain_.second(); }

 private:
  lti::Series<Lag, Delay> chain_;
};

/// Padé servo: lag and Padé delay discretized together, one discrete plant.
template <typename ScalarT, int PadeOrder>
class ServoPlantPade {
 public:
  /// Arithmetic type.
  using Scalar = ScalarT;
  /// The lag and the Padé delay as one discrete plant.
  using Plant = lti::DiscretePlant<Scalar, 1 + PadeOrder, 1, 1>;
  /// A servo from its discretised plant.
  explicit ServoPlantPade(const Plant& plant) noexcept : plant_(plant) {}

  /// Discretises lag and Padé delay of order PadeOrder together for `p` at `dt` [s]; the first error
  /// otherwise.
  [[nodiscard]] static Expected<ServoPlantPade> create(
      const ServoPlantParameters& p, double dt,
      lti::Discretization method = lti::Discretization::kZeroOrderHold) noexcept {
    auto model = servo_pade_model<PadeOrder>(p);
    if (!model) return model.error();
    auto plant = Plant::create(model.value(), dt, method);
    if (!plant) return servo_blamed(plant.error(), p);
    return ServoPlantPade(plant.value());
  }

  /// What ServoBank builds from: the servo itself (it holds no delay line).
  using Model = ServoPlantPade;
  /// As create().
  [[nodiscard]] static Expected<Model> model(
      const ServoPlantParameters& p, double dt,
      lti::Discretization method = lti::Discretization::kZeroOrderHold) noexcept {
    return create(p, dt, method);
  }

  /// One step with the command `u`; returns the angle.
  Scalar step(Scalar u) noexcept { return plant_.step(u); }
  /// Zeroes the state.
  void reset() noexcept { plant_.reset(); }
  /// Strictly proper (the lag has no feedthrough), so y[k] = C x[k].
  [[nodiscard]] Scalar angle() const noexcept { return (plant_.c() * plant_.state())(0); }
  /// Puts the servo at rest at `angle_value` [rad].
  void hold(Scalar angle_value) noexcept { plant_.set_state(unit_steady_state() * (angle_value / dc_gain())); }
  /// The command that holds `angle_value` in steady state.
  [[nodiscard]] Scalar command_for(Scalar angle_value) const noexcept { return angle_value / dc_gain(); }
  /// The discrete plant.
  [[nodiscard]] const Plant& plant() const noexcept { return plant_; }

 private:
  // x = (I - Ad)^-1 Bd for a unit input; computed on demand (initialisation only).
  [[nodiscard]] typename Plant::State unit_steady_state() const noexcept {
    return (-plant_.a_minus_identity()).partialPivLu().solve(plant_.b());
  }
  [[nodiscard]] Scalar dc_gain() const noexcept { return (plant_.c() * unit_steady_state())(0); }

  Plant plant_;
};

/// A robot's four servos, stepped together: one ServoT each (the Padé servo, any ServoPlantModel).
template <class ServoT>
class ServoBank {
 public:
  /// Arithmetic type.
  using Scalar = typename ServoT::Scalar;
  /// Four copies of `servo`.
  explicit ServoBank(const ServoT& servo) noexcept : servos_{servo, servo, servo, servo} {}
  /// One step of every servo with its command.
  void step(const std::array<Scalar, 4>& command) noexcept {
    for (int j = 0; j < 4; ++j) servos_[j].step(command[j]);
  }
  /// The angle of servo `j` [rad].
  [[nodiscard]] Scalar angle(int j) const noexcept { return servos_[j].angle(); }
  /// The four angles [rad].
  [[nodiscard]] std::array<Scalar, 4> angles() const noexcept {
    return {servos_[0].angle(), servos_[1].angle(), servos_[2].angle(), servos_[3].angle()};
  }
  /// Puts servo `j` at rest at `angle` [rad].
  void hold(int j, Scalar angle) noexcept { servos_[j].hold(angle); }
  /// The servo of joint `j` (its model and state).
  [[nodiscard]] const ServoT& servo(int j) const noexcept { return servos_[j]; }

 private:
  std::array<ServoT, 4> servos_;
};

/// The four exact servos share one delay ring: their delays are equal (one robot, one servo model),
/// so one index moves for all four where four delay lines would each test and move their own (what
/// that saves: docs/performance.md, "Figures behind design choices").  The arithmetic is
/// lag_step(), ServoPlant's operation for operation.
template <typename ScalarT, std::size_t Capacity>
class ServoBank<ServoPlant<ScalarT, Capacity>> {
 public:
  /// Arithmetic type.
  using Scalar = ScalarT;
  /// Four servos of `model` (its coefficients and delay length; its own state is not used).
  explicit ServoBank(const ServoPlant<Scalar, Capacity>& model) noexcept
      : model_(model), law_(lanes::splat_record<Vector>(model.lag_law())), samples_(model.delay().samples()) {}
  /// Four servos of `model`, built in place.
  explicit ServoBank(const typename ServoPlant<Scalar, Capacity>::Model& model) noexcept
      : model_(model), law_(lanes::splat_record<Vector>(model_.lag_law())), samples_(model.delay_samples) {}
  /// One step of every servo: the lag's output enters the delay, the lag advances.
  void step(const std::array<Scalar, 4>& command) noexcept {
    auto& slot = ring_[head_];  // written only when there is a delay (slot 0 is then scratch)
    for (int k = 0; k < 4; k += L::kWidth) {
      Vector x = L::load(state_.data() + k);
      L::store(slot.data() + k, lag_step(law_, x, L::assemble(command.data() + k)));
      L::store(state_.data() + k, x);
    }
    if (samples_ == 0) return;
    head_ = head_ + 1 == samples_ ? 0 : head_ + 1;
  }
  /// The angle of servo `j` [rad]: the delay's front (the lag's output without a delay).
  [[nodiscard]] Scalar angle(int j) const noexcept {
    return samples_ == 0 ? lanes::lane(law_.c, 0) * state_[j] : ring_[head_][j];
  }
  /// The four angles [rad] (angle() of each, one test of the delay for all).
  [[nodiscard]] std::array<Scalar, 4> angles() const noexcept {
    if (samples_ != 0) return ring_[head_];
    std::array<Scalar, 4> out;
    for (int k = 0; k < 4; k += L::kWidth) L::store(out.data() + k, law_.c * L::load(state_.data() + k));
    return out;
  }
  /// Puts servo `j` at rest at `angle` [rad]: the lag's steady state, the delay full of it.
  void hold(int j, Scalar angle) noexcept {
    state_[j] = angle / lanes::lane(law_.c, 0);
    for (auto& slot : ring_) slot[j] = angle;  // every slot: the other servos' sequences stay as they are
  }
  /// The servo model of every joint (coefficients and delay; the angles are angle()'s).
  [[nodiscard]] const ServoPlant<Scalar, Capacity>& servo(int) const noexcept { return model_; }

 private:
  // The four servos' lags in the build's vectors: the same operations lane by lane, one
  // instruction for two (SSE2 doubles) or four of them.
  using L = lanes::Lanes<Scalar, lanes::build_width<Scalar>(4)>;
  using Vector = typename L::Vector;
  ServoPlant<Scalar, Capacity> model_;
  LagLaw<lanes::Coefficient<Vector>> law_;  // the model's coefficients, for every lane
  std::size_t samples_;
  std::size_t head_ = 0;
  std::array<Scalar, 4> state_{};
  std::array<std::array<Scalar, 4>, Capacity> ring_{};
};

template <typename ScalarT, std::size_t Capacity>
Expected<typename ServoPlant<ScalarT, Capacity>::Model> ServoPlant<ScalarT, Capacity>::model(
    const ServoPlantParameters& p, double dt, lti::Discretization method) noexcept {
  auto lag_model = servo_lag_model(p);
  if (!lag_model) return lag_model.error();
  auto lag = Lag::create(lag_model.value(), dt, method);
  if (!lag) return servo_blamed(lag.error(), p);
  auto samples = lti::delay_samples(p.delay_s, dt);
  if (!samples) {
    Error e = samples.error();
    e.parameter = "servo.delay_s";
    return e;
  }
  if (!Delay::fits(samples.value()))
    return Error{ErrorCode::kExceedsCapacity, "servo.delay_s", static_cast<double>(samples.value()),
                 static_cast<double>(Capacity)};
  return Model{lag.value(), samples.value()};
}

}  // namespace mobarm::robot
