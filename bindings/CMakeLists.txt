# SPDX-License-Identifier: BSD-3-Clause
find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

pybind11_add_module(_core MODULE WITH_SOABI
  module.cpp
  lti.cpp
  kinematics.cpp
  control.cpp
  robot.cpp
  verify.cpp
  tasks.cpp
  probes.cpp)
target_link_libraries(_core PRIVATE mobarm::mobarm mobarm::host mobarm::verify mobarm_warnings)
# The version comes from project(); scikit-build-core passes the same one as SKBUILD_PROJECT_VERSION.
target_compile_definitions(_core PRIVATE MOBARM_VERSION="${PROJECT_VERSION}")
install(TARGETS _core LIBRARY DESTINATION mobarm COMPONENT python)
