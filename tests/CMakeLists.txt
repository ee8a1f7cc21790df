# SPDX-License-Identifier: BSD-3-Clause
find_package(Catch2 2.13 REQUIRED)
include(Catch)

# Catch2's main is compiled once and shared by every test executable.
add_library(mobarm_catch_main OBJECT support/catch_main.cpp)
target_link_libraries(mobarm_catch_main PUBLIC Catch2::Catch2)

# mobarm_add_test(NAME name SOURCES ... [LABELS ...] [LIBRARIES ...])
function(mobarm_add_test)
  cmake_parse_arguments(T "" "NAME" "SOURCES;LABELS;LIBRARIES" ${ARGN})
  add_executable(${T_NAME} ${T_SOURCES} $<TARGET_OBJECTS:mobarm_catch_main>)
  target_link_libraries(${T_NAME} PRIVATE mobarm::mobarm mobarm_discretize mobarm_own_options Catch2::Catch2 ${T_LIBRARIES})
  target_include_directories(${T_NAME} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  # One label per test: Catch's discovery script cannot pass a list as a property value.
  if(NOT T_LABELS)
    set(T_LABELS unit)
  endif()
  catch_discover_tests(${T_NAME} TEST_PREFIX "${T_NAME}: " PROPERTIES LABELS ${T_LABELS})
endfunction()

mobarm_add_test(NAME test_lti SOURCES
  lti/test_state_space.cpp
  lti/test_discretize.cpp
  lti/test_discrete_plant.cpp
  lti/test_delay_line.cpp
  lti/test_pade.cpp
  lti/test_instantiations.cpp)

mobarm_add_test(NAME test_kinematics SOURCES
  kinematics/test_diff_drive.cpp
  kinematics/test_arm.cpp)

mobarm_add_test(NAME test_control SOURCES
  control/test_pi_controller.cpp
  control/test_base_controller.cpp
  control/test_arm_path.cpp)

mobarm_add_test(NAME test_robot SOURCES
  robot/test_wheel_plant.cpp
  robot/test_servo_plant.cpp
  robot/test_mobile_manipulator.cpp
  robot/test_robot_controller.cpp
  robot/test_in_place.cpp
  robot/test_tool_point.cpp
  robot/test_command_levels.cpp
  robot/test_reliability.cpp
  robot/test_encoder.cpp
  robot/test_plant_schema.cpp
  robot/test_scenario_fields.cpp
  robot/test_batched_plant.cpp
  robot/test_batched_loops.cpp
  robot/test_batched_manipulator.cpp)

if(TARGET mobarm_host)
  mobarm_add_test(NAME test_host SOURCES host/test_scenario_file.cpp host/test_tasks.cpp host/test_realtime.cpp host/test_parallel.cpp host/test_run_summary.cpp
                  LIBRARIES mobarm::host)
endif()

# Counts validations and builds (core/counters.hpp): every translation unit of it compiled with the
# counters, none of another test's.
mobarm_add_test(NAME test_construction_counts SOURCES robot/test_construction_counts.cpp)
target_compile_definitions(test_construction_counts PRIVATE MOBARM_COUNT_CONSTRUCTIONS=1)

# Counts every heap allocation in the process, so it must not share a binary with other tests.
mobarm_add_test(NAME test_no_allocation SOURCES support/test_no_allocation.cpp LABELS realtime)

add_test(NAME install_and_consume
  COMMAND ${CMAKE_COMMAND}
    -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install_and_consume
    -DGENERATOR=${CMAKE_GENERATOR}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/support/install_and_consume.cmake)
set_tests_properties(install_and_consume PROPERTIES LABELS "unit;install" TIMEOUT 600)

if(TARGET mobarm_verify)
  mobarm_add_test(NAME test_verify SOURCES verify/test_verification.cpp LABELS verify LIBRARIES mobarm::verify)
endif()

if(TARGET mobarm_host)
  mobarm_add_test(NAME test_hil SOURCES hil/test_protocol.cpp hil/test_split_loop.cpp LIBRARIES mobarm::host)
endif()
