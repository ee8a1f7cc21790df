// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Pacing a fixed-step loop to the wall clock (host only, POSIX): absolute deadlines every
// `period_ticks` ticks of dt on CLOCK_MONOTONIC (clock_nanosleep with TIMER_ABSTIME, so that
// sleeping never accumulates drift), the timer slack lowered, and, where the process is allowed
// to, SCHED_FIFO, locked memory and a pinned CPU; what was granted and what was refused (with its
// errno) is reported, never silently assumed.
//
//   Pacer pacer(options);  pacer.prepare();  pacer.start();
//   for each tick: step(); if (tick is a period's last) pacer.wait();
//
// Lateness of a period: how far past its deadline the loop was when it reached the deadline's
// wait (its compute overran) or when the sleep returned (wake-up latency); its distribution is kept
// in a fixed histogram (no allocation while running) with the exact maximum.  A deadline missed is
// a period whose compute ended after its deadline.  Overrun policy: kCatchUp keeps every deadline
// (after an overrun the loop runs its late periods back to back until it is on time again: the
// simulated time stays locked to the wall clock); kSkip drops the deadlines already past (the
// loop resumes one period after now: simulated time falls behind by the skipped periods, which
// are counted).
#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

#include <sched.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <time.h>

namespace mobarm::host {

/// What to do after a period's compute ran past its deadline (see the file's header): keep every
/// deadline (kCatchUp) or drop those already past (kSkip).
enum class OverrunPolicy : std::uint8_t { kCatchUp, kSkip };

/// The policies' names, in the enum's order (the Python and CLI spelling).
inline constexpr std::array<std::string_view, 2> kOverrunNames{"catch_up", "skip"};

/// How a loop is paced.
struct RealtimeOptions {
  double period_s = 1e-4;                           ///< the pacing period: a whole number of ticks of dt [s]
  OverrunPolicy overrun = OverrunPolicy::kCatchUp;  ///< after an overrun
  int priority = 0;                                 ///< SCHED_FIFO priority to ask for (1..99); 0: stay SCHED_OTHER
  bool lock_memory = false;  ///< mlockall(MCL_CURRENT | MCL_FUTURE): no page faults while running
  int cpu = -1;              ///< pin to this CPU; -1: leave the affinity alone
  long timer_slack_ns = 1;   ///< prctl(PR_SET_TIMERSLACK): how late the kernel may wake the loop
};

/// What the process was granted: each request and, when refused, the errno text.
struct RealtimeSetup {
  bool fifo = false;           ///< SCHED_FIFO in force
  bool memory_locked = false;  ///< mlockall succeeded
  bool pinned = false;         ///< the affinity set
  bool slack_set = false;      ///< the timer slack set
  std::string refused;         ///< "; "-separated: what was asked and refused, and why
};

/// Lateness statistics of a paced run so far.
struct RealtimeStats {
  std::int64_t periods = 0;      ///< deadlines reached
  std::int64_t misses = 0;       ///< periods whose compute ended after their deadline
  std::int64_t skipped = 0;      ///< deadlines dropped (kSkip)
  double lateness_p50_s = 0;     ///< median lateness [s]
  double lateness_p99_s = 0;     ///< 99th percentile [s]
  double lateness_p999_s = 0;    ///< 99.9th percentile [s]
  double lateness_max_s = 0;     ///< the largest [s]
  double longest_overrun_s = 0;  ///< the longest compute past its deadline [s]
  double wall_s = 0;             ///< wall time since start() [s]
  double simulated_s = 0;        ///< periods x period [s]
  double real_time_factor = 0;   ///< simulated / wall time
};

/// A histogram of lateness: 1 ns to 100 s, 64 bins per decade (3.7 % wide), the rest in the first
/// or last bin; percentiles are the upper edge of their bin, the maximum exact.
class LatenessHistogram {
 public:
  /// Bins per decade.
  static constexpr int kPerDecade = 64;
  /// Decades from 1 ns.
  static constexpr int kDecades = 11;
  /// Bins.
  static constexpr int kBins = kPerDecade * kDecades;

  /// Adds one lateness [s] (negative or zero counts in the first bin).
  void add(double seconds) noexcept {
    const double ns = seconds * 1e9;
    int bin = 0;
    if (ns > 1.0) bin = std::min(kBins - 1, static_cast<int>(std::log10(ns) * kPerDecade));
    ++counts_[static_cast<std::size_t>(bin)];
    ++total_;
    max_ = std::max(max_, seconds);
  }
  /// The q-quantile (0 < q <= 1) as its bin's upper edge [s], capped by the maximum; 0 when empty.
  [[nodiscard]] double quantile(double q) const noexcept {
    if (total_ == 0) return 0.0;
    const auto rank = static_cast<std::int64_t>(std::ceil(q * static_cast<double>(total_)));
    std::int64_t seen = 0;
    for (int b = 0; b < kBins; ++b) {
      seen += counts_[static_cast<std::size_t>(b)];
      if (seen >= rank) return std::min(max_, std::pow(10.0, static_cast<double>(b + 1) / kPerDecade) * 1e-9);
    }
    return max_;
  }
  /// The largest lateness added [s].
  [[nodiscard]] double max() const noexcept { return max_; }
  /// Lateness values added.
  [[nodiscard]] std::int64_t total() const noexcept { return total_; }

