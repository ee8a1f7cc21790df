// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Fixed-size discrete LTI block, the unit every plant of the robot is made of.
//
//     y[k] = Cd x[k] + Dd u[k],     x[k+1] = Ad x[k] + Bd u[k]
//
// | member | size    | unit                 |
// |--------|---------|----------------------|
// | x      | Nx      | the plant's states   |
// | u      | Nu      | the plant's input    |
// | y      | Ny      | the plant's output   |
//
// `step(u)` returns y[k] (which sees u[k] through Dd) and advances the state to x[k+1], as a
// Simulink Discrete State-Space block does.  It is noexcept, allocates nothing and branches on
// nothing.  Matrices are computed in double (see discretize.hpp) and stored as `Scalar`.
//
// The update is evaluated in increment form, x[k+1] = x[k] + ((Ad - I) x[k] + Bd u[k]), with
// Ad - I stored rather than Ad.  At dt = 1e-4 the wheel plant's Ad(0,0) = 1 - 6.45e-8 is within
// one float epsilon of 1: stored as Ad in float the slow pole would move by 8 %; stored as
// Ad - I it keeps full relative precision, so the float instantiation used on a Cortex-M4F
// differs from the double one only by rounding of the state.
// States that decay toward the subnormal range are flushed to zero (core/numeric.hpp).
// Parameters are immutable after construction; the state is plain and can be read and set, so the
// block can be driven by any controller or restarted from a recorded state.

#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <type_traits>

#include "mobarm/core/error.hpp"
#include "mobarm/core/numeric.hpp"
#include "mobarm/lti/discretize.hpp"
#include "mobarm/lti/state_space.hpp"

namespace mobarm::lti {

template <typename ScalarT, int NumStates, int NumInputs, int NumOutputs>
/// A fixed-size discrete LTI block (see the file's header): the unit every plant of the robot is made of.
class DiscretePlant {
 public:
  /// Arithmetic type of the state, inputs and outputs.
  using Scalar = ScalarT;
  static constexpr int kStates = NumStates;    ///< Nx
  static constexpr int kInputs = NumInputs;    ///< Nu
  static constexpr int kOutputs = NumOutputs;  ///< Ny
  /// The state x.
  using State = Eigen::Matrix<Scalar, NumStates, 1>;
  /// The input u.
  using Input = Eigen::Matrix<Scalar, NumInputs, 1>;
  /// The output y.
  using Output = Eigen::Matrix<Scalar, NumOutputs, 1>;
  /// Ad's type.
  using StateMatrix = Eigen::Matrix<Scalar, NumStates, NumStates>;
  /// Bd's type.
  using InputMatrix = Eigen::Matrix<Scalar, NumStates, NumInputs>;
  /// Cd's type.
  using OutputMatrix = Eigen::Matrix<Scalar, NumOutputs, NumStates>;
  /// Dd's type.
  using FeedthroughMatrix = Eigen::Matrix<Scalar, NumOutputs, NumInputs>;
  /// The continuous model it can be discretised from.
  using Continuous = StateSpace<NumStates, NumInputs, NumOutputs>;
  /// The discrete model it is built from.
  using Discrete = DiscreteStateSpace<NumStates, NumInputs, NumOutputs>;

  /// From an already discretized system (its validation is c2d's).
  explicit DiscretePlant(const Discrete& sys) noexcept
      : a_minus_identity_((sys.a - Discrete::StateMatrix::Identity()).template cast<Scalar>()),
        b_(sys.b.template cast<Scalar>()),
        c_(sys.c.template cast<Scalar>()),
        d_(sys.d.template cast<Scalar>()),
        dt_(sys.dt),
        x_(State::Zero()) {}

  /// Firmware factory: discretizes `sys` at `dt` [s] and reports a bad dt or matrix as a value.
  [[nodiscard]] static Expected<DiscretePlant> create(const Continuous& sys, double dt,
                                                      Discretization method = Discretization::kZeroOrderHold,
                                                      double prewarp_frequency = 0.0) noexcept {
    auto discrete = c2d(sys, dt, method, prewarp_frequency);
    if (!discrete) return discrete.error();
    return DiscretePlant(discrete.value());
  }

#if MOBARM_HAS_EXCEPTIONS
  /// Host constructor: as create(), throwing mobarm::ParameterError on bad input.
  DiscretePlant(const Continuous& sys, double dt, Discretization method = Discretization::kZeroOrderHold,
                double prewarp_frequency = 0.0)
      : DiscretePlant(value_or_throw(c2d(sys, dt, method, prewarp_frequency))) {}
#endif

  /// One sample: returns y[k] (which sees u[k] through Dd) and advances x to x[k+1].
  Output step(const Input& u) noexcept {
    const Output y = c_ * x_ + d_ * u;
    x_ += a_minus_identity_ * x_ + b_ * u;
    flush_subnormals();
    return y;
  }

  /// SISO convenience.
  Scalar step(Scalar u) noexcept requires(NumInputs == 1 && NumOutputs == 1) {
    const Scalar y = (c_ * x_)(0) + d_(0, 0) * u;
    x_ += a_minus_identity_ * x_ + b_ * u;
    flush_subnormals();
    return y;
  }

  /// y[k] for the current state without advancing it (the measurement a controller reads).
  [[nodiscard]] Output output(const Input& u = Input::Zero()) const noexcept { return c_ * x_ + d_ * u; }

  /// The state x[k].
  [[nodiscard]] const State& state() const noexcept { return x_; }
  /// Sets the state (a restart from a recorded state).
  void set_state(const State& x) noexcept { x_ = x; }
  /// Zeroes the state.
  void reset() noexcept { x_.setZero(); }

  /// Ad (reconstructed from the stored Ad - I).
  [[nodiscard]] StateMatrix a() const noexcept { return a_minus_identity_ + StateMatrix::Identity(); }
  /// Ad - I as stored (the step adds (Ad - I) x, which keeps small increments exact).
  [[nodiscard]] const StateMatrix& a_minus_identity() const noexcept { return a_minus_identity_; }
  /// Bd.
  [[nodiscard]] const InputMatrix& b() const noexcept { return b_; }
  /// Cd.
  [[nodiscard]] const OutputMatrix& c() const noexcept { return c_; }
  /// Dd.
  [[nodiscard]] const FeedthroughMatrix& d() const noexcept { return d_; }
  /// The sample period [s].
  [[nodiscard]] double dt() const noexcept { return dt_; }

 private:
  /// See core/numeric.hpp: a state at rest must not decay into the subnormal range.
  void flush_subnormals() noexcept {
    for (int i = 0; i < NumStates; ++i) x_(i) = flush_tiny(x_(i));
  }

  StateMatrix a_minus_identity_;
  InputMatrix b_;
  OutputMatrix c_;
  FeedthroughMatrix d_;
  double dt_;
  State x_;
};

}  // namespace mobarm::lti
