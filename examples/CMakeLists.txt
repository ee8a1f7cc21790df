# SPDX-License-Identifier: BSD-3-Clause
add_executable(quickstart quickstart.cpp)
target_link_libraries(quickstart PRIVATE mobarm::mobarm mobarm_own_options)
add_test(NAME example_quickstart COMMAND quickstart)
set_tests_properties(example_quickstart PROPERTIES LABELS "unit;example"
  PASS_REGULAR_EXPRESSION "after 1 s at 1 V: 2\\.568125")

# The README's quick start must be this file, verbatim, so it compiles as written.
add_test(NAME readme_quickstart_matches_example
  COMMAND ${CMAKE_COMMAND} -DREADME=${PROJECT_SOURCE_DIR}/README.md
          -DSNIPPET=${CMAKE_CURRENT_SOURCE_DIR}/quickstart.cpp
          -P ${CMAKE_CURRENT_SOURCE_DIR}/readme_contains.cmake)
set_tests_properties(readme_quickstart_matches_example PROPERTIES LABELS "unit;example")

# The firmware loop: float, no exceptions, no RTTI, Eigen forbidden to allocate.  NDEBUG is undone
# so that Eigen's EIGEN_NO_MALLOC check is live and any heap use would abort the run.
add_executable(firmware_loop firmware_loop.cpp)
target_link_libraries(firmware_loop PRIVATE mobarm::mobarm mobarm_own_options)
target_compile_options(firmware_loop PRIVATE -fno-exceptions -fno-rtti -UNDEBUG)
target_compile_definitions(firmware_loop PRIVATE EIGEN_NO_MALLOC)
add_test(NAME example_firmware_loop COMMAND firmware_loop)
set_tests_properties(example_firmware_loop PROPERTIES LABELS "unit;example;firmware"
  PASS_REGULAR_EXPRESSION "configuration rejected: arm_targets\\[0\\].*targets reached: 3, faults 0x0")

# The emulated firmware's program on the host, in float and in double: the references the
# Cortex-M4F run under QEMU is compared with (tests/python/test_firmware.py).
# Only the release build's are read (no ctest test runs them), so the sanitizer build skips them.
option(MOBARM_BUILD_FIRMWARE_TRACES "Build the host references of the emulated firmware (firmware_trace*)" ON)
if(MOBARM_BUILD_FIRMWARE_TRACES)
  add_executable(firmware_trace firmware_emulated.cpp)
  add_executable(firmware_trace_double firmware_emulated.cpp)
  target_compile_definitions(firmware_trace_double PRIVATE MOBARM_TRACE_SCALAR=double)
  foreach(t firmware_trace firmware_trace_double)
    target_link_libraries(${t} PRIVATE mobarm::mobarm mobarm_own_options)
    target_compile_definitions(${t} PRIVATE EIGEN_NO_MALLOC)
  endforeach()
endif()

# A controller board on the host, over a serial port or a pseudo-terminal (mobarm hil's other end;
# tests/python/test_hil.py).
if(TARGET mobarm_host)
  add_executable(hil_controller hil_controller.cpp)
  target_link_libraries(hil_controller PRIVATE mobarm::host mobarm_own_options)
  target_compile_options(hil_controller PRIVATE -fno-exceptions)
endif()
