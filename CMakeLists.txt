cmake_minimum_required(VERSION 3.20)
project(percola VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# -O3 with the host's vector units; no -ffast-math: contact forces must be IEEE-exact
# so that 1- and 2-thread runs and restarts are bit-identical.
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -march=native -DNDEBUG")

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(CLI11 REQUIRED)

add_compile_definitions(PERCOLA_VERSION="${PROJECT_VERSION}")

# Before the libraries: CGAL's package file declares BUILD_TESTING OFF if it is unset.
include(CTest)

add_subdirectory(lib)
add_subdirectory(stages)
add_subdirectory(bench)
add_subdirectory(tools)

if(BUILD_TESTING)
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
