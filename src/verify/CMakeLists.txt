# SPDX-License-Identifier: BSD-3-Clause
find_package(SUNDIALS 6.4 REQUIRED CONFIG)

add_library(mobarm_verify STATIC integrator.cpp verification.cpp)
add_library(mobarm::verify ALIAS mobarm_verify)
set_target_properties(mobarm_verify PROPERTIES EXPORT_NAME verify POSITION_INDEPENDENT_CODE ON)
target_link_libraries(mobarm_verify
  PUBLIC mobarm::mobarm
  PRIVATE $<BUILD_INTERFACE:mobarm_own_options> $<BUILD_INTERFACE:mobarm_discretize> SUNDIALS::cvode SUNDIALS::arkode SUNDIALS::nvecserial
          SUNDIALS::sunmatrixdense SUNDIALS::sunlinsoldense SUNDIALS::sunnonlinsolfixedpoint)
