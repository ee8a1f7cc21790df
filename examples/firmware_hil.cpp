// SPDX-License-Identifier: BSD-3-Clause
// The controller board on the emulated Cortex-M4F (QEMU mps2-an386): the float controller behind
// the link's controller end (examples/hil_board.hpp).  The plant is the simulator's, on the host,
// in double (`mobarm hil`, examples/hil_emulated.py).  Serves the link for ever.
//
// Its port, chosen on QEMU's semihosting command line (`-semihosting-config ...,arg=NAME,arg=...`):
//   (default)   UART0, which QEMU connects to a character device (`-serial pty`, `-serial
//               unix:PATH,server`): the board as it would be wired.  QEMU's UART model offers one
//               byte per turn of its I/O loop and the next only once the core has read it: about
//               30 us a byte on the machine the docs were measured on (docs/guide/hil.md).
//   --stdio     semihosting reads and writes on QEMU's standard input and output: the same frames
//               in bulk, a hundred times faster, for long lockstep runs.  The records are the
//               same whichever carries the bytes (tests/python/test_hil.py).
//   --short-drive  the 10 s drive through every mode instead of the paper scenario.
// Start-up messages go to QEMU's standard error.  No heap call once it serves (malloc is wrapped:
// a call then stops the core at a breakpoint).
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include <unistd.h>

#include "hil_board.hpp"
#include "mps2_an386/board.hpp"
#include "mps2_an386/uart.hpp"

namespace {
board_link::Board g_board;
bool g_serving = false;

/// Semihosting SYS_GET_CMDLINE: the command line QEMU was given with `arg=` (empty if none).
void command_line(char* buffer, int size) {
  struct {
    char* buffer;
    int size;
  } block{buffer, size};
  register int operation __asm__("r0") = 0x15;
  register void* argument __asm__("r1") = &block;
  __asm__ volatile("bkpt #0xab" : "+r"(operation) : "r"(argument) : "memory");
  if (operation != 0) buffer[0] = '\0';
}

bool has_word(const char* line, const char* word) {
  const std::size_t n = std::strlen(word);
  for (const char* p = std::strstr(line, word); p != nullptr; p = std::strstr(p + 1, word))
    if ((p == line || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return true;
  return false;
}

/// QEMU's standard streams through semihosting.
struct StdioPort {
  bool write(const std::uint8_t* data, std::size_t n) noexcept {
    return ::write(1, data, n) == static_cast<ssize_t>(n);
  }
};
}  // namespace

extern "C" void* __real_malloc(std::size_t);
extern "C" void* __wrap_malloc(std::size_t n) {
  if (g_serving) __asm__ volatile("bkpt #0");
  return __real_malloc(n);
}

int main() {
  char line[128];
  command_line(line, sizeof line);
  const bool short_drive = has_word(line, "--short-drive"), stdio = has_word(line, "--stdio");
  char message[192];
  if (!board_link::start(g_board, short_drive, message, sizeof message)) {
    std::fprintf(stderr, "firmware_hil: scenario refused: %s\n", message);
    return 1;
  }
  std::fprintf(stderr, "firmware_hil: %s scenario, serving the link on %s; stack at start-up %lu bytes\n",
               short_drive ? "the short drive" : "the paper", stdio ? "semihosted stdio" : "UART0",
               static_cast<unsigned long>(board::stack_used()));
  g_serving = true;
  if (stdio) {
    StdioPort port;
    std::uint8_t buffer[256];
    for (;;) {
      const ssize_t n = ::read(0, buffer, sizeof buffer);
      for (ssize_t i = 0; i < n; ++i) g_board.link->push(buffer[i], port);
    }
  }
  board::Uart uart;
  for (;;) {
    uart.wait();
    std::uint8_t byte;
    if (uart.read(byte)) g_board.link->push(byte, uart);
  }
}
