# SPDX-License-Identifier: BSD-3-Clause
# Installs mobarm into a temporary prefix, then configures and builds examples/consumer against the
# installed package with find_package(mobarm REQUIRED COMPONENTS host verify) and runs it: what a firmware or application
# project does.
file(REMOVE_RECURSE ${WORK_DIR})
set(build ${WORK_DIR}/build)
set(prefix ${WORK_DIR}/prefix)
set(consumer ${WORK_DIR}/consumer)

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  message(STATUS "${out}")
endfunction()

run(${CMAKE_COMMAND} -S ${SOURCE_DIR} -B ${build} -G ${GENERATOR}
    -DCMAKE_BUILD_TYPE=Release -DCMAKE_INSTALL_PREFIX=${prefix}
    -DMOBARM_BUILD_TESTS=OFF -DMOBARM_BUILD_BENCHMARKS=OFF -DMOBARM_BUILD_APPS=OFF
    # The FMUs are packed by the Python package, not installed here: building them would only
    # repeat the release build's longest compile.
    -DMOBARM_BUILD_FMU=OFF)
run(${CMAKE_COMMAND} --build ${build})
run(${CMAKE_COMMAND} --install ${build})
foreach(f include/mobarm/lti/discrete_plant.hpp include/mobarm/host/scenario_file.hpp
          include/mobarm/verify/verification.hpp share/mobarm/cmake/mobarmConfig.cmake
          share/mobarm/cmake/mobarmHostTargets.cmake share/mobarm/cmake/mobarmVerifyTargets.cmake
          share/mobarm/cmake/mobarmConfigVersion.cmake share/mobarm/cmake/mobarmTargets.cmake)
  if(NOT EXISTS ${prefix}/${f})
    message(FATAL_ERROR "install did not write ${f}")
  endif()
endforeach()
run(${CMAKE_COMMAND} -S ${SOURCE_DIR}/examples/consumer -B ${consumer} -G ${GENERATOR}
    -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH=${prefix})
run(${CMAKE_COMMAND} --build ${consumer})
run(${consumer}/quickstart)
run(${consumer}/consume_components)
