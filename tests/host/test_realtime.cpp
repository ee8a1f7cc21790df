// SPDX-License-Identifier: BSD-3-Clause
// The real-time pacer's bookkeeping (host/realtime.hpp): the lateness histogram's quantiles
// against exact order statistics, and the pacer's deadlines, misses and skips on a loop that
// overruns on purpose.  Durations here are lower bounds the pacer guarantees (it never runs a
// period early), never upper bounds a loaded machine could break.
#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <random>
#include <thread>
#include <vector>

#include "mobarm/host/realtime.hpp"
#include "support/tolerances.hpp"

using mobarm::test::kFewRoundings;

using mobarm::host::LatenessHistogram;
using mobarm::host::OverrunPolicy;
using mobarm::host::Pacer;
using mobarm::host::RealtimeOptions;

TEST_CASE("realtime: the histogram's quantiles are the exact ones within a bin (3.7 %)", "[realtime]") {
  std::mt19937_64 rng(3);
  std::lognormal_distribution<double> lateness(std::log(20e-6), 1.0);
  LatenessHistogram h;
  std::vector<double> values;
  for (int i = 0; i < 100'000; ++i) {
    const double v = lateness(rng);
    values.push_back(v);
    h.add(v);
  }
  std::sort(values.begin(), values.end());
  const double bin = std::pow(10.0, 1.0 / LatenessHistogram::kPerDecade);
  for (double q : {0.5, 0.99, 0.999}) {
    const double exact = values[static_cast<std::size_t>(std::ceil(q * static_cast<double>(values.size()))) - 1];
    CHECK(h.quantile(q) >= exact);
    CHECK(h.quantile(q) <= exact * bin * (1 + 1e-12));
  }
  CHECK(h.max() == values.back());
  CHECK(h.quantile(1.0) == values.back());
  CHECK(h.total() == 100'000);
  LatenessHistogram empty;
  CHECK(empty.quantile(0.5) == 0.0);
  empty.add(-1e-3);  // early counts as on time
  CHECK(empty.quantile(0.5) <= 1e-9);
}

TEST_CASE("realtime: a stall of 50 ms is caught up (every deadline kept) or skipped (deadlines dropped)",
          "[realtime]") {
  for (const auto policy : {OverrunPolicy::kCatchUp, OverrunPolicy::kSkip}) {
    RealtimeOptions o;
    o.period_s = 1e-3;
    o.overrun = policy;
    Pacer pacer(o);
    pacer.start();
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < 200; ++k) {
      if (k == 20) std::this_thread::sleep_for(std::chrono::milliseconds(50));
      pacer.wait();
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const auto s = pacer.stats();
    CHECK(s.periods == 200);
    CHECK(s.simulated_s == Approx(0.2));
    CHECK(s.longest_overrun_s >= 0.049);
    CHECK(s.lateness_max_s >= 0.049);
    CHECK(s.lateness_p50_s <= s.lateness_p99_s);
    CHECK(s.lateness_p99_s <= s.lateness_p999_s);
    CHECK(s.lateness_p999_s <= s.lateness_max_s);
    if (policy == OverrunPolicy::kCatchUp) {
      CHECK(s.skipped == 0);
      CHECK(s.misses >= 40);      // the stalled period and the ones run back to back after it
      CHECK(wall >= 0.2 - 1e-3);  // 200 deadlines of 1 ms, none early
    } else {
      CHECK(s.skipped >= 48);  // the deadlines the stall passed
      CHECK(s.misses >= 1);
      CHECK(wall >= 0.2 + 0.048);  // the skipped deadlines are not made up
      CHECK(s.real_time_factor < 1.0);
    }
  }
}

namespace {
// A clock the test moves: compute advances it by what the test says, a sleep ends at its deadline
// plus a wake-up latency the test says.
struct ScriptedClock {
  std::int64_t* now;
  const std::int64_t* wake_latency;
  [[nodiscard]] std::int64_t now_ns() const noexcept { return *now; }
  void sleep_until_ns(std::int64_t deadline) const noexcept { *now = std::max(*now, deadline) + *wake_latency; }
};
}  // namespace

TEST_CASE("realtime: on an injected clock the statistics are the model's, exactly", "[realtime]") {
  std::mt19937_64 rng(36);
  constexpr std::int64_t kPeriod = 1'000'000;  // 1 ms
  for (const auto policy : {OverrunPolicy::kCatchUp, OverrunPolicy::kSkip}) {
    std::int64_t now = 5'000'000'000, latency = 0;
    RealtimeOptions o;
    o.period_s = 1e-3;
    o.overrun = policy;
    mobarm::host::BasicPacer<ScriptedClock> pacer(o, ScriptedClock{&now, &latency});
    pacer.start();
    const std::int64_t start = now;
    // The model: the same deadlines, kept by hand.
    std::int64_t deadline = start + kPeriod, misses = 0, skipped = 0, longest = 0;
    std::vector<double> lateness;
    std::uniform_int_distribution<std::int64_t> compute(100'000, 900'000), wake(0, 80'000);
    for (int k = 0; k < 20'000; ++k) {
      // Mostly on time; every 500th period overruns by up to 4.5 periods.
      now += k % 500 == 250 ? 1'500'000 + compute(rng) * 4 : compute(rng);
      latency = wake(rng);
      if (now > deadline) {
        ++misses;
        const std::int64_t over = now - deadline;
        longest = std::max(longest, over);
        lateness.push_back(double(over) * 1e-9);
        if (policy == OverrunPolicy::kSkip) {
          skipped += over / kPeriod;
          deadline += (over / kPeriod + 1) * kPeriod;
        } else {
          deadline += kPeriod;
        }
        pacer.wait();
        continue;
      }
      lateness.push_back(double(latency) * 1e-9);
      deadline += kPeriod;
      pacer.wait();
    }
    const auto st = pacer.stats();
    CHECK(st.periods == 20'000);
    CHECK(st.misses == misses);
    CHECK(st.skipped == skipped);
    CHECK(st.longest_overrun_s == double(longest) * 1e-9);
    std::sort(lateness.begin(), lateness.end());
    CHECK(st.lateness_max_s == lateness.back());
    const double bin = std::pow(10.0, 1.0 / LatenessHistogram::kPerDecade);
    for (const auto& [q, got] : {std::pair{0.5, st.lateness_p50_s}, std::pair{0.99, st.lateness_p99_s},
                                 std::pair{0.999, st.lateness_p999_s}}) {
      const double exact = lateness[static_cast<std::size_t>(std::ceil(q * double(lateness.size()))) - 1];
      CHECK(got >= exact);
      CHECK(got <= std::max(exact * bin * (1 + 1e-12), 1e-9));
    }
    CHECK(st.wall_s == Approx(double(now - start) * 1e-9).epsilon(kFewRoundings));
    CHECK(st.simulated_s == Approx(20.0).epsilon(kFewRoundings));
    CHECK(st.real_time_factor == Approx(st.simulated_s / st.wall_s).epsilon(kFewRoundings));
    CHECK(misses > 40);
    if (policy == OverrunPolicy::kSkip) {
      CHECK(skipped > 40);
      CHECK(st.real_time_factor < 1.0);
    } else {
      CHECK(skipped == 0);
    }
  }
}

// Memory locking is left to the Python suite: under a sanitizer, mlockall would try to lock the
// shadow memory's terabytes of reservations.
TEST_CASE("realtime: prepare() grants or reports each request", "[realtime]") {
  RealtimeOptions o;
  o.priority = 5;
  o.cpu = 0;
  Pacer pacer(o);
  const auto s = pacer.prepare();
  CHECK((s.fifo || s.refused.find("SCHED_FIFO") != std::string::npos));
  CHECK((s.pinned || s.refused.find("CPU affinity") != std::string::npos));
  CHECK(s.slack_set);
  pacer.release(s);
}
