# SPDX-License-Identifier: BSD-3-Clause
# A project outside the mobarm tree that uses the installed package, with both components.
cmake_minimum_required(VERSION 3.25)
project(mobarm_consumer LANGUAGES CXX)
find_package(mobarm 0.1 REQUIRED COMPONENTS host verify)
add_executable(quickstart ../quickstart.cpp)
target_link_libraries(quickstart PRIVATE mobarm::mobarm)
# A scenario file through the host layer, and one SUNDIALS check through the verify library.
add_executable(consume_components consume_components.cpp)
target_link_libraries(consume_components PRIVATE mobarm::host mobarm::verify)
