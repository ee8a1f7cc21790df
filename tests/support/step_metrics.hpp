// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Overshoot and settling time of a sampled step response, the figures docs/model.md section 11 quotes.
#include <cmath>
#include <vector>

namespace mobarm::test {

struct StepMetrics {
  double overshoot = 0.0;      ///< (peak - final) / final
  double settling_time = 0.0;  ///< last time outside +-band of final [s]
};

inline StepMetrics step_metrics(const std::vector<double>& y, double dt, double final_value, double band = 0.02) {
  StepMetrics m;
  double peak = y.front();
  for (double v : y) peak = std::max(peak, v);
  m.overshoot = (peak - final_value) / final_value;
  for (std::size_t k = y.size(); k-- > 0;)
    if (std::abs(y[k] - final_value) > band * std::abs(final_value)) {
      m.settling_time = static_cast<double>(k + 1) * dt;
      break;
    }
  return m;
}

/// Equal to two significant digits.
inline bool same_two_digits(double a, double b) {
  const double scale = std::pow(10.0, std::floor(std::log10(std::abs(b))) - 1);
  return std::abs(a - b) <= 0.5 * scale;
}

}  // namespace mobarm::test
