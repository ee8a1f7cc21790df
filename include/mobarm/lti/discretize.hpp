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
#include <cmath>
#include <numbers>
#include <unsupported/Eigen/MatrixFunctions>

#include "mobarm/core/error.hpp"
#include "mobarm/lti/state_space.hpp"

namespace mobarm::lti {

enum class Discretization : std::uint8_t { kZeroOrderHold, kTustin };

template <int NumStates, int NumInputs, int NumOutputs>
struct DiscreteStateSpace : StateSpace<NumStates, NumInputs, NumOutputs> {
  double dt = 0.0;  ///< sample period [s]
};

template <int Nx, int Nu, int Ny>
[[nodiscard]] Expected<DiscreteStateSpace<Nx, Nu, Ny>> c2d(const StateSpace<Nx, Nu, Ny>& sys,
                                                           double dt,
                                                           Discretization method,
                                                           double prewarp_frequency = 0.0) noexcept {
  Checks checks;
  checks.positive("dt", dt)
      .all_finite("A", sys.a)
      .all_finite("B", sys.b)
      .all_finite("C", sys.c)
      .all_finite("D", sys.d);
  if (method == Discretization::kTustin && prewarp_frequency != 0.0)
    checks.positive("prewarp_frequency", prewarp_frequency);
  if (checks.failed()) return *checks.result();

  DiscreteStateSpace<Nx, Nu, Ny> out;
  out.dt = dt;
  if (method == Discretization::kZeroOrderHold) {
    constexpr int kAug = Nx + Nu;
    Eigen::Matrix<double, kAug, kAug> m = Eigen::Matrix<double, kAug, kAug>::Zero();
    m.template topLeftCorner<Nx, Nx>() = sys.a * dt;
    m.template topRightCorner<Nx, Nu>() = sys.b * dt;
    const Eigen::Matrix<double, kAug, kAug> e = m.exp();
    out.a = e.template topLeftCorner<Nx, Nx>();
    out.b = e.template topRightCorner<Nx, Nu>();
    out.c = sys.c;
    out.d = sys.d;
  } else {
    double h = dt;
    if (prewarp_frequency != 0.0) {
      const double half_angle = prewarp_frequency * dt / 2.0;
      if (!(half_angle < std::numbers::pi / 2.0))
        return Error{ErrorCode::kNotLess, "prewarp_frequency", prewarp_frequency,
                     std::numbers::pi / dt};
      h = 2.0 * std::tan(half_angle) / prewarp_frequency;
    }
    using StateMatrix = typename StateSpace<Nx, Nu, Ny>::StateMatrix;
    const StateMatrix identity = StateMatrix::Identity();
    const Eigen::PartialPivLU<StateMatrix> lu(identity - sys.a * (h / 2.0));
    // A rank test on the LU factor: partial pivoting exposes an exactly singular I - A h/2.
    if (!std::isfinite(lu.determinant()) || lu.determinant() == 0.0)
      return Error{ErrorCode::kSingular, "I - A*dt/2", dt};
    const StateMatrix m = lu.inverse();
    out.a = m * (identity + sys.a * (h / 2.0));
    out.b = m * sys.b * h;
    out.c = sys.c * m;
    out.d = sys.d + sys.c * m * sys.b * (h / 2.0);
  }
  // Overflow of expm for a huge |A| dt surfaces here rather than as NaN in the first step.
  Checks result;
  result.all_finite("Ad", out.a).all_finite("Bd", out.b).all_finite("Cd", out.c).all_finite("Dd", out.d);
  if (result.failed()) return *result.result();
  return out;
}

}  // namespace mobarm::lti
