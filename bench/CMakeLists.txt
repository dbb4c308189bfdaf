# Benchmark helpers (issue 8). percola-dt-errors: the deterministic timestep errors of
# section 4 (`make -f Makefile.study bench`); it reuses the engine tests' empty box.
if(TARGET percola_core)
  add_executable(percola-dt-errors percola-dt-errors.cpp)
  target_link_libraries(percola-dt-errors PRIVATE percola_core)
  target_include_directories(percola-dt-errors PRIVATE ${PROJECT_SOURCE_DIR}/tests/engine)
  target_compile_options(percola-dt-errors PRIVATE -Wall -Wextra)
endif()