 private:
  std::array<std::int64_t, kBins> counts_{};
  std::int64_t total_ = 0;
  double max_ = 0.0;
};

/// The clock a pacer reads and sleeps on: CLOCK_MONOTONIC, slept on with absolute deadlines.  A
/// test gives the pacer a clock of its own (now_ns, sleep_until_ns) to check its bookkeeping
/// against times it chose.
struct MonotonicClock {
  /// Now [ns].
  [[nodiscard]] std::int64_t now_ns() const noexcept {
    timespec t{};
    clock_gettime(CLOCK_MONOTONIC, &t);
    return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
  }
  /// Sleeps until `deadline_ns` (absolute: no drift however long the call takes).
  void sleep_until_ns(std::int64_t deadline_ns) const noexcept {
    const timespec at{static_cast<time_t>(deadline_ns / 1'000'000'000), static_cast<long>(deadline_ns % 1'000'000'000)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &at, nullptr) == EINTR) {
    }
  }
};

/// Paces a loop to absolute deadlines on `Clock` (see the file's header).  wait() is noexcept and
/// does not allocate.
template <class Clock = MonotonicClock>
class BasicPacer {
 public:
  /// Takes the options (validated by the caller: period_s > 0 and finite) and the clock.
  explicit BasicPacer(const RealtimeOptions& options, Clock clock = Clock{}) noexcept
      : options_(options), period_ns_(static_cast<std::int64_t>(std::llround(options.period_s * 1e9))), clock_(clock) {}

  /// Asks for what the options ask for; returns what was granted.  Call before start(), from the
  /// thread that will run the loop.
  RealtimeSetup prepare() {
    RealtimeSetup s;
    auto refuse = [&](const char* what) {
      if (!s.refused.empty()) s.refused += "; ";
      s.refused += what;
      s.refused += ": ";
      s.refused += std::strerror(errno);
    };
    if (options_.timer_slack_ns > 0) {
      if (prctl(PR_SET_TIMERSLACK, static_cast<unsigned long>(options_.timer_slack_ns), 0, 0, 0) == 0)
        s.slack_set = true;
      else
        refuse("timer slack");
    }
    if (options_.lock_memory) {
      if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0)
        s.memory_locked = true;
      else
        refuse("mlockall");
    }
    if (options_.cpu >= 0) {
      cpu_set_t set;
      CPU_ZERO(&set);
      CPU_SET(options_.cpu, &set);
      if (sched_setaffinity(0, sizeof set, &set) == 0)
        s.pinned = true;
      else
        refuse("CPU affinity");
    }
    if (options_.priority > 0) {
      sched_param p{};
      p.sched_priority = options_.priority;
      if (sched_setscheduler(0, SCHED_FIFO, &p) == 0)
        s.fifo = true;
      else
        refuse("SCHED_FIFO");
    }
    return s;
  }

  /// Undoes what prepare() changed that outlives the loop: the scheduling policy and the locked
  /// memory (the affinity and slack are the thread's and harmless).
  void release(const RealtimeSetup& s) noexcept {
    if (s.fifo) {
      sched_param p{};
      sched_setscheduler(0, SCHED_OTHER, &p);
    }
    if (s.memory_locked) munlockall();
  }

  /// The clock starts: the first deadline is one period from now.
  void start() noexcept {
    start_ns_ = now_ns();
    deadline_ns_ = start_ns_ + period_ns_;
  }

  /// The end of a period's compute: records whether it overran, sleeps to its deadline (catching
  /// up or skipping per the policy) and records the lateness.
  void wait() noexcept {
    std::int64_t now = now_ns();
    ++periods_;
    if (now > deadline_ns_) {  // the compute ran past its deadline
      ++misses_;
      const std::int64_t over = now - deadline_ns_;
      longest_overrun_ns_ = std::max(longest_overrun_ns_, over);
      lateness_.add(static_cast<double>(over) * 1e-9);
      if (options_.overrun == OverrunPolicy::kSkip) {
        const std::int64_t behind = over / period_ns_;  // whole periods already past
        skipped_ += behind;
        deadline_ns_ += (behind + 1) * period_ns_;
      } else {
        deadline_ns_ += period_ns_;
      }
      return;
    }
    clock_.sleep_until_ns(deadline_ns_);
    now = now_ns();
    lateness_.add(static_cast<double>(std::max<std::int64_t>(0, now - deadline_ns_)) * 1e-9);
    deadline_ns_ += period_ns_;
  }

  /// The deadline the next wait() sleeps to [ns, CLOCK_MONOTONIC].
  [[nodiscard]] std::int64_t next_deadline_ns() const noexcept { return deadline_ns_; }

  /// The statistics so far.
  [[nodiscard]] RealtimeStats stats() const noexcept {
    RealtimeStats s;
    s.periods = periods_;
    s.misses = misses_;
    s.skipped = skipped_;
    s.lateness_p50_s = lateness_.quantile(0.5);
    s.lateness_p99_s = lateness_.quantile(0.99);
    s.lateness_p999_s = lateness_.quantile(0.999);
    s.lateness_max_s = lateness_.max();
    s.longest_overrun_s = static_cast<double>(longest_overrun_ns_) * 1e-9;
    s.wall_s = static_cast<double>(now_ns() - start_ns_) * 1e-9;
    s.simulated_s = static_cast<double>(periods_) * options_.period_s;
    s.real_time_factor = s.wall_s > 0 ? s.simulated_s / s.wall_s : 0.0;
    return s;
  }

 private:
  [[nodiscard]] std::int64_t now_ns() const noexcept { return clock_.now_ns(); }

  RealtimeOptions options_;
  std::int64_t period_ns_ = 0;
  Clock clock_;
  std::int64_t start_ns_ = 0;
  std::int64_t deadline_ns_ = 0;
  std::int64_t periods_ = 0;
  std::int64_t misses_ = 0;
  std::int64_t skipped_ = 0;
  std::int64_t longest_overrun_ns_ = 0;
  LatenessHistogram lateness_;
};

/// The pacer on the wall clock.
using Pacer = BasicPacer<>;

}  // namespace mobarm::host
