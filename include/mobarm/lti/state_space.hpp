// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Continuous-time LTI state space with compile-time sizes.
//
//     dx/dt = A x + B u,     y = C x + D u
//
// | matrix | size    |          | type alias       |
// |--------|---------|----------|------------------|
// | A      | Nx x Nx |          | StateMatrix      |
// | B      | Nx x Nu |          | InputMatrix      |
// | C      | Ny x Nx |          | OutputMatrix     |
// | D      | Ny x Nu |          | FeedthroughMatrix|
//
// Continuous models are design-time objects: they live in double precision whatever the Scalar of
// the discrete block built from them.  `derivative()` is the one right-hand side of the plant; the
// discretizations and the variable-step verification both start from it.
//
// Built from matrices (`make_state_space`, all entries must be finite) or from a transfer function
// (`tf2ss`, controllable canonical form).  `series()` connects two systems output-to-input.

#include <Eigen/Core>
#include <Eigen/LU>
#include <array>
#include <cmath>
#include <cstddef>
#include <span>

#include "mobarm/core/error.hpp"

namespace mobarm::lti {

template <int NumStates, int NumInputs, int NumOutputs>
/// A continuous-time LTI state space dx/dt = A x + B u, y = C x + D u with compile-time sizes (see the file's
/// header).
struct StateSpace {
  static_assert(NumStates >= 1 && NumInputs >= 1 && NumOutputs >= 1, "sizes must be positive");
  static constexpr int kStates = NumStates;    ///< Nx
  static constexpr int kInputs = NumInputs;    ///< Nu
  static constexpr int kOutputs = NumOutputs;  ///< Ny

  /// A's type.
  using StateMatrix = Eigen::Matrix<double, NumStates, NumStates>;
  /// B's type.
  using InputMatrix = Eigen::Matrix<double, NumStates, NumInputs>;
  /// C's type.
  using OutputMatrix = Eigen::Matrix<double, NumOutputs, NumStates>;
  /// D's type.
  using FeedthroughMatrix = Eigen::Matrix<double, NumOutputs, NumInputs>;
  /// The state x.
  using State = Eigen::Matrix<double, NumStates, 1>;
  /// The input u.
  using Input = Eigen::Matrix<double, NumInputs, 1>;
  /// The output y.
  using Output = Eigen::Matrix<double, NumOutputs, 1>;

  StateMatrix a = StateMatrix::Zero();              ///< A
  InputMatrix b = InputMatrix::Zero();              ///< B
  OutputMatrix c = OutputMatrix::Zero();            ///< C
  FeedthroughMatrix d = FeedthroughMatrix::Zero();  ///< D

