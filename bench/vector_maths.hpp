// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The vector maths libraries bench_vector_maths compares the lanes' own sincos and atan2 with,
// each behind one signature: n values from arrays (n a multiple of 8).
#include <string>
#include <vector>

namespace mobarm::bench {

/// One implementation of sin/cos and atan2 over arrays; atan2 may be absent (Highway 1.0.3 has none).
struct VectorMaths {
  std::string name;
  void (*sincos)(const double* x, double* s, double* c, int n);
  void (*atan2)(const double* y, const double* x, double* out, int n);  // nullptr: not offered
};

/// The implementations compiled for x86-64-v3 (bench_vector_maths_avx2.cpp): xsimd's
/// batch<double, avx2>, SLEEF's u10 AVX2 functions and Highway's AVX2 Sin and Cos.
std::vector<VectorMaths> avx2_vector_maths();

}  // namespace mobarm::bench
