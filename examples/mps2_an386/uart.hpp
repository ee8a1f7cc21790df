// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// UART0 of the emulated board (QEMU mps2-an386: an Arm CMSDK APB UART at 0x40004000, the first
// `-serial` of the command line): a byte is read when the receive buffer holds one, written when
// the transmit buffer is free.  The port the link's controller end writes through.
//
// wait() sleeps in WFI until a byte arrives: its receive interrupt (IRQ 0) is enabled but masked
// (PRIMASK), so it wakes the core without a handler.  A core polling the UART's registers instead
// keeps QEMU's I/O thread from delivering the next byte most of the time (every register access
// takes its global lock): the link ran at a few hundred frames per second that way.
#include <cstddef>
#include <cstdint>

namespace board {

class Uart {
 public:
  /// Enables the transmitter and the receiver at a divider of 16 (the smallest the UART takes;
  /// QEMU moves bytes as fast as its character device does, whatever the rate).
  Uart() noexcept {
    reg(kBaudDiv) = 16;
    reg(kCtrl) = kTxEnable | kRxEnable | kRxInterrupt;
    __asm__ volatile("cpsid i" ::: "memory");
    nvic(kNvicIser) = 1u << kRxIrq;
  }
  /// Sleeps until a byte is waiting.
  void wait() noexcept {
    while (!(reg(kState) & kRxFull)) {
      __asm__ volatile("wfi" ::: "memory");
      reg(kIntClear) = kRxInterruptBit;
      nvic(kNvicIcpr) = 1u << kRxIrq;
    }
  }
  /// The next received byte into `byte`; false when none is waiting.
  bool read(std::uint8_t& byte) noexcept {
    if (!(reg(kState) & kRxFull)) return false;
    byte = static_cast<std::uint8_t>(reg(kData));
    return true;
  }
  /// Writes `data[0, n)`, waiting for room byte by byte; a UART never fails.
  bool write(const std::uint8_t* data, std::size_t n) noexcept {
    for (std::size_t i = 0; i < n; ++i) {
      while (reg(kState) & kTxFull) {
      }
      reg(kData) = data[i];
    }
    return true;
  }

 private:
  static constexpr std::uintptr_t kBase = 0x40004000u;
  static constexpr std::uintptr_t kData = 0x00, kState = 0x04, kCtrl = 0x08, kIntClear = 0x0C, kBaudDiv = 0x10;
  static constexpr std::uint32_t kTxFull = 1u << 0, kRxFull = 1u << 1;
  static constexpr std::uint32_t kTxEnable = 1u << 0, kRxEnable = 1u << 1, kRxInterrupt = 1u << 3;
  static constexpr std::uint32_t kRxInterruptBit = 1u << 1;  // INTSTATUS / INTCLEAR
  static constexpr std::uint32_t kRxIrq = 0;                 // UART0 receive on mps2-an385/an386
  static constexpr std::uintptr_t kNvicIser = 0xE000E100u, kNvicIcpr = 0xE000E280u;
  static volatile std::uint32_t& reg(std::uintptr_t offset) noexcept {
    return *reinterpret_cast<volatile std::uint32_t*>(kBase + offset);
  }
  static volatile std::uint32_t& nvic(std::uintptr_t address) noexcept {
    return *reinterpret_cast<volatile std::uint32_t*>(address);
  }
};

}  // namespace board
