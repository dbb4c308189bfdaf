# Benchmark helpers. percola-dt-errors: the deterministic timestep errors of the bench's
# section 4 (`make -f Makefile.study bench`), on the engine tests' small scenes.
# percola-bench: the engine's bed stepping timed on the default scene, a checkpoint or a
# LIGGGHTS dump (sections 1 and 2).
if(TARGET percola_core)
  add_executable(percola-bench percola-bench.cpp)
  target_link_libraries(percola-bench PRIVATE percola_core)
  target_compile_options(percola-bench PRIVATE -Wall -Wextra)
  add_executable(percola-dt-errors percola-dt-errors.cpp)
  target_link_libraries(percola-dt-errors PRIVATE percola_core)
  target_compile_options(percola-dt-errors PRIVATE -Wall -Wextra)
endif()
