// SPDX-License-Identifier: BSD-3-Clause
// Arbitrary transfer-function coefficients and sample periods: tf2ss and c2d give a finite system
// or an error, never a NaN, an infinity or a crash.
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "mobarm/lti/discretize.hpp"
#include "mobarm/lti/state_space.hpp"

namespace {
template <int N>
void check(const std::vector<double>& num, const std::vector<double>& den, double dt, std::uint8_t mode) {
  auto sys = mobarm::lti::tf2ss<N>(num, den);
  if (!sys) return;
  const auto method = (mode & 1) ? mobarm::lti::Discretization::kTustin : mobarm::lti::Discretization::kZeroOrderHold;
  auto d = mobarm::lti::c2d(sys.value(), dt, method, (mode & 2) ? 10.0 : 0.0);
  if (!d) return;
  if (!d->a.allFinite() || !d->b.allFinite() || !d->c.allFinite() || !d->d.allFinite()) __builtin_trap();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  const int order = 1 + data[0] % 4;
  const std::uint8_t mode = data[1];
  const std::size_t doubles = (size - 2) / sizeof(double);
  if (doubles == 0) return 0;
  std::vector<double> values(doubles);
  std::memcpy(values.data(), data + 2, doubles * sizeof(double));
  const std::size_t den_size = static_cast<std::size_t>(order) + 1;
  if (values.size() < den_size + 2) return 0;
  const double dt = values[0];
  std::vector<double> den(values.begin() + 1, values.begin() + 1 + static_cast<std::ptrdiff_t>(den_size));
  std::vector<double> num(values.begin() + 1 + static_cast<std::ptrdiff_t>(den_size), values.end());
  switch (order) {
    case 1: check<1>(num, den, dt, mode); break;
    case 2: check<2>(num, den, dt, mode); break;
    case 3: check<3>(num, den, dt, mode); break;
    default: check<4>(num, den, dt, mode); break;
  }
  return 0;
}
