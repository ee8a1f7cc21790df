// SPDX-License-Identifier: BSD-3-Clause
// Reset for the emulated Cortex-M4F board (QEMU mps2-an386): the vector table, the FPU switched on
// before any float instruction, .data copied and .bss zeroed, the stack painted (board.hpp),
// newlib's semihosted stdio set up,
// static constructors run, then main() and a semihosted exit with its status.
#include <cstdint>
#include <cstdlib>

#include "board.hpp"

extern "C" {
extern std::uint32_t __etext, __data_start__, __data_end__, __bss_start__, __bss_end__;
void __libc_init_array();
void initialise_monitor_handles();
void Reset_Handler();
// __libc_init_array calls these; there is no crti/crtn with -nostartfiles.
void _init() {}
void _fini() {}
}
int main();

namespace {
[[noreturn]] void fault_handler() {
  for (;;) {
  }
}
using Vector = void (*)();
}  // namespace

// Initial stack pointer, reset, then NMI, HardFault, MemManage, BusFault, UsageFault.
__attribute__((section(".isr_vector"), used)) const Vector g_vectors[7] = {
    reinterpret_cast<Vector>(&__StackTop),
    Reset_Handler,
    fault_handler,
    fault_handler,
    fault_handler,
    fault_handler,
    fault_handler,
};

extern "C" void Reset_Handler() {
  // CPACR: full access to CP10 and CP11 (the single-precision FPU).
  *reinterpret_cast<volatile std::uint32_t*>(0xE000ED88u) |= (0xFu << 20);
  __asm__ volatile("dsb\n isb");
  const std::uint32_t* from = &__etext;
  for (std::uint32_t* to = &__data_start__; to < &__data_end__;) *to++ = *from++;
  for (std::uint32_t* p = &__bss_start__; p < &__bss_end__;) *p++ = 0;
  board::paint_stack();
  initialise_monitor_handles();
  __libc_init_array();
  std::exit(main());
}
