// SPDX-License-Identifier: BSD-3-Clause
// A controller board on the host: the float controller behind the link's controller end
// (examples/hil_board.hpp), over a serial port or a pseudo-terminal given by its path, in raw mode.
// `mobarm hil SCENARIO --port PATH` is the simulator at the other end.  It answers until the line
// ends (the other side closed it), then prints what its receiver counted.
//
//   hil_controller [--short-drive] PATH
#include <cerrno>
#include <cstdio>
#include <cstring>

#include <fcntl.h>
#include <unistd.h>

#include "hil_board.hpp"
#include "mobarm/host/hil_lines.hpp"

namespace {
board_link::Board g_board;
}

int main(int argc, char** argv) {
  bool short_drive = false;
  const char* path = nullptr;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--short-drive") == 0)
      short_drive = true;
    else
      path = argv[i];
  }
  if (path == nullptr) {
    std::fprintf(stderr, "usage: hil_controller [--short-drive] PATH\n");
    return 2;
  }
  char message[192];
  if (!board_link::start(g_board, short_drive, message, sizeof message)) {
    std::fprintf(stderr, "hil_controller: scenario refused: %s\n", message);
    return 1;
  }
  const int fd = ::open(path, O_RDWR | O_NOCTTY);
  if (fd < 0) {
    std::fprintf(stderr, "hil_controller: %s: %s\n", path, std::strerror(errno));
    return 1;
  }
  mobarm::host::make_raw(fd);
  mobarm::host::FdLine line(fd);
  std::uint8_t buffer[512];
  for (bool open = true; open;) {
    const auto n = line.read(buffer, sizeof buffer, 1'000'000'000);
    open = n >= 0;
    for (std::ptrdiff_t i = 0; i < n && open; ++i) open = g_board.link->push(buffer[i], line);
  }
  const auto& c = g_board.link->counters();
  std::fprintf(stderr,
               "hil_controller: %llu steps, %llu answers sent again; received %llu, dropped: corrupted %llu, "
               "truncated %llu, oversized %llu, malformed %llu, duplicated %llu, missing %llu\n",
               static_cast<unsigned long long>(g_board.link->steps()),
               static_cast<unsigned long long>(g_board.link->resent()), static_cast<unsigned long long>(c.accepted),
               static_cast<unsigned long long>(c.corrupted), static_cast<unsigned long long>(c.truncated),
               static_cast<unsigned long long>(c.oversized), static_cast<unsigned long long>(c.malformed),
               static_cast<unsigned long long>(c.duplicated), static_cast<unsigned long long>(c.missing));
  ::close(fd);
  return 0;
}