  /// The plant's right-hand side dx/dt, used by discretization and by the variable-step reference.
  [[nodiscard]] State derivative(const State& x, const Input& u) const noexcept { return a * x + b * u; }
  /// The output y = C x + D u.
  [[nodiscard]] Output output(const State& x, const Input& u) const noexcept { return c * x + d * u; }
  /// Static gain -C A^-1 B + D.  Precondition: A is invertible (no pole at s = 0).
  [[nodiscard]] FeedthroughMatrix dc_gain() const noexcept { return d - c * a.partialPivLu().solve(b); }
};

/// A first-order SISO state space.
using SisoStateSpace1 = StateSpace<1, 1, 1>;
/// A second-order SISO state space.
using SisoStateSpace2 = StateSpace<2, 1, 1>;

/// Validates that every matrix entry is finite.  Errors name "A", "B", "C" or "D".
template <int Nx, int Nu, int Ny>
[[nodiscard]] Expected<StateSpace<Nx, Nu, Ny>> make_state_space(
    const typename StateSpace<Nx, Nu, Ny>::StateMatrix& a, const typename StateSpace<Nx, Nu, Ny>::InputMatrix& b,
    const typename StateSpace<Nx, Nu, Ny>::OutputMatrix& c,
    const typename StateSpace<Nx, Nu, Ny>::FeedthroughMatrix& d) noexcept {
  Checks checks;
  checks.all_finite("A", a).all_finite("B", b).all_finite("C", c).all_finite("D", d);
  if (checks.failed()) return *checks.result();
  return StateSpace<Nx, Nu, Ny>{a, b, c, d};
}

/// Transfer function num(s)/den(s) of order N to controllable canonical form.
///
/// Coefficients are highest power first (the MATLAB / python-control convention).  `den` must have
/// exactly N + 1 entries with den[0] != 0; `num` may have up to N + 1 entries (proper) and more only
/// if the extra leading ones are zero.  With den normalised to s^N + a[N-1] s^(N-1) + ... + a[0] and
/// num to b[N] s^N + ... + b[0]:
///
///     A = companion (ones on the superdiagonal, last row -a[0] ... -a[N-1]),  B = e_N,
///     C = [b[0] - a[0] b[N], ..., b[N-1] - a[N-1] b[N]],  D = b[N]
///
/// so the states are z, z', ..., z^(N-1) of the denominator's response (docs/model.md section 4:
/// x1 = y/41.83, x2 = y'/41.83 for the wheel).
/// Errors: "num"/"den" non-finite; "den" wrong size; "den[0]" zero; "num" improper.
template <int N>
[[nodiscard]] Expected<StateSpace<N, 1, 1>> tf2ss(std::span<const double> num, std::span<const double> den) noexcept {
  using System = StateSpace<N, 1, 1>;
  constexpr std::size_t kLength = static_cast<std::size_t>(N) + 1;
  Checks checks;
  for (double v : num) checks.finite("num", v);
  for (double v : den) checks.finite("den", v);
  if (checks.failed()) return *checks.result();
  if (den.size() != kLength)
    return Error{ErrorCode::kWrongSize, "den", static_cast<double>(den.size()), static_cast<double>(kLength)};
  if (den[0] == 0.0) return Error{ErrorCode::kLeadingCoefficientZero, "den[0]", den[0]};
  if (num.empty()) return Error{ErrorCode::kWrongSize, "num", 0.0, static_cast<double>(kLength)};
  std::size_t first_nonzero = 0;
  while (first_nonzero + 1 < num.size() && num[first_nonzero] == 0.0) ++first_nonzero;
  const std::size_t num_degree = num.size() - 1 - first_nonzero;
  if (num_degree > static_cast<std::size_t>(N))
    return Error{ErrorCode::kImproper, "num", static_cast<double>(num_degree), static_cast<double>(N)};

  // a_low[i], b_low[i]: coefficient of s^i after normalising by den[0].
  std::array<double, kLength> a_low{};
  std::array<double, kLength> b_low{};
  for (std::size_t i = 0; i < kLength; ++i) a_low[i] = den[kLength - 1 - i] / den[0];
  for (std::size_t i = 0; i <= num_degree; ++i) b_low[i] = num[num.size() - 1 - i] / den[0];

  System sys;
  for (int i = 0; i + 1 < N; ++i) sys.a(i, i + 1) = 1.0;
  for (int i = 0; i < N; ++i) sys.a(N - 1, i) = -a_low[static_cast<std::size_t>(i)];
  sys.b(N - 1, 0) = 1.0;
  const double feedthrough = b_low[static_cast<std::size_t>(N)];
  for (int i = 0; i < N; ++i)
    sys.c(0, i) = b_low[static_cast<std::size_t>(i)] - a_low[static_cast<std::size_t>(i)] * feedthrough;
  sys.d(0, 0) = feedthrough;
  // Finite inputs can still overflow here: a tiny den[0] (5e-324) makes every quotient inf.
  if (!sys.a.allFinite() || !sys.c.allFinite() || !std::isfinite(feedthrough))
    return Error{ErrorCode::kOverflow, "den[0]", den[0]};
  return sys;
}

/// The controllable canonical realisation of num(s)/den(s) (coefficients highest power first, N = the
/// denominator's order); an error for a leading zero, non-finite coefficients or an improper transfer
/// function.
template <int N, std::size_t M>
[[nodiscard]] Expected<StateSpace<N, 1, 1>> tf2ss(const std::array<double, M>& num,
                                                  const std::array<double, N + 1>& den) noexcept {
  return tf2ss<N>(std::span<const double>(num), std::span<const double>(den));
}

/// Series connection y = G2(G1(u)): the output of `first` drives the input of `second`.
///
///     A = [[A1, 0], [B2 C1, A2]],  B = [B1; B2 D1],  C = [D2 C1, C2],  D = D2 D1
///
/// The states of `first` come first.
template <int N1, int Nu, int Nm, int N2, int Ny>
[[nodiscard]] StateSpace<N1 + N2, Nu, Ny> series(const StateSpace<N1, Nu, Nm>& first,
                                                 const StateSpace<N2, Nm, Ny>& second) noexcept {
  StateSpace<N1 + N2, Nu, Ny> s;
  s.a.template topLeftCorner<N1, N1>() = first.a;
  s.a.template bottomLeftCorner<N2, N1>() = second.b * first.c;
  s.a.template bottomRightCorner<N2, N2>() = second.a;
  s.b.template topRows<N1>() = first.b;
  s.b.template bottomRows<N2>() = second.b * first.d;
  s.c.template leftCols<N1>() = second.d * first.c;
  s.c.template rightCols<N2>() = second.c;
  s.d = second.d * first.d;
  return s;
}

}  // namespace mobarm::lti
