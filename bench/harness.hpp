// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// A small benchmark harness: repeated timed runs, median / p99 / max, and JSON lines that the
// performance table (docs/performance.md) is generated from (bench/update_performance.py).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

namespace mobarm::bench {

struct Distribution {
  double median = 0, p99 = 0, max = 0, min = 0;
  std::size_t samples = 0;
};

inline Distribution distribution(std::vector<double> v) {
  Distribution d;
  if (v.empty()) return d;
  std::sort(v.begin(), v.end());
  d.samples = v.size();
  d.min = v.front();
  d.median = v[v.size() / 2];
  d.p99 = v[std::min(v.size() - 1, static_cast<std::size_t>(0.99 * static_cast<double>(v.size())))];
  d.max = v.back();
  return d;
}

/// Seconds taken by f().
template <class F>
double seconds(F&& f) {
  const auto start = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

/// Keeps the optimiser from discarding a value.
template <class T>
inline void keep(const T& value) {
  asm volatile("" : : "g"(&value) : "memory");
}

/// Appends one JSON object per line to $MOBARM_BENCH_JSON (or bench_results.jsonl).
class JsonLog {
 public:
  explicit JsonLog(std::string bench) : bench_(std::move(bench)) {
#ifdef MOBARM_BENCH_FLAGS
    if (const std::string flags = MOBARM_BENCH_FLAGS; !flags.empty()) bench_ += " [" + flags + "]";
#endif
  }
  void add(const std::string& name, const Distribution& d, const std::string& unit, double ratio = -1,
           const std::string& ratio_to = "") {
    const char* env = std::getenv("MOBARM_BENCH_JSON");
    std::ofstream out(env ? env : "bench_results.jsonl", std::ios::app);
    char line[640];
    std::snprintf(line, sizeof line,
                  "{\"bench\": \"%s\", \"name\": \"%s\", \"unit\": \"%s\", \"median\": %.6g, \"p99\": %.6g, "
                  "\"max\": %.6g, \"min\": %.6g, \"samples\": %zu, \"ratio\": %.6g, \"ratio_to\": \"%s\"}\n",
                  bench_.c_str(), name.c_str(), unit.c_str(), d.median, d.p99, d.max, d.min, d.samples, ratio,
                  ratio_to.c_str());
    out << line;
    std::printf("%-58s median %10.2f  p99 %10.2f  max %10.2f %s", name.c_str(), d.median, d.p99, d.max, unit.c_str());
    if (ratio >= 0) std::printf("   ratio %.3f x %s", ratio, ratio_to.c_str());
    std::printf("\n");
  }

 private:
  std::string bench_;
};

}  // namespace mobarm::bench
