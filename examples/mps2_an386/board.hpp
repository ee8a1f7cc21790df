// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// What the emulated board's start-up code and the program share.
#include <cstdint>

extern "C" std::uint32_t __StackLimit, __StackTop;

namespace board {

/// The start-up code fills the stack with this before main(); the words still holding it were
/// never written.
inline constexpr std::uint32_t kStackPaint = 0xA5A5A5A5u;

// Addresses as integers: the stack is not an object the compiler knows, so no pointer arithmetic
// across it may be optimised on the assumption that it is.
inline std::uintptr_t address(const void* p) { return reinterpret_cast<std::uintptr_t>(p); }
inline volatile std::uint32_t& word_at(std::uintptr_t a) { return *reinterpret_cast<volatile std::uint32_t*>(a); }
inline std::uintptr_t stack_pointer() {
  std::uintptr_t sp;
  __asm__ volatile("mov %0, sp" : "=r"(sp));
  return sp;
}

/// Paints the free stack below the caller's frame.
inline void paint_stack() {
  const std::uintptr_t sp = stack_pointer();
  for (std::uintptr_t a = address(&__StackLimit); a + 64 < sp; a += 4) word_at(a) = kStackPaint;
}
/// Bytes of stack ever written since the last paint.
inline std::uint32_t stack_used() {
  std::uintptr_t a = address(&__StackLimit);
  while (a < address(&__StackTop) && word_at(a) == kStackPaint) a += 4;
  return static_cast<std::uint32_t>(address(&__StackTop) - a);
}

}  // namespace board
