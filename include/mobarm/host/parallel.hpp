// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The one way work is spread over threads (host only): run batches, sweeps, task environments,
// the Python bindings' batched simulate and the verification's stages all call parallel_for.
//
// Items are taken one at a time from a shared counter, so a slow item never holds up a queue of
// others behind it and the order in which threads finish does not matter to any result (each item
// writes only its own outputs).  The calling thread is worker 0: it works like the others, then,
// out of items, keeps asking halt(0) every 10 ms until they are done.  An interruption that only
// the calling thread can see (Ctrl-C under Python, which is delivered to the main thread) is
// therefore never left waiting for a long item on another thread.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

namespace mobarm::host {

/// The workers for `n` items on `threads` threads (0: one per core), at most one per `grain`
/// items (grain 0 is taken as 1), at least one.
[[nodiscard]] inline unsigned worker_count(std::size_t n, std::size_t grain, unsigned threads) noexcept {
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  const std::size_t by_grain = (n + std::max<std::size_t>(grain, 1) - 1) / std::max<std::size_t>(grain, 1);
  return static_cast<unsigned>(
      std::max<std::size_t>(1, std::min<std::size_t>({threads ? threads : cores, by_grain, n})));
}

/// Runs `one(k, worker)` for every k in [0, n) on worker_count(n, grain, threads) threads.
/// `halt(worker)` is asked before each item (and by worker 0 every 10 ms once it is out of items);
/// once it returns true no further item starts on that worker, and items already running are
/// expected to ask it themselves if they are long.  The first exception an item throws stops every
/// worker from starting another and is rethrown here once all have returned.
template <class Halt, class One>
void parallel_for(std::size_t n, std::size_t grain, unsigned threads, Halt&& halt, One&& one) {
  const unsigned count = worker_count(n, grain, threads);
  std::atomic<std::size_t> next{0};
  std::atomic<unsigned> busy{count};
  std::atomic<bool> failed{false};
  std::exception_ptr failure;
  std::mutex guard;
  const auto work = [&](unsigned w) {
    try {
      for (std::size_t k = next++; k < n && !failed.load(std::memory_order_relaxed) && !halt(w); k = next++) one(k, w);
    } catch (...) {
      const std::lock_guard<std::mutex> lock(guard);
      if (!failure) failure = std::current_exception();
      failed = true;
    }
    --busy;
  };
  std::vector<std::thread> pool;
  pool.reserve(count - 1);
  for (unsigned t = 1; t < count; ++t) pool.emplace_back(work, t);
  work(0);
  while (busy.load() != 0 && !failed.load(std::memory_order_relaxed) && !halt(0))
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
}

/// parallel_for without a stop request.
template <class One>
void parallel_for(std::size_t n, std::size_t grain, unsigned threads, One&& one) {
  parallel_for(
      n, grain, threads, [](unsigned) noexcept { return false; }, std::forward<One>(one));
}

}  // namespace mobarm::host
