// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// CRC-32 (IEEE 802.3: reflected polynomial 0xEDB88320, initial and final XOR 0xFFFFFFFF; the check
// value of "123456789" is 0xCBF43926).  Over frames as short as the link's, it detects every error
// of up to three bits and every burst of up to 32, and misses any other with probability 2^-32.
// The table is built at compile time (1 KiB of flash on the target); noexcept, no allocation.
#include <array>
#include <cstddef>
#include <cstdint>

namespace mobarm::hil {

namespace detail {
inline constexpr std::array<std::uint32_t, 256> kCrc32Table = [] {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[i] = c;
  }
  return t;
}();
}  // namespace detail

/// The CRC-32 of `data[0, n)`.
[[nodiscard]] constexpr std::uint32_t crc32(const std::uint8_t* data, std::size_t n) noexcept {
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < n; ++i) c = detail::kCrc32Table[(c ^ data[i]) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

}  // namespace mobarm::hil
