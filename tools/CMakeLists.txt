# Tools outside the study chain. percola-hardcases: the programmatic rows of the hard-case
# catalogue (`make -f Makefile.study STUDY=hard`).
if(TARGET percola_core)
  add_executable(percola-hardcases percola-hardcases.cpp)
  target_link_libraries(percola-hardcases PRIVATE percola_core)
  target_compile_options(percola-hardcases PRIVATE -Wall -Wextra)
endif()

# A smoke test of the tool itself (under a second): its fastest rows report "pass": true.
# The catalogue's long forms run only in the hard study, never under ctest.
if(BUILD_TESTING AND TARGET percola-hardcases)
  foreach(row 4 7)
    add_test(NAME tools.hardcases_row${row} COMMAND percola-hardcases --row ${row} --steps 2000)
    set_tests_properties(tools.hardcases_row${row} PROPERTIES TIMEOUT 20 PASS_REGULAR_EXPRESSION "\"pass\": true")
  endforeach()
endif()
