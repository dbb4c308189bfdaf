# percola_io: HDF5 files with units and provenance (no physics).
# percola_core: the DEM engine, scenes, checkpoints and measurements.
# CGAL and Ceres stay inside their own libraries (throats/, fit/) so that they do not
# slow down every other compile.
file(GLOB percola_io_sources CONFIGURE_DEPENDS io/*.cpp stage/*.cpp)
add_library(percola_io STATIC ${percola_io_sources})
target_include_directories(percola_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(percola_io SYSTEM PUBLIC ${HDF5_INCLUDE_DIRS})
target_link_libraries(percola_io PUBLIC ${HDF5_C_LIBRARIES} CLI11::CLI11)
target_compile_options(percola_io PRIVATE -Wall -Wextra)

file(GLOB percola_core_sources CONFIGURE_DEPENDS
  core/*.cpp contact/*.cpp neighbour/*.cpp integrate/*.cpp scene/*.cpp state/*.cpp analysis/*.cpp
  equilibrate/*.cpp percolation/*.cpp)
if(percola_core_sources)
  add_library(percola_core STATIC ${percola_core_sources})
  target_link_libraries(percola_core PUBLIC percola_io OpenMP::OpenMP_CXX Eigen3::Eigen)
  target_compile_options(percola_core PRIVATE -Wall -Wextra)
endif()

option(PERCOLA_THROATS "Build the pore-throat stage (CGAL)" ON)
option(PERCOLA_FIT "Build the fitting stage (Ceres)" ON)
if(PERCOLA_THROATS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/throats/CMakeLists.txt)
  add_subdirectory(throats)
endif()
if(PERCOLA_FIT AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/fit/CMakeLists.txt)
  add_subdirectory(fit)
endif()
