# A project outside the mobarm tree that uses the installed package.
cmake_minimum_required(VERSION 3.25)
project(mobarm_consumer LANGUAGES CXX)
find_package(mobarm 0.1 REQUIRED)
add_executable(quickstart ../quickstart.cpp)
target_link_libraries(quickstart PRIVATE mobarm::mobarm)
