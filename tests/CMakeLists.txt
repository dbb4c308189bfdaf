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
if(TARGET percola_throats_tests AND TARGET percola-prepare)
  add_dependencies(percola_throats_tests percola-prepare)
endif()
if(TARGET percola_fit_tests AND TARGET percola-fit)
  add_dependencies(percola_fit_tests percola-fit)
endif()
