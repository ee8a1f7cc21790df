// SPDX-License-Identifier: BSD-3-Clause
// Math for loops over lanes (one element per robot of a batch) that the compiler vectorises: no
// branches (selects only), no calls.  libm's sin and cos are calls, so a loop that uses them is
// not vectorised; sincos() here is Cephes' (Moshier) reduction and polynomials in plain
// arithmetic, within 2 ulp of std::sin / std::cos for |x| < 1e4 and 1e-30 absolute at their zeros
// (tests/robot/test_batched_plant.cpp); the batched plant's pose update uses it at |x| < 4.
#pragma once

#include <cmath>
#include <cstdint>
#include <numbers>

namespace mobarm {

/// sin(x) and cos(x): Cephes' reduction by pi/4 in three parts and its minimax polynomials,
/// branch-free.  Accurate for |x| < 1e4; beyond, the reduction loses digits (and past 2^31 pi/4 the
/// octant overflows its int).
template <typename Scalar>
inline void sincos(Scalar x, Scalar& s, Scalar& c) noexcept {
  // pi/4 split so that j * dp1 and j * dp2 are exact for the j this range needs.
  constexpr Scalar dp1 = Scalar(7.85398125648498535156e-1), dp2 = Scalar(3.77489470793079817668e-8),
                   dp3 = Scalar(2.69515142907905952645e-15);
  const Scalar ax = std::abs(x);
  std::int32_t j = static_cast<std::int32_t>(ax * Scalar(4 / std::numbers::pi));
  j += j & 1;  // the octant rounded up to even
  const Scalar y = static_cast<Scalar>(j);
  const Scalar z = ((ax - y * dp1) - y * dp2) - y * dp3;
  const Scalar zz = z * z;
  const Scalar sin_z = z + z * zz *
                               (((((Scalar(1.58962301576546568060e-10) * zz + Scalar(-2.50507477628578072866e-8)) * zz +
                                   Scalar(2.75573136213857245213e-6)) * zz + Scalar(-1.98412698295895385996e-4)) * zz +
                                 Scalar(8.33333333332211858878e-3)) * zz + Scalar(-1.66666666666666307295e-1));
  const Scalar cos_z = Scalar(1) - Scalar(0.5) * zz + zz * zz *
                               (((((Scalar(-1.13585365213876817300e-11) * zz + Scalar(2.08757008419747316778e-9)) * zz +
                                   Scalar(-2.75573141792967388112e-7)) * zz + Scalar(2.48015872888517045348e-5)) * zz +
                                 Scalar(-1.38888888888730564116e-3)) * zz + Scalar(4.16666666666665929218e-2));
  // Which quarter turn (j mod 8 is 0, 2, 4 or 6), in integer arithmetic rather than branches.
  const std::int32_t q = j & 7;
  const Scalar swap = static_cast<Scalar>((q >> 1) & 1);
  const Scalar sin_sign = static_cast<Scalar>(1 - 2 * (q >> 2));
  const Scalar cos_sign = static_cast<Scalar>(1 - 2 * (((q + 2) >> 2) & 1));
  const Scalar s0 = swap * cos_z + (1 - swap) * sin_z, c0 = swap * sin_z + (1 - swap) * cos_z;
  s = std::copysign(Scalar(1), x) * sin_sign * s0;
  c = cos_sign * c0;
}

}  // namespace mobarm
