#!/usr/bin/env bash
# Cross-compiles examples/firmware_loop.cpp for a Cortex-M4F (float, no exceptions, no RTTI, no heap
# in Eigen) and prints arm-none-eabi-size.  Run by `make test`; nothing here needs the hardware.
set -euo pipefail
cd "$(dirname "$0")/.."
out=build/cortex-m4f
mkdir -p "$out"
flags=(-std=c++20 -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -Os -ffunction-sections
       -fdata-sections -fno-exceptions -fno-rtti -DEIGEN_NO_MALLOC -DNDEBUG -Iinclude -isystem /usr/include/eigen3
       -Wall -Wextra -Werror -Wno-psabi)
arm-none-eabi-g++ "${flags[@]}" -c examples/firmware_loop.cpp -o "$out/firmware_loop.o"
arm-none-eabi-g++ "${flags[@]}" --specs=nosys.specs --specs=nano.specs -Wl,--gc-sections \
  "$out/firmware_loop.o" -o "$out/firmware_loop.elf"
arm-none-eabi-size "$out/firmware_loop.o" "$out/firmware_loop.elf" | tee "$out/size.txt"
# The step itself, compiled alone, and its instruction count: a cycle estimate without hardware.
cat > "$out/step_only.cpp" <<'CPP'
#include "mobarm/robot/mobile_manipulator.hpp"
using Robot = mobarm::robot::MobileManipulator<float>;
const mobarm::robot::Signals<float>& step_once(Robot& robot) noexcept { return robot.step(); }
CPP
arm-none-eabi-g++ "${flags[@]}" -c "$out/step_only.cpp" -o "$out/step_only.o"
arm-none-eabi-objdump -d "$out/step_only.o" > "$out/step_only.asm"
echo "step_once: $(grep -cE '^\s+[0-9a-f]+:' "$out/step_only.asm") instructions in the object (code size, not a count per call)"
arm-none-eabi-size "$out/step_only.o" | tee -a "$out/size.txt"
