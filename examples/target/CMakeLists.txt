# SPDX-License-Identifier: BSD-3-Clause
# The programs built for the Cortex-M4F (preset cortex-m4f: cmake/toolchains/cortex-m4f.cmake):
# float, no exceptions, no RTTI, Eigen forbidden to allocate; the host builds of the same sources
# are examples/CMakeLists.txt's.  Every program lands in the build folder's top (the ELF files
# examples/firmware_report.py, examples/hil_emulated.py and the tests run under QEMU), the sizes in
# its size.txt.
set(EXAMPLES ${PROJECT_SOURCE_DIR}/examples)
# -O2 over the preset's -Os: a 10 kHz step is worth a few KB of flash (what it saves and costs,
# and -O3 beside it: docs/guide/firmware.md).
set(TARGET_OPTIMISATION -O2)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

# The firmware loop (examples/firmware_loop.cpp, newlib-nano's system calls stubbed), and the
# closed-loop step and the link's controller end compiled alone, for their sizes.
add_executable(firmware_loop_m4f ${EXAMPLES}/firmware_loop.cpp)
add_library(firmware_step OBJECT ${EXAMPLES}/firmware_step.cpp)
add_library(firmware_link OBJECT ${EXAMPLES}/firmware_link.cpp)
foreach(t firmware_loop_m4f firmware_step firmware_link)
  target_link_libraries(${t} PRIVATE mobarm mobarm_own_options)
  target_compile_options(${t} PRIVATE ${TARGET_OPTIMISATION} -Wno-psabi)
  target_compile_definitions(${t} PRIVATE EIGEN_NO_MALLOC NDEBUG)
endforeach()
set_target_properties(firmware_loop_m4f PROPERTIES SUFFIX .elf)
target_link_options(firmware_loop_m4f PRIVATE --specs=nosys.specs)
# The emulated board's programs (QEMU mps2-an386, semihosted start-up): the paper scenario as
# built and with fused multiply-add contraction off (to tell its effect from the maths
# library's), and the controller board speaking the link protocol (examples/firmware_hil.cpp).
foreach(t firmware_emulated firmware_emulated_nofma firmware_hil)
  set(_source ${EXAMPLES}/firmware_emulated.cpp)
  if(t STREQUAL "firmware_hil")
    set(_source ${EXAMPLES}/firmware_hil.cpp)
  endif()
  add_executable(${t} ${_source} ${EXAMPLES}/mps2_an386/startup.cpp)
  target_include_directories(${t} PRIVATE ${EXAMPLES})
  target_link_libraries(${t} PRIVATE mobarm mobarm_own_options)
  target_compile_options(${t} PRIVATE ${TARGET_OPTIMISATION} -Wno-psabi)
  target_compile_definitions(${t} PRIVATE EIGEN_NO_MALLOC NDEBUG)
  target_link_options(${t} PRIVATE -nostartfiles --specs=rdimon.specs
    -T${EXAMPLES}/mps2_an386/mps2_an386.ld -Wl,--wrap=malloc)
  set_target_properties(${t} PROPERTIES SUFFIX .elf
    LINK_DEPENDS ${EXAMPLES}/mps2_an386/mps2_an386.ld)
endforeach()
target_compile_options(firmware_emulated_nofma PRIVATE -ffp-contract=off)
# The reset handler calls main(), which ISO C++ reserves to the implementation: it is the implementation here.
set_source_files_properties(${EXAMPLES}/mps2_an386/startup.cpp PROPERTIES COMPILE_OPTIONS -Wno-pedantic)
# The sizes, rewritten whenever one of the three changes.
add_custom_command(OUTPUT ${PROJECT_BINARY_DIR}/size.txt
  COMMAND arm-none-eabi-size $<TARGET_FILE:firmware_loop_m4f> $<TARGET_OBJECTS:firmware_step>
          $<TARGET_OBJECTS:firmware_link> > ${PROJECT_BINARY_DIR}/size.txt
  DEPENDS firmware_loop_m4f $<TARGET_OBJECTS:firmware_step> $<TARGET_OBJECTS:firmware_link>
  COMMAND_EXPAND_LISTS VERBATIM)
add_custom_target(firmware_sizes ALL DEPENDS ${PROJECT_BINARY_DIR}/size.txt)
