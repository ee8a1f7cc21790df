# SPDX-License-Identifier: BSD-3-Clause
add_executable(mobarm_demo demo/main.cpp)
target_link_libraries(mobarm_demo PRIVATE mobarm::host mobarm::verify mobarm_discretize mobarm_own_options)
