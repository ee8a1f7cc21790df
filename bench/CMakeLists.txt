# SPDX-License-Identifier: BSD-3-Clause
# Benchmarks: separate executables, ctest label `bench` (excluded from the default test run).
# Each prints a table and appends JSON lines to $MOBARM_BENCH_JSON for bench/update_performance.py.
function(mobarm_add_bench name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE mobarm::mobarm mobarm_discretize mobarm_own_options ${ARGN})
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

# The vector maths libraries against the lanes' own (x86-64 with GCC, where the lanes dispatch):
# xsimd (header only), SLEEF (a shared library) and Highway (header only for its maths), each only
# where Debian's package is installed (make bench installs them).
find_path(MOBARM_XSIMD_INCLUDE xsimd/xsimd.hpp)
find_path(MOBARM_HWY_INCLUDE hwy/contrib/math/math-inl.h)
find_library(MOBARM_SLEEF_LIBRARY sleef)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND MOBARM_XSIMD_INCLUDE
   AND MOBARM_HWY_INCLUDE AND MOBARM_SLEEF_LIBRARY)
  mobarm_add_bench(bench_vector_maths ${MOBARM_SLEEF_LIBRARY})
  target_sources(bench_vector_maths PRIVATE bench_vector_maths_avx2.cpp)
  set_source_files_properties(bench_vector_maths_avx2.cpp PROPERTIES COMPILE_OPTIONS "-march=x86-64-v3")
  target_include_directories(bench_vector_maths SYSTEM PRIVATE ${MOBARM_XSIMD_INCLUDE} ${MOBARM_HWY_INCLUDE})
endif()

# The Python benchmarks run in MOBARM_PYTHON (make bench passes the repository's virtual environment), against
# the package built from the release preset; other presets run only the C++ benchmarks.
option(MOBARM_BENCH_PYTHON "Run the Python benchmarks in this build's ctest" ON)
if(NOT MOBARM_BENCH_PYTHON)
  return()
endif()
add_test(NAME bench_python COMMAND ${MOBARM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/bench_python.py)
set_tests_properties(bench_python PROPERTIES LABELS bench RUN_SERIAL TRUE TIMEOUT 1800
  ENVIRONMENT "MOBARM_BENCH_JSON=${PROJECT_BINARY_DIR}/bench_results.jsonl")
