# SPDX-License-Identifier: BSD-3-Clause
find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

pybind11_add_module(_core MODULE WITH_SOABI
  module.cpp
  lti.cpp
  kinematics.cpp
  control.cpp
  path.cpp
  scenario.cpp
  records.cpp
  robot.cpp
  encoder.cpp
  plant.cpp
  verify.cpp
  tasks.cpp
  probes.cpp
  batched.cpp
  hil.cpp)
target_link_libraries(_core PRIVATE mobarm::mobarm mobarm::host mobarm::verify mobarm_discretize mobarm_own_options)
# The version comes from project(); scikit-build-core passes the same one as SKBUILD_PROJECT_VERSION.
target_compile_definitions(_core PRIVATE MOBARM_VERSION="${PROJECT_VERSION}")
install(TARGETS _core LIBRARY DESTINATION mobarm COMPONENT python)
# The licence texts of the third-party code compiled into the package's binaries (Eigen and
# pybind11 here, toml++ and the FMI headers in the FMU library), installed next to them.
set(_fmi_headers "")
if(TARGET mobarm_fmu)
  set(_fmi_headers ${MOBARM_FMI_INCLUDE_DIR})
endif()
execute_process(
  COMMAND ${Python_EXECUTABLE} ${PROJECT_SOURCE_DIR}/cmake/third_party_licenses.py
          ${CMAKE_CURRENT_BINARY_DIR}/THIRD_PARTY_LICENSES.txt "${_fmi_headers}"
  RESULT_VARIABLE _licenses_written)
if(NOT _licenses_written EQUAL 0)
  message(FATAL_ERROR "mobarm: could not collect the third-party licence texts (see above)")
endif()
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/THIRD_PARTY_LICENSES.txt DESTINATION mobarm COMPONENT python)
