# SPDX-License-Identifier: BSD-3-Clause
cmake_minimum_required(VERSION 3.25)

project(mobarm
  VERSION 0.1.0
  DESCRIPTION "Real-time simulation core for a differential-drive base carrying a 4-DOF servo arm"
  LANGUAGES CXX)

include(GNUInstallDirs)

# A compiler cache where one is installed: every preset rebuilds the same headers.
if(PROJECT_IS_TOP_LEVEL AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  find_program(MOBARM_CCACHE ccache)
  if(MOBARM_CCACHE)
    set(CMAKE_CXX_COMPILER_LAUNCHER ${MOBARM_CCACHE})
  endif()
endif()

set(MOBARM_IS_TOP_LEVEL ${PROJECT_IS_TOP_LEVEL})
option(MOBARM_BUILD_TESTS "Build the Catch2 test suite" ${MOBARM_IS_TOP_LEVEL})
option(MOBARM_BUILD_BENCHMARKS "Build the benchmarks (ctest label bench)" ${MOBARM_IS_TOP_LEVEL})
option(MOBARM_BUILD_APPS "Build the demo application" ${MOBARM_IS_TOP_LEVEL})
option(MOBARM_BUILD_VERIFY "Build the SUNDIALS verification library mobarm::verify" ON)
option(MOBARM_BUILD_FUZZERS "Build the libFuzzer targets (needs clang)" OFF)
set(MOBARM_FUZZ_SECONDS 10 CACHE STRING "Length of each fuzzer's run inside the test suite [s]")
option(MOBARM_BUILD_PYTHON "Build the Python extension mobarm._core (pybind11)" OFF)
option(MOBARM_BUILD_FIRMWARE "Build the firmware loop for the target (with a cross toolchain file)" OFF)
option(MOBARM_WARNINGS_AS_ERRORS "Treat warnings as errors in mobarm's own targets" ${MOBARM_IS_TOP_LEVEL})

if(NOT TARGET Eigen3::Eigen)
  find_package(Eigen3 3.4 REQUIRED NO_MODULE)
endif()

# ---------------------------------------------------------------------------------------------
# The library: header-only, everything a firmware loop needs.
add_library(mobarm INTERFACE)
add_library(mobarm::mobarm ALIAS mobarm)
target_include_directories(mobarm INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(mobarm INTERFACE cxx_std_20)
target_link_libraries(mobarm INTERFACE Eigen3::Eigen)
# The batched kernels' AVX versions pass wide vectors only between always_inline functions, so the
# calling-convention change GCC warns about (at the end of the translation unit, out of reach of a
# pragma) never crosses a call.
target_compile_options(mobarm INTERFACE $<$<CXX_COMPILER_ID:GNU>:-Wno-psabi>)

# Warnings and code generation for mobarm's own translation units (never imposed on consumers).
# -fno-math-errno: nothing here reads errno, and without it GCC keeps a test and a call to libm
# beside every square root, so that the lanes' sqrt (one per lane in the source) cannot become one
# vector instruction.  Results are the same bit for bit: a square root is exact either way.
add_library(mobarm_own_options INTERFACE)
target_compile_options(mobarm_own_options INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
  $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-math-errno>
  $<$<BOOL:${MOBARM_WARNINGS_AS_ERRORS}>:-Werror>)
# GCC 12's own AVX-512 headers initialise a variable from itself (`__m512d __Y = __Y;`), which
# -Wmaybe-uninitialized reports wherever Eigen's products inline them: GCC bug 105593, fixed in
# GCC 13.  Only builds that enable AVX-512 for the whole translation unit (the native preset)
# reach it.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13 AND
   CMAKE_CXX_FLAGS MATCHES "-march=")
  target_compile_options(mobarm_own_options INTERFACE -Wno-maybe-uninitialized)
endif()

# c2d at the plants' sizes, compiled once (src/lti/discretize.cpp, MOBARM_DISCRETIZED_SIZES) for
# this project's own targets, each of which links it by name (an object library's objects go only
# to the targets that name it); consumers of the installed headers instantiate c2d themselves.
add_library(mobarm_discretize OBJECT EXCLUDE_FROM_ALL src/lti/discretize.cpp)
set_target_properties(mobarm_discretize PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_link_libraries(mobarm_discretize PUBLIC mobarm PRIVATE mobarm_own_options)
target_compile_definitions(mobarm_discretize INTERFACE MOBARM_COMPILED_DISCRETIZE=1)

# ---------------------------------------------------------------------------------------------
# The host layer: scenario files (toml++), run summaries, batch runs.  Header-only, apart from the
# firmware headers (include/mobarm/host/).
option(MOBARM_BUILD_HOST "Build the host layer mobarm::host (scenario files through toml++)" ON)
if(MOBARM_BUILD_HOST)
  find_package(tomlplusplus 3.3 REQUIRED)
  add_library(mobarm_host INTERFACE)
  add_library(mobarm::host ALIAS mobarm_host)
  set_target_properties(mobarm_host PROPERTIES EXPORT_NAME host)
  target_link_libraries(mobarm_host INTERFACE mobarm tomlplusplus::tomlplusplus)
endif()

# The SUNDIALS reference (host only; nothing on the firmware path depends on it).
if(MOBARM_BUILD_VERIFY)
  add_subdirectory(src/verify)
endif()

# ---------------------------------------------------------------------------------------------
# Install and export.  find_package(mobarm) gives mobarm::mobarm (the firmware-safe headers);
# COMPONENTS host and verify add mobarm::host and mobarm::verify with their dependencies.  Every
# installed header belongs to the target that is exported with it.
include(CMakePackageConfigHelpers)
set(MOBARM_CMAKE_DIR ${CMAKE_INSTALL_DATADIR}/mobarm/cmake)
install(TARGETS mobarm EXPORT mobarmTargets)
install(DIRECTORY include/mobarm DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
  PATTERN host EXCLUDE PATTERN verify EXCLUDE)
install(EXPORT mobarmTargets NAMESPACE mobarm:: DESTINATION ${MOBARM_CMAKE_DIR})
set(MOBARM_COMPONENTS "")
if(MOBARM_BUILD_HOST)
  list(APPEND MOBARM_COMPONENTS host)
  install(TARGETS mobarm_host EXPORT mobarmHostTargets)
  install(DIRECTORY include/mobarm/host DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/mobarm)
  install(EXPORT mobarmHostTargets NAMESPACE mobarm:: DESTINATION ${MOBARM_CMAKE_DIR})
endif()
if(MOBARM_BUILD_VERIFY)
  list(APPEND MOBARM_COMPONENTS verify)
  install(TARGETS mobarm_verify EXPORT mobarmVerifyTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY include/mobarm/verify DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/mobarm)
  install(EXPORT mobarmVerifyTargets NAMESPACE mobarm:: DESTINATION ${MOBARM_CMAKE_DIR})
endif()
configure_package_config_file(cmake/mobarmConfig.cmake.in
  ${PROJECT_BINARY_DIR}/mobarmConfig.cmake
  INSTALL_DESTINATION ${MOBARM_CMAKE_DIR})
# The verify component is a compiled library; the version file stays architecture-independent
# because the core is header-only and the library's ABI is the compiler's, checked at link time.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/mobarmConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES
  ${PROJECT_BINARY_DIR}/mobarmConfig.cmake
  ${PROJECT_BINARY_DIR}/mobarmConfigVersion.cmake
  DESTINATION ${MOBARM_CMAKE_DIR})

if(MOBARM_BUILD_APPS)
  add_subdirectory(src)
endif()

# The interpreter that is asked for FMPy's FMI headers and runs the Python benchmarks: MOBARM_PYTHON
# (the Makefile passes the repository's virtual environment), else the one find_package finds.
if(NOT MOBARM_PYTHON)
  if(Python_EXECUTABLE)  # a Python package build (scikit-build-core) names its interpreter
    set(MOBARM_PYTHON "${Python_EXECUTABLE}")
  else()
    find_package(Python3 COMPONENTS Interpreter QUIET)
    set(MOBARM_PYTHON "${Python3_EXECUTABLE}")
  endif()
endif()
set(MOBARM_PYTHON "${MOBARM_PYTHON}" CACHE FILEPATH "Python of the FMI header lookup and the Python benchmarks")

# The co-simulation FMUs (src/fmu), when FMPy's FMI headers are found (pip install fmpy).
option(MOBARM_BUILD_FMU "Build the FMI 2.0 / 3.0 co-simulation FMUs" ON)
if(MOBARM_BUILD_FMU AND MOBARM_BUILD_HOST)
  if(NOT MOBARM_FMI_INCLUDE_DIR)
    foreach(_python ${MOBARM_PYTHON} ${Python_EXECUTABLE})
      execute_process(COMMAND ${_python} -c "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))"
        OUTPUT_VARIABLE _fmi OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE _found)
      if(_found EQUAL 0 AND EXISTS "${_fmi}/fmi3Functions.h")
        set(MOBARM_FMI_INCLUDE_DIR ${_fmi} CACHE PATH "FMI 2.0 and 3.0 headers (FMPy's c-code folder)")
        break()
      endif()
    endforeach()
  endif()
  if(MOBARM_FMI_INCLUDE_DIR)
    add_subdirectory(src/fmu)
  else()
    message(STATUS "mobarm: FMUs not built: no FMI headers found (pip install fmpy, or set MOBARM_FMI_INCLUDE_DIR)")
  endif()
endif()

if(MOBARM_BUILD_PYTHON)
  add_subdirectory(bindings)
  if(TARGET mobarm_fmu)
    add_dependencies(_core mobarm_fmu)
  endif()
endif()

if(MOBARM_BUILD_FUZZERS)
  enable_testing()
  add_subdirectory(tests/fuzz)
elseif(MOBARM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  add_subdirectory(examples)
endif()

# The programs for the Cortex-M4F (preset cortex-m4f): examples/target/CMakeLists.txt.
if(MOBARM_BUILD_FIRMWARE)
  add_subdirectory(examples/target)
endif()

if(MOBARM_BUILD_BENCHMARKS)
  enable_testing()
  add_subdirectory(bench)
endif()
