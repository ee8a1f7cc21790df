find_package(SUNDIALS 6.4 REQUIRED CONFIG)

add_library(mobarm_verify STATIC integrator.cpp verification.cpp)
add_library(mobarm::verify ALIAS mobarm_verify)
target_link_libraries(mobarm_verify
  PUBLIC mobarm::mobarm
  PRIVATE mobarm_warnings SUNDIALS::cvode SUNDIALS::arkode SUNDIALS::nvecserial SUNDIALS::sunmatrixdense
          SUNDIALS::sunlinsoldense SUNDIALS::sunnonlinsolfixedpoint)
set_target_properties(mobarm_verify PROPERTIES POSITION_INDEPENDENT_CODE ON)
