// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// A small, portable random generator for the host's episodes and samples: the same seed gives the
// same sequence on every platform and standard library (std::mt19937's distributions do not).

#include <array>
#include <cstdint>

namespace mobarm {

/// xoshiro256** (Blackman & Vigna), seeded through splitmix64: a fixed, portable sequence.
class Random {
 public:
  /// A generator seeded with `seed`.
  explicit Random(std::uint64_t seed = 0) noexcept { this->seed(seed); }
  /// Restarts the sequence from `seed` (splitmix64 fills the state).
  void seed(std::uint64_t seed) noexcept {
    for (auto& word : s_) {
      seed += 0x9e3779b97f4a7c15ULL;
      std::uint64_t z = seed;
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
      word = z ^ (z >> 31);
    }
  }
  /// The next 64 random bits.
  std::uint64_t next() noexcept {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9, t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) noexcept { return lo + (hi - lo) * double(next() >> 11) * 0x1.0p-53; }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }
  std::array<std::uint64_t, 4> s_{};
};

}  // namespace mobarm
