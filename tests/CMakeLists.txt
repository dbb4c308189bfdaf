include(GoogleTest)

# One GoogleTest executable per library; each folder mirrors lib/.
function(percola_test_suite name dir)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/test_*.cpp)
  if(sources)
    add_executable(${name} ${sources})
    target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main)
    target_compile_definitions(${name} PRIVATE
      PERCOLA_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
      PERCOLA_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  endif()
endfunction()

if(TARGET percola_core)
  percola_test_suite(percola_engine_tests engine percola_core)
  percola_test_suite(percola_equilibrate_tests equilibrate percola_core)
  percola_test_suite(percola_shear_tests percolation percola_core)
endif()
if(TARGET percola_throats)
  percola_test_suite(percola_throats_tests throats percola_throats percola_io)
endif()
if(TARGET percola_fit)
  percola_test_suite(percola_fit_tests fit percola_fit percola_io)
endif()

# Suites that run stage executables end to end build them first.
if(TARGET percola_engine_tests AND TARGET percola-prepare)
  add_dependencies(percola_engine_tests percola-prepare)
endif()
foreach(suite percola_equilibrate_tests percola_shear_tests)
  foreach(stage percola-prepare percola-equilibrate percola-shear)
    if(TARGET ${suite} AND TARGET ${stage})
      add_dependencies(${suite} ${stage})
    endif()
  endforeach()
endforeach()
if(TARGET percola_throats_tests AND TARGET percola-prepare)
  add_dependencies(percola_throats_tests percola-prepare)
endif()
if(TARGET percola_fit_tests AND TARGET percola-fit)
  add_dependencies(percola_fit_tests percola-fit)
endif()

# Python tests of the figure and report scripts (Debian's python3 with matplotlib and h5py).
file(GLOB percola_python_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/scripts/test_*.py)
foreach(test_file ${percola_python_tests})
  get_filename_component(test_name ${test_file} NAME_WE)
  add_test(NAME scripts.${test_name} COMMAND /usr/bin/python3 ${test_file}
           WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  set_tests_properties(scripts.${test_name} PROPERTIES TIMEOUT 300
                       ENVIRONMENT "PERCOLA_BIN_DIR=${CMAKE_BINARY_DIR}/bin;MPLBACKEND=Agg")
endforeach()
