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

# Warning set for mobarm's own translation units (never imposed on consumers).
add_library(mobarm_warnings INTERFACE)
target_compile_options(mobarm_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
  $<$<BOOL:${MOBARM_WARNINGS_AS_ERRORS}>:-Werror>)

# ---------------------------------------------------------------------------------------------
# Install and export: headers, mobarmTargets.cmake, mobarmConfig.cmake, version file.
include(CMakePackageConfigHelpers)
install(TARGETS mobarm EXPORT mobarmTargets)
install(DIRECTORY include/mobarm DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT mobarmTargets
  NAMESPACE mobarm::
  DESTINATION ${CMAKE_INSTALL_DATADIR}/mobarm/cmake)
configure_package_config_file(cmake/mobarmConfig.cmake.in
  ${PROJECT_BINARY_DIR}/mobarmConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_DATADIR}/mobarm/cmake)
# The library is header-only, so the package does not depend on the architecture.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/mobarmConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES
  ${PROJECT_BINARY_DIR}/mobarmConfig.cmake
  ${PROJECT_BINARY_DIR}/mobarmConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_DATADIR}/mobarm/cmake)

# ---------------------------------------------------------------------------------------------
# The SUNDIALS reference (host only; nothing on the firmware path depends on it).
if(MOBARM_BUILD_VERIFY)
  add_subdirectory(src/verify)
endif()

if(MOBARM_BUILD_APPS)
  add_subdirectory(src)
endif()

if(MOBARM_BUILD_PYTHON)
  add_subdirectory(bindings)
endif()

if(MOBARM_BUILD_FUZZERS)
  enable_testing()
  add_subdirectory(tests/fuzz)
elseif(MOBARM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  add_subdirectory(examples)
endif()

if(MOBARM_BUILD_BENCHMARKS)
  enable_testing()
  add_subdirectory(bench)
endif()
