# SPDX-License-Identifier: BSD-3-Clause
# libFuzzer targets (clang only), each also run briefly as a ctest test (label fuzz).  A target
# with a seed folder under corpus/ starts from those inputs.
set(MOBARM_FUZZ_TARGETS fuzz_arm_ik fuzz_lti fuzz_scenario)
if(TARGET mobarm_host)
  list(APPEND MOBARM_FUZZ_TARGETS fuzz_scenario_file)
endif()
foreach(target ${MOBARM_FUZZ_TARGETS})
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE mobarm::mobarm $<$<TARGET_EXISTS:mobarm_host>:mobarm::host>)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -g -O1)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer,address,undefined)
  set(corpus ${CMAKE_CURRENT_BINARY_DIR}/${target}_corpus)
  file(MAKE_DIRECTORY ${corpus})
  set(seeds "")
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target})
    set(seeds ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target})
  endif()
  add_test(NAME ${target}
    COMMAND ${target} -max_total_time=${MOBARM_FUZZ_SECONDS} -seed=1 -print_final_stats=1 ${corpus} ${seeds})
  set_tests_properties(${target} PROPERTIES LABELS fuzz TIMEOUT 600)
endforeach()
