// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Consistent Overhead Byte Stuffing (Cheshire and Baker, IEEE/ACM Trans. Networking 7(2), 1999):
// a frame's bytes recoded so that none is zero, at most one byte longer per 254, so that a zero
// byte on the line marks every frame's end and a receiver that starts mid-stream, or loses bytes,
// finds the next frame at the next zero.  Firmware-safe: noexcept, no allocation, caller's buffers.
#include <cstddef>
#include <cstdint>

namespace mobarm::hil {

/// The longest encoding of `n` bytes (without the delimiter).
[[nodiscard]] constexpr std::size_t cobs_encoded_size(std::size_t n) noexcept { return n + n / 254 + 1; }

/// Encodes `in[0, n)` into `out` (at least cobs_encoded_size(n) bytes); returns the bytes written.
/// No zero byte is written; the caller appends the delimiter.
constexpr std::size_t cobs_encode(const std::uint8_t* in, std::size_t n, std::uint8_t* out) noexcept {
  std::size_t code_at = 0, w = 1;
  std::uint8_t code = 1;
  for (std::size_t i = 0; i < n; ++i) {
    if (in[i] == 0) {
      out[code_at] = code;
      code_at = w++;
      code = 1;
      continue;
    }
    out[w++] = in[i];
    if (++code == 0xFF) {
      out[code_at] = code;
      code_at = w++;
      code = 1;
    }
  }
  out[code_at] = code;
  return w;
}

/// Decodes `in[0, n)` (one frame, the delimiter excluded) into `out` (room for `capacity` bytes).
/// Returns the bytes decoded, or -1 when the input is no COBS encoding (a zero byte, or a code
/// reaching past the end) or decodes to more than `capacity` bytes.
constexpr std::ptrdiff_t cobs_decode(const std::uint8_t* in, std::size_t n, std::uint8_t* out,
                                     std::size_t capacity) noexcept {
  std::size_t r = 0, w = 0;
  while (r < n) {
    const std::uint8_t code = in[r++];
    if (code == 0 || r + code - 1 > n) return -1;
    for (std::uint8_t k = 1; k < code; ++k) {
      if (in[r] == 0 || w == capacity) return -1;
      out[w++] = in[r++];
    }
    // A code below 0xFF stands for a zero after its run, except at the very end.
    if (code != 0xFF && r < n) {
      if (w == capacity) return -1;
      out[w++] = 0;
    }
  }
  return static_cast<std::ptrdiff_t>(w);
}

}  // namespace mobarm::hil
