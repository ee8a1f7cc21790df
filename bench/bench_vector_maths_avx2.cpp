// SPDX-License-Identifier: BSD-3-Clause
// Compiled with -march=x86-64-v3 (and run only where the CPU has it): xsimd, SLEEF and Highway pick
// their AVX2 code from the translation unit's flags, not from a function's target attribute, so
// they cannot join the lanes' run-time dispatch inside one header-only kernel.
#include <immintrin.h>
#include <sleef.h>

#include <hwy/contrib/math/math-inl.h>
#include <hwy/highway.h>
#include <xsimd/xsimd.hpp>

#include "vector_maths.hpp"

namespace {

using Batch = xsimd::batch<double, xsimd::avx2>;

void xsimd_sincos(const double* x, double* s, double* c, int n) {
  for (int i = 0; i < n; i += int(Batch::size)) {
    const auto [sin, cos] = xsimd::sincos(Batch::load_unaligned(x + i));
    sin.store_unaligned(s + i);
    cos.store_unaligned(c + i);
  }
}
void xsimd_atan2(const double* y, const double* x, double* out, int n) {
  for (int i = 0; i < n; i += int(Batch::size))
    xsimd::atan2(Batch::load_unaligned(y + i), Batch::load_unaligned(x + i)).store_unaligned(out + i);
}

void sleef_sincos(const double* x, double* s, double* c, int n) {
  for (int i = 0; i < n; i += 4) {
    const Sleef___m256d_2 r = Sleef_sincosd4_u10avx2(_mm256_loadu_pd(x + i));
    _mm256_storeu_pd(s + i, r.x);
    _mm256_storeu_pd(c + i, r.y);
  }
}
void sleef_atan2(const double* y, const double* x, double* out, int n) {
  for (int i = 0; i < n; i += 4)
    _mm256_storeu_pd(out + i, Sleef_atan2d4_u10avx2(_mm256_loadu_pd(y + i), _mm256_loadu_pd(x + i)));
}

namespace hn = hwy::HWY_NAMESPACE;
void highway_sincos(const double* x, double* s, double* c, int n) {
  const hn::ScalableTag<double> d;
  const int step = int(hn::Lanes(d));
  for (int i = 0; i < n; i += step) {
    const auto v = hn::LoadU(d, x + i);
    hn::StoreU(hn::Sin(d, v), d, s + i);
    hn::StoreU(hn::Cos(d, v), d, c + i);
  }
}

}  // namespace

namespace mobarm::bench {

std::vector<VectorMaths> avx2_vector_maths() {
  return {{"xsimd 8.1 batch<double, avx2>", xsimd_sincos, xsimd_atan2},
          {"SLEEF 3.5 u10 avx2", sleef_sincos, sleef_atan2},
          {std::string("Highway 1.0.3 ") + hwy::TargetName(HWY_TARGET), highway_sincos, nullptr}};
}

}  // namespace mobarm::bench
