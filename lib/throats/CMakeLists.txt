# percola_throats: pore-throat (constriction) statistics of a bed checkpoint.
# CGAL is used by triangulation.cpp alone; the public headers do not include it.
find_package(CGAL REQUIRED)

add_library(percola_throats STATIC
  bed.cpp
  constriction.cpp
  statistics.cpp
  triangulation.cpp)
target_include_directories(percola_throats PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(percola_throats PUBLIC percola_io CGAL::CGAL)
target_compile_options(percola_throats PRIVATE -Wall -Wextra)

# The end-to-end test runs bin/percola-throats: building the tests builds the stage too.
# Deferred to the end of the top-level directory, where both targets exist.
function(percola_throats_test_needs_stage)
  if(TARGET percola_throats_tests AND TARGET percola-throats)
    add_dependencies(percola_throats_tests percola-throats)
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${CMAKE_SOURCE_DIR} CALL percola_throats_test_needs_stage)
