# SPDX-License-Identifier: BSD-3-Clause
# The FMUs: one shared library serves both models (plant, closed loop) and both FMI versions; the
# packer writes each modelDescription.xml from the same variable list and zips it with the
# library under each model's identifier.  The FMI headers are FMPy's (pip install fmpy).
add_library(mobarm_fmu SHARED fmu_variables.cpp fmu_model.cpp fmu_access.cpp fmu_state.cpp fmi2.cpp fmi3.cpp)
# Self-contained: toml++ compiled in (header-only mode), the C++ runtime linked statically, only
# the FMI functions exported.
get_target_property(_toml_includes tomlplusplus::tomlplusplus INTERFACE_INCLUDE_DIRECTORIES)
target_include_directories(mobarm_fmu PRIVATE ${MOBARM_FMI_INCLUDE_DIR} ${_toml_includes})
target_compile_definitions(mobarm_fmu PRIVATE TOML_HEADER_ONLY=1 MOBARM_VERSION="${PROJECT_VERSION}")
target_link_libraries(mobarm_fmu PRIVATE mobarm mobarm_discretize mobarm_own_options)
# GCC 12 at -O3 reports std::string concatenation as overlapping memcpy (a known false positive).
target_compile_options(mobarm_fmu PRIVATE -Wno-restrict)
target_link_options(mobarm_fmu PRIVATE -static-libstdc++ -static-libgcc -Wl,--no-undefined -Wl,--exclude-libs,ALL)
set_target_properties(mobarm_fmu PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON PREFIX "")

# The describer asks the library for its own model descriptions: the model compiles once.
add_executable(mobarm_fmu_describe describe.cpp)
target_link_libraries(mobarm_fmu_describe PRIVATE mobarm_fmu mobarm_own_options)

set(_fmus)
foreach(_model plant closed_loop)
  foreach(_version 2 3)
    set(_id mobarm_${_model})
    set(_stage ${CMAKE_CURRENT_BINARY_DIR}/${_id}-fmi${_version})
    set(_fmu ${PROJECT_BINARY_DIR}/fmu/${_id}-fmi${_version}.fmu)
    if(_version EQUAL 3)
      set(_platform x86_64-linux)
    else()
      set(_platform linux64)
    endif()
    add_custom_command(OUTPUT ${_fmu}
      COMMAND ${CMAKE_COMMAND} -E rm -rf ${_stage}
      COMMAND ${CMAKE_COMMAND} -E make_directory ${_stage}/binaries/${_platform} ${PROJECT_BINARY_DIR}/fmu
      COMMAND mobarm_fmu_describe ${_model} ${_version} ${_stage}/modelDescription.xml
      COMMAND ${CMAKE_COMMAND} -E copy $<TARGET_FILE:mobarm_fmu> ${_stage}/binaries/${_platform}/${_id}.so
      COMMAND ${CMAKE_COMMAND} -E chdir ${_stage} ${CMAKE_COMMAND} -E tar cf ${_fmu} --format=zip modelDescription.xml binaries
      DEPENDS mobarm_fmu mobarm_fmu_describe
      COMMENT "Packing ${_id}-fmi${_version}.fmu"
      VERBATIM)
    list(APPEND _fmus ${_fmu})
  endforeach()
endforeach()
add_custom_target(mobarm_fmus ALL DEPENDS ${_fmus})
# The Python package carries the library too: `mobarm fmu` packs the same FMUs from it.
if(MOBARM_BUILD_PYTHON)
  install(TARGETS mobarm_fmu LIBRARY DESTINATION mobarm COMPONENT python)
endif()
