// SPDX-License-Identifier: BSD-3-Clause
// host::parallel_for, the one thread pool: every item exactly once whatever the thread count, a
// stop request honoured between items, the first exception rethrown to the caller, and the
// calling thread answering a stop while another worker is still busy.
#include <catch2/catch.hpp>

#include <atomic>
#include <chrono>
#include <stdexcept>
#include <thread>
#include <vector>

#include "mobarm/host/parallel.hpp"

using mobarm::host::parallel_for;
using mobarm::host::worker_count;

TEST_CASE("parallel_for runs every item exactly once on any number of threads", "[host][parallel]") {
  for (unsigned threads : {0u, 1u, 2u, 3u, 8u, 64u}) {
    for (std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{7}, std::size_t{1000}}) {
      std::vector<std::atomic<int>> hits(n);
      std::atomic<unsigned> highest_worker{0};
      parallel_for(n, 1, threads, [&](std::size_t k, unsigned w) {
        ++hits[k];
        unsigned seen = highest_worker.load();
        while (w > seen && !highest_worker.compare_exchange_weak(seen, w)) {
        }
      });
      for (std::size_t k = 0; k < n; ++k) REQUIRE(hits[k] == 1);
      CHECK(highest_worker < worker_count(n, 1, threads));
    }
  }
}

TEST_CASE("worker_count: at most one thread per grain items and per item, at least one", "[host][parallel]") {
  CHECK(worker_count(0, 1, 4) == 1);
  CHECK(worker_count(3, 1, 4) == 3);
  CHECK(worker_count(100, 8, 4) == 4);
  CHECK(worker_count(20, 8, 16) == 3);
  CHECK(worker_count(20, 0, 16) == 16);  // grain 0 is taken as 1
  CHECK(worker_count(5, 1, 1) == 1);
  CHECK(worker_count(1'000'000, 1, 0) == std::max(1u, std::thread::hardware_concurrency()));
}

TEST_CASE("parallel_for starts no item once halt says stop", "[host][parallel]") {
  std::atomic<int> done{0};
  parallel_for(
      1000, 1, 2, [&](unsigned) { return done.load() >= 10; }, [&](std::size_t, unsigned) { ++done; });
  // Each worker may have been inside one item when the tenth finished.
  CHECK(done >= 10);
  CHECK(done <= 12);
}

TEST_CASE("parallel_for rethrows the first exception and starts nothing after it", "[host][parallel]") {
  // One worker: the order is the items' order, so exactly items 0 .. 5 ran.
  std::atomic<int> started{0};
  const auto one = [&](std::size_t k, unsigned) {
    ++started;
    if (k == 5) throw std::runtime_error("item 5 failed");
  };
  CHECK_THROWS_WITH(parallel_for(1000, 1, 1, one), "item 5 failed");
  CHECK(started == 6);
  // Two workers: the exception still reaches the caller, whichever thread threw it.
  CHECK_THROWS_WITH(parallel_for(1000, 1, 2, one), "item 5 failed");
}

TEST_CASE("parallel_for: the calling thread answers a stop while another worker is busy", "[host][parallel]") {
  // Worker 1 takes a long item and polls the stop flag itself; the calling thread (worker 0) is out
  // of items at once and must keep asking halt(0), which is what sets the flag here.
  std::atomic<bool> stop{false};
  std::atomic<int> asked_by_caller{0};
  std::atomic<bool> long_item_started{false};
  const auto halt = [&](unsigned w) {
    if (w == 0 && long_item_started) {
      ++asked_by_caller;
      if (asked_by_caller >= 3) stop = true;
    }
    return stop.load();
  };
  parallel_for(2, 1, 2, halt, [&](std::size_t k, unsigned w) {
    if (w == 0) {
      // Let the other worker take the long item first.
      while (!long_item_started) std::this_thread::yield();
      return;
    }
    long_item_started = true;
    (void)k;
    while (!stop) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  });
  CHECK(stop);
  CHECK(asked_by_caller >= 3);
}
