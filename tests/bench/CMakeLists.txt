# Pipeline benchmark: Pipeline::measure on the paper's 15 cases rendered by the simulator, with
# per-stage times and a count of the heap allocations a measurement makes after the first one.
find_package(benchmark REQUIRED)

add_executable(bench_pipeline bench_pipeline.cpp)
target_link_libraries(bench_pipeline PRIVATE palvol_pipeline palvol_sim palvol_alloc_counter benchmark::benchmark palvol_warnings)
target_compile_definitions(bench_pipeline PRIVATE PALVOL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# Export the executable's symbols so allocation traces (PALVOL_ALLOC_TRACE=1) name its functions.
set_target_properties(bench_pipeline PROPERTIES ENABLE_EXPORTS ON)

# Keeps the benchmark built and runnable in CI; a few seconds (rendering the cases dominates).
add_test(NAME bench_pipeline_smoke COMMAND bench_pipeline --benchmark_min_time=0.01)
set_tests_properties(bench_pipeline_smoke PROPERTIES TIMEOUT 120 LABELS bench)

# The paper's pipeline from PCL on the same frames, as a ratio (host only: PCL is not in the
# target build). Minutes per run, so not a test; docs/performance.md keeps its figures.
if(PALVOL_WITH_PCL)
  find_package(PCL 1.13 QUIET COMPONENTS common filters search kdtree sample_consensus segmentation)
  if(PCL_FOUND)
    add_executable(bench_pcl_baseline bench_pcl_baseline.cpp)
    target_include_directories(bench_pcl_baseline SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
    target_compile_definitions(bench_pcl_baseline PRIVATE PALVOL_SOURCE_DIR="${PROJECT_SOURCE_DIR}" ${PCL_DEFINITIONS})
    target_link_libraries(bench_pcl_baseline PRIVATE palvol_pipeline palvol_sim palvol_warnings ${PCL_LIBRARIES})
  else()
    message(STATUS "palvol: PCL not found: bench_pcl_baseline not built")
  endif()
endif()
