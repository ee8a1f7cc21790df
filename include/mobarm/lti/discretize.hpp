// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Continuous -> discrete conversion of a StateSpace at sample period dt [s].
//
//     x[k+1] = Ad x[k] + Bd u[k],     y[k] = Cd x[k] + Dd u[k]
//
// Zero-order hold (exact for inputs held over each sample):
//     expm([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]],   Cd = C, Dd = D
// The matrix exponential of the augmented matrix avoids inverting A, so integrators and
// marginally stable plants discretize like any other.
//
// Tustin (bilinear), with optional prewarp frequency w [rad/s] (then h = 2 tan(w dt / 2) / w
// replaces dt, so the response at w is matched exactly):
//     M = (I - A h/2)^-1,  Ad = M (I + A h/2),  Bd = M B h,  Cd = C M,  Dd = D + C M B h/2
// This is scipy.signal.cont2discrete's 'bilinear' realisation (python-control c2d 'tustin'), so
// the states agree with those libraries, not only the transfer function.
//
// All of it runs once, at construction, in double precision.
// Errors: "dt" not finite or <= 0; "prewarp_frequency" not finite, <= 0 or >= pi/dt (Nyquist);
// "I - A*dt/2" singular for Tustin (a pole at s = 2/h); "Ad".."Dd" non-finite (overflow).

#include <Eigen/Core>
#include <Eigen/LU>
#include <array>
#include <cmath>
#include <numbers>
#include <string_view>
#include <unsupported/Eigen/MatrixFunctions>

#include "mobarm/core/error.hpp"
#include "mobarm/lti/state_space.hpp"

namespace mobarm::lti {

/// How a continuous model is discretised: zero-order hold (exact for held inputs) or Tustin.
enum class Discretization : std::uint8_t { kZeroOrderHold, kTustin };
/// The Discretization values' names, in order (the scenario's `discretization`).
inline constexpr std::array<std::string_view, 2> kDiscretizationNames{"zoh", "tustin"};

template <int NumStates, int NumInputs, int NumOutputs>
/// A discrete-time state space (Ad, Bd, Cd, Dd) with its sample period.
struct DiscreteStateSpace : StateSpace<NumStates, NumInputs, NumOutputs> {
  double dt = 0.0;  ///< sample period [s]
};

namespace detail {

/// The conversion itself, for fixed-size (the core) and dynamic-size (the Python edge) matrices
/// alike.  Writes (Ad, Bd, Cd, Dd) or returns the first error.
template <class A, class B, class C, class D>
[[nodiscard]] std::optional<Error> discretize(const A& a, const B& b, const C& c, const D& d, double dt,
                                              Discretization method, double prewarp_frequency, A& ad, B& bd, C& cd,
                                              D& dd) noexcept {
  Checks checks;
  checks.positive("dt", dt).all_finite("A", a).all_finite("B", b).all_finite("C", c).all_finite("D", d);
  if (method == Discretization::kTustin && prewarp_frequency != 0.0)
    checks.positive("prewarp_frequency", prewarp_frequency);
  if (checks.failed()) return checks.result();

  const Eigen::Index nx = a.rows(), nu = b.cols();
  if (method == Discretization::kZeroOrderHold) {
    constexpr int kNx = A::RowsAtCompileTime, kNu = B::ColsAtCompileTime;
    constexpr int kAug = (kNx == Eigen::Dynamic || kNu == Eigen::Dynamic) ? Eigen::Dynamic : kNx + kNu;
    using Augmented = Eigen::Matrix<double, kAug, kAug>;
    Augmented m = Augmented::Zero(nx + nu, nx + nu);
    m.topLeftCorner(nx, nx) = a * dt;
    m.topRightCorner(nx, nu) = b * dt;
    const Augmented e = m.exp();
    ad = e.topLeftCorner(nx, nx);
    bd = e.topRightCorner(nx, nu);
    cd = c;
    dd = d;
  } else {
    double h = dt;
    if (prewarp_frequency != 0.0) {
      const double half_angle = prewarp_frequency * dt / 2.0;
      if (!(half_angle < std::numbers::pi / 2.0))
        return Error{ErrorCode::kNotLess, "prewarp_frequency", prewarp_frequency, std::numbers::pi / dt};
      h = 2.0 * std::tan(half_angle) / prewarp_frequency;
    }
    const A identity = A::Identity(nx, nx);
    const Eigen::PartialPivLU<A> lu(identity - a * (h / 2.0));
    // Partial pivoting exposes an exactly singular I - A h/2 (a pole at s = 2/h).
    if (!std::isfinite(lu.determinant()) || lu.determinant() == 0.0)
      return Error{ErrorCode::kSingular, "I - A*dt/2", dt};
    const A m = lu.inverse();
    ad = m * (identity + a * (h / 2.0));
    bd = m * b * h;
    cd = c * m;
    dd = d + c * m * b * (h / 2.0);
  }
  // Overflow of expm for a huge |A| dt surfaces here rather than as NaN in the first step.
  Checks result;
  result.all_finite("Ad", ad).all_finite("Bd", bd).all_finite("Cd", cd).all_finite("Dd", dd);
  return result.result();
}

}  // namespace detail

/// The discretisation of `sys` at the sample period `dt` [s] by `method` (Tustin optionally prewarped at
/// `prewarp_frequency` [rad/s]); an error for a bad dt or a singular matrix.
template <int Nx, int Nu, int Ny>
[[nodiscard]] Expected<DiscreteStateSpace<Nx, Nu, Ny>> c2d(const StateSpace<Nx, Nu, Ny>& sys, double dt,
                                                           Discretization method,
                                                           double prewarp_frequency = 0.0) noexcept {
  DiscreteStateSpace<Nx, Nu, Ny> out;
  out.dt = dt;
  if (auto e =
          detail::discretize(sys.a, sys.b, sys.c, sys.d, dt, method, prewarp_frequency, out.a, out.b, out.c, out.d))
    return *e;
  return out;
}

/// The single-input, single-output sizes the robot's plants are discretised at: the servo lag (1),
/// the wheel (2) and the wheel with its angle (3), the lag behind a Padé delay of order 1 to 5 (2
/// to 6).  Applied to a macro X(states).
#define MOBARM_DISCRETIZED_SIZES(X) X(1) X(2) X(3) X(4) X(5) X(6)

// A build that links the compiled conversions (the CMake target mobarm_discretize, which every
// target of this project links and which defines MOBARM_COMPILED_DISCRETIZE) takes c2d at those
// sizes from src/lti/discretize.cpp instead of instantiating it: the matrix exponential is most of
// the compile time of any translation unit that builds a plant (docs/performance.md), and c2d runs
// once per plant, at construction, so nothing is lost by not inlining it.
// Header-only users define nothing and instantiate c2d where they use it, as before.
#if defined(MOBARM_COMPILED_DISCRETIZE)
#define MOBARM_DISCRETIZE_EXTERN(n)                                                                      \
  extern template Expected<DiscreteStateSpace<n, 1, 1>> c2d<n, 1, 1>(const StateSpace<n, 1, 1>&, double, \
                                                                     Discretization, double) noexcept;
MOBARM_DISCRETIZED_SIZES(MOBARM_DISCRETIZE_EXTERN)
#undef MOBARM_DISCRETIZE_EXTERN
#endif

}  // namespace mobarm::lti
