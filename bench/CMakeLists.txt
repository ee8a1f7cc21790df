# SPDX-License-Identifier: BSD-3-Clause
# Benchmarks: separate executables, ctest label `bench` (excluded from the default test run).
# Each prints a table and appends JSON lines to $MOBARM_BENCH_JSON for bench/update_performance.py.
function(mobarm_add_bench name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE mobarm::mobarm mobarm_warnings ${ARGN})
  # A build with flags of its own (the native preset's -march=native) names them in its rows.
  target_compile_definitions(${name} PRIVATE MOBARM_BENCH_FLAGS="${CMAKE_CXX_FLAGS}")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS bench RUN_SERIAL TRUE TIMEOUT 1800
    ENVIRONMENT "MOBARM_BENCH_JSON=${PROJECT_BINARY_DIR}/bench_results.jsonl")
endfunction()

mobarm_add_bench(bench_workload)
mobarm_add_bench(bench_closed_loop)
mobarm_add_bench(bench_kinematics)
find_package(Threads REQUIRED)
mobarm_add_bench(bench_batched Threads::Threads)
mobarm_add_bench(bench_sweeps Threads::Threads)
if(TARGET mobarm_verify)
  mobarm_add_bench(bench_verify mobarm::verify)
endif()

# The Python benchmarks run in the repository's virtual environment (make bench builds it), against
# the package built from the release preset; other presets run only the C++ benchmarks.
option(MOBARM_BENCH_PYTHON "Run the Python benchmarks in this build's ctest" ON)
if(NOT MOBARM_BENCH_PYTHON)
  return()
endif()
set(MOBARM_VENV_PYTHON ${PROJECT_SOURCE_DIR}/.venv/bin/python)
add_test(NAME bench_python COMMAND ${MOBARM_VENV_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/bench_python.py)
set_tests_properties(bench_python PROPERTIES LABELS bench RUN_SERIAL TRUE TIMEOUT 1800
  ENVIRONMENT "MOBARM_BENCH_JSON=${PROJECT_BINARY_DIR}/bench_results.jsonl")
