# percola_fit: the models of docs/model.md, "Fitted models", and their weighted least-squares fits (Ceres),
# the readers of shear and throats outputs, and the fit stage's reports. Ceres is
# PRIVATE: its headers stay inside fits.cpp.
find_package(Ceres REQUIRED)
file(GLOB percola_fit_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(percola_fit STATIC ${percola_fit_sources})
target_include_directories(percola_fit PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(percola_fit PUBLIC percola_io PRIVATE Ceres::ceres)
target_compile_options(percola_fit PRIVATE -Wall -Wextra)
