// SPDX-License-Identifier: BSD-3-Clause
// The lanes' own sin/cos and atan2 (core/lanes.hpp: Cephes' reductions and polynomials in GCC's
// vector extensions) against the vector maths libraries Debian packages: xsimd 8.1, SLEEF 3.5 and
// Highway 1.0.3, at each instruction level this CPU runs.  Two figures per implementation, over
// the arguments the laws see (angles within a few turns; bearings of goals from 1 mm to 50 m;
// link vectors of the four-bar):
//   - nanoseconds per value, as a ratio to the lanes at the same level (median of repeated runs);
//   - the largest error in ulp against libm's sin, cos and atan2 over the same arguments.
// What decides between them (the note in docs/performance.md): speed and ulp from here; what
// builds for the Cortex-M4F and inside one header with run-time dispatch from how they are built.
#include <sleef.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>
#include <xsimd/xsimd.hpp>

#include "harness.hpp"
#include "mobarm/core/lanes.hpp"
#include "vector_maths.hpp"

namespace {

using mobarm::bench::VectorMaths;
using mobarm::lanes::InstructionLevel;
constexpr int kValues = 4096;
int kRepeats = 301;

template <InstructionLevel kLevel>
void lanes_sincos(const double* x, double* s, double* c, int n) {
  mobarm::lanes::dispatch(kLevel, [&]<int kBytes>() MOBARM_INLINE_LAMBDA {
    using L = mobarm::lanes::Lanes<double, kBytes / 8>;
    for (int i = 0; i < n; i += L::kWidth) {
      typename L::Vector vs, vc;
      L::sincos(L::load(x + i), vs, vc);
      L::store(s + i, vs);
      L::store(c + i, vc);
    }
  });
}
template <InstructionLevel kLevel>
void lanes_atan2(const double* y, const double* x, double* out, int n) {
  mobarm::lanes::dispatch(kLevel, [&]<int kBytes>() MOBARM_INLINE_LAMBDA {
    using L = mobarm::lanes::Lanes<double, kBytes / 8>;
    for (int i = 0; i < n; i += L::kWidth) L::store(out + i, L::atan2(L::load(y + i), L::load(x + i)));
  });
}

void libm_sincos(const double* x, double* s, double* c, int n) {
  for (int i = 0; i < n; ++i) s[i] = std::sin(x[i]), c[i] = std::cos(x[i]);
}
void libm_atan2(const double* y, const double* x, double* out, int n) {
  for (int i = 0; i < n; ++i) out[i] = std::atan2(y[i], x[i]);
}

using Sse2 = xsimd::batch<double, xsimd::sse2>;
void xsimd_sse2_sincos(const double* x, double* s, double* c, int n) {
  for (int i = 0; i < n; i += int(Sse2::size)) {
    const auto [sin, cos] = xsimd::sincos(Sse2::load_unaligned(x + i));
    sin.store_unaligned(s + i);
    cos.store_unaligned(c + i);
  }
}
void xsimd_sse2_atan2(const double* y, const double* x, double* out, int n) {
  for (int i = 0; i < n; i += int(Sse2::size))
    xsimd::atan2(Sse2::load_unaligned(y + i), Sse2::load_unaligned(x + i)).store_unaligned(out + i);
}
void sleef_sse2_sincos(const double* x, double* s, double* c, int n) {
  for (int i = 0; i < n; i += 2) {
    const Sleef___m128d_2 r = Sleef_sincosd2_u10sse2(_mm_loadu_pd(x + i));
    _mm_storeu_pd(s + i, r.x);
    _mm_storeu_pd(c + i, r.y);
  }
}
void sleef_sse2_atan2(const double* y, const double* x, double* out, int n) {
  for (int i = 0; i < n; i += 2)
    _mm_storeu_pd(out + i, Sleef_atan2d2_u10sse2(_mm_loadu_pd(y + i), _mm_loadu_pd(x + i)));
}

double ulps(double value, double reference) {
  if (value == reference) return 0;
  if (std::abs(value - reference) < 1e-300) return 0;
  return std::abs(value - reference) / std::ldexp(1.0, std::ilogb(std::max(std::abs(reference), 1e-300)) - 52);
}

struct Arguments {
  std::vector<double> angle, y, x;
};

Arguments arguments() {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> turn(-4.0, 4.0), unit(-1.0, 1.0);
  Arguments a;
  a.angle.resize(kValues), a.y.resize(kValues), a.x.resize(kValues);
  for (int i = 0; i < kValues; ++i) {
    a.angle[i] = turn(rng);  // headings, heading errors, joint angles: within a few turns
    // Bearings of goals from 1 mm to 50 m, and the four-bar's link vectors (unit scale).
    const double scale = i % 3 == 0 ? 1e-3 : i % 3 == 1 ? 1.0 : 50.0;
    a.y[i] = scale * unit(rng), a.x[i] = scale * unit(rng);
  }
  return a;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc > 1 && std::string(argv[1]) == "--quick") kRepeats = 31;
  const Arguments a = arguments();
  std::vector<VectorMaths> baseline = {
      {"libm (one value at a time)", libm_sincos, libm_atan2},
      {"mobarm lanes, build (SSE2)", lanes_sincos<InstructionLevel::kBuild>, lanes_atan2<InstructionLevel::kBuild>},
      {"xsimd 8.1 batch<double, sse2>", xsimd_sse2_sincos, xsimd_sse2_atan2},
      {"SLEEF 3.5 u10 sse2", sleef_sse2_sincos, sleef_sse2_atan2},
  };
  std::vector<VectorMaths> wide;
  if (mobarm::lanes::supported(InstructionLevel::kX86_64_V3)) {
    wide.push_back({"mobarm lanes, x86-64-v3", lanes_sincos<InstructionLevel::kX86_64_V3>,
                    lanes_atan2<InstructionLevel::kX86_64_V3>});
    for (auto& m : mobarm::bench::avx2_vector_maths()) wide.push_back(m);
  }
  mobarm::bench::JsonLog log("bench_vector_maths");
  std::vector<double> s(kValues), c(kValues), r(kValues);
  std::printf("%d values, median of %d runs; ulp against libm over the same values\n", kValues, kRepeats);
  for (const auto* group : {&baseline, &wide}) {
    if (group->empty()) continue;
    // Ratios to the lanes of the group's level (the second of the baseline group, the first of the wide one).
    const VectorMaths& ours = group == &baseline ? (*group)[1] : (*group)[0];
    double ours_sincos = 0, ours_atan2 = 0;
    for (int pass = 0; pass < 2; ++pass) {
      for (const auto& m : *group) {
        const bool is_ours = m.name == ours.name;
        if (pass == 0 && !is_ours) continue;  // ours first, for the ratios
        if (pass == 1 && is_ours) continue;
        std::vector<double> sincos_ns, atan2_ns;
        for (int k = 0; k < kRepeats; ++k) {
          sincos_ns.push_back(
              1e9 * mobarm::bench::seconds([&] { m.sincos(a.angle.data(), s.data(), c.data(), kValues); }) / kValues);
          mobarm::bench::keep(s), mobarm::bench::keep(c);
          if (m.atan2) {
            atan2_ns.push_back(
                1e9 * mobarm::bench::seconds([&] { m.atan2(a.y.data(), a.x.data(), r.data(), kValues); }) / kValues);
            mobarm::bench::keep(r);
          }
        }
        double sincos_ulp = 0, atan2_ulp = 0;
        m.sincos(a.angle.data(), s.data(), c.data(), kValues);
        for (int i = 0; i < kValues; ++i)
          sincos_ulp = std::max({sincos_ulp, ulps(s[i], std::sin(a.angle[i])), ulps(c[i], std::cos(a.angle[i]))});
        if (m.atan2) {
          m.atan2(a.y.data(), a.x.data(), r.data(), kValues);
          for (int i = 0; i < kValues; ++i) atan2_ulp = std::max(atan2_ulp, ulps(r[i], std::atan2(a.y[i], a.x[i])));
        }
        const auto sd = mobarm::bench::distribution(sincos_ns);
        if (is_ours) ours_sincos = sd.median;
        log.add("sincos, " + m.name + " (ns per value)", sd, "ns", is_ours ? -1 : sd.median / ours_sincos, ours.name);
        log.add("sincos, " + m.name + " (largest error)", {sincos_ulp, sincos_ulp, sincos_ulp, sincos_ulp, 1}, "ulp");
        if (m.atan2) {
          const auto ad = mobarm::bench::distribution(atan2_ns);
          if (is_ours) ours_atan2 = ad.median;
          log.add("atan2, " + m.name + " (ns per value)", ad, "ns", is_ours ? -1 : ad.median / ours_atan2, ours.name);
          log.add("atan2, " + m.name + " (largest error)", {atan2_ulp, atan2_ulp, atan2_ulp, atan2_ulp, 1}, "ulp");
        } else {
          std::printf("atan2, %s: not offered\n", m.name.c_str());
        }
      }
    }
  }
  return 0;
}
