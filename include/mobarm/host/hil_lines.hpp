// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The lines a HilSimulator runs over (host/hil_simulator.hpp's HilLine):
//   FdLine        a file descriptor: a serial port, a pseudo-terminal, a socket (QEMU's chardev);
//                 poll() for the timeouts, EINTR retried, a hang-up or an I/O error is the line gone.
//   LoopbackLine  the controller in the same process, behind its own ControllerLink: every byte
//                 crosses the same encoder and reader as on a wire, so a run over it is the split
//                 loop without the line (what a board's run is compared with).
// Host only (POSIX).
#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include "mobarm/hil/controller_link.hpp"

namespace mobarm::host {

/// A file descriptor as a line (not owned).  Non-blocking while the line holds it (the flags are
/// restored after), so that a peer that stops reading cannot stall the plant: a frame that finds
/// no room within a second is the line failing.
class FdLine {
 public:
  /// Over `fd`.
  explicit FdLine(int fd) noexcept : fd_(fd), flags_(::fcntl(fd, F_GETFL)) {
    if (flags_ >= 0) ::fcntl(fd_, F_SETFL, flags_ | O_NONBLOCK);
  }
  ~FdLine() {
    if (flags_ >= 0) ::fcntl(fd_, F_SETFL, flags_);
  }
  FdLine(const FdLine&) = delete;
  FdLine& operator=(const FdLine&) = delete;

  /// Writes all of `data[0, n)`; false when the line failed or took none of it for a second.
  bool write(const std::uint8_t* data, std::size_t n) noexcept {
    while (n > 0) {
      const ssize_t w = ::write(fd_, data, n);
      if (w < 0) {
        if (errno == EINTR) continue;
        if (errno == EAGAIN) {
          pollfd p{fd_, POLLOUT, 0};
          int ready;
          do ready = ::poll(&p, 1, 1000);
          while (ready < 0 && errno == EINTR);
          if (ready <= 0 || (p.revents & (POLLERR | POLLHUP | POLLNVAL))) return false;
          continue;
        }
        return false;
      }
      data += w;
      n -= static_cast<std::size_t>(w);
    }
    return true;
  }

  /// Reads what arrives within `timeout_ns` (up to `n` bytes): the bytes read, 0 when none came,
  /// -1 when the line failed (hang-up, error, end of file).
  std::ptrdiff_t read(std::uint8_t* buffer, std::size_t n, std::int64_t timeout_ns) noexcept {
    pollfd p{fd_, POLLIN, 0};
    // poll() counts milliseconds; ppoll() takes the nanoseconds a 0.1 ms tick needs.
    const timespec t{static_cast<time_t>(timeout_ns / 1'000'000'000), static_cast<long>(timeout_ns % 1'000'000'000)};
    int ready;
    do ready = ::ppoll(&p, 1, &t, nullptr);
    while (ready < 0 && errno == EINTR);
    if (ready < 0) return -1;
    if (ready == 0) return 0;
    if (p.revents & POLLIN) {
      ssize_t r;
      do r = ::read(fd_, buffer, n);
      while (r < 0 && errno == EINTR);
      if (r > 0) return r;
      if (r < 0 && errno == EAGAIN) return 0;
      return -1;  // end of file, or an error (EIO: the other end of a pseudo-terminal closed)
    }
    return (p.revents & (POLLERR | POLLHUP | POLLNVAL)) ? -1 : 0;
  }

 private:
  int fd_;
  int flags_;
};

/// Puts a terminal in raw mode (no echo, no line editing, no translation of any byte), 8 data
/// bits; returns false when `fd` is no terminal or refuses.  A socket or a pipe needs none.
inline bool make_raw(int fd) noexcept {
  termios t{};
  if (tcgetattr(fd, &t) != 0) return false;
  cfmakeraw(&t);
  t.c_cc[VMIN] = 0;
  t.c_cc[VTIME] = 0;
  return tcsetattr(fd, TCSANOW, &t) == 0;
}

/// The controller in this process as a line (see the file's header).
template <class Controller>
class LoopbackLine {
 public:
  /// Around `controller`, whose tick is `tick_ns`.
  LoopbackLine(Controller& controller, std::uint32_t tick_ns) noexcept : link_(controller, tick_ns) {}

  /// Hands the bytes to the controller's link, which answers into the line's buffer.
  bool write(const std::uint8_t* data, std::size_t n) noexcept {
    for (std::size_t i = 0; i < n; ++i)
      if (!link_.push(data[i], back_)) return false;
    return true;
  }
  /// The controller's answers so far (never waits: nothing else can produce any).
  std::ptrdiff_t read(std::uint8_t* buffer, std::size_t n, std::int64_t /*timeout_ns*/) noexcept {
    return back_.take(buffer, n);
  }
  /// The controller's end.
  [[nodiscard]] const hil::ControllerLink<Controller>& controller_link() const noexcept { return link_; }

 private:
  struct Back {
    std::uint8_t bytes[4 * hil::kMaxFrameBytes];
    std::size_t begin = 0, end = 0;
    bool write(const std::uint8_t* data, std::size_t n) noexcept {
      if (begin == end) begin = end = 0;
      if (end + n > sizeof bytes) return false;
      std::memcpy(bytes + end, data, n);
      end += n;
      return true;
    }
    std::ptrdiff_t take(std::uint8_t* out, std::size_t n) noexcept {
      const std::size_t k = n < end - begin ? n : end - begin;
      std::memcpy(out, bytes + begin, k);
      begin += k;
      return static_cast<std::ptrdiff_t>(k);
    }
  };
  hil::ControllerLink<Controller> link_;
  Back back_;
};

}  // namespace mobarm::host
