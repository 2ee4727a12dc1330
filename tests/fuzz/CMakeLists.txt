# libFuzzer harnesses, one per reader of outside data (docs/reliability.md, "Fuzzing"). Built with
# PALVOL_FUZZ=ON (the asan preset): the libraries carry libFuzzer's coverage instrumentation, and
# each harness links libFuzzer's main.
#
# CTest runs each for PALVOL_FUZZ_SECONDS over its seed corpus (corpus/<name>/, read only) and a
# corpus in the build tree, fuzz/<name>/corpus/ (what it finds is kept there between runs); any
# crash, leak, sanitizer report or failed property fails the test and leaves the input in
# fuzz/<name>/artifacts/ of the build tree. Labelled `fuzz`.
# With a fixed seed (-seed=1) a run on a fresh tree (CI's) explores the same way each time, so a
# red run is the change's; campaign.sh explores with fresh seeds.
set(PALVOL_FUZZ_SECONDS 10 CACHE STRING "Seconds each fuzz_* CTest test runs its harness")

add_custom_target(palvol_fuzzers)  # every harness
function(palvol_fuzzer name)
  cmake_parse_arguments(F "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp)
  add_dependencies(palvol_fuzzers ${name})
  target_link_libraries(${name} PRIVATE ${F_LIBS} palvol_warnings)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE PALVOL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set(work ${PROJECT_BINARY_DIR}/fuzz/${name})
  file(MAKE_DIRECTORY ${work}/corpus ${work}/artifacts)
  # -rss_limit_mb/-malloc_limit_mb: an input that makes a reader allocate more than a real file
  # could ask for is a finding. -timeout: one input taking seconds is one too.
  add_test(NAME ${name}
    COMMAND $<TARGET_FILE:${name}> -max_total_time=${PALVOL_FUZZ_SECONDS} -seed=1 -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=1024
            -dict=${CMAKE_CURRENT_SOURCE_DIR}/${name}.dict -artifact_prefix=${work}/artifacts/ -print_final_stats=1
            ${work}/corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}
    WORKING_DIRECTORY ${work})
  math(EXPR budget "${PALVOL_FUZZ_SECONDS} + 120")
  set_tests_properties(${name} PROPERTIES LABELS fuzz TIMEOUT ${budget})
endfunction()

palvol_fuzzer(fuzz_capture LIBS palvol_capture)
palvol_fuzzer(fuzz_png LIBS palvol_capture)
palvol_fuzzer(fuzz_scene LIBS palvol_sim)
palvol_fuzzer(fuzz_arch LIBS palvol_arch)
palvol_fuzzer(fuzz_config LIBS palvold_core)
palvol_fuzzer(fuzz_calibration LIBS palvol_arch)
palvol_fuzzer(fuzz_journal LIBS palvold_core)
palvol_fuzzer(fuzz_modbus LIBS palvold_core)
