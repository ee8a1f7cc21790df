add_executable(quickstart quickstart.cpp)
target_link_libraries(quickstart PRIVATE mobarm::mobarm mobarm_warnings)
add_test(NAME example_quickstart COMMAND quickstart)
set_tests_properties(example_quickstart PROPERTIES LABELS "unit;example"
  PASS_REGULAR_EXPRESSION "after 1 s at 1 V: 2\\.568125")

# The README's quick start must be this file, verbatim, so it compiles as written.
add_test(NAME readme_quickstart_matches_example
  COMMAND ${CMAKE_COMMAND} -DREADME=${PROJECT_SOURCE_DIR}/README.md
          -DSNIPPET=${CMAKE_CURRENT_SOURCE_DIR}/quickstart.cpp
          -P ${CMAKE_CURRENT_SOURCE_DIR}/readme_contains.cmake)
set_tests_properties(readme_quickstart_matches_example PROPERTIES LABELS "unit;example")
