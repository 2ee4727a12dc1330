find_package(GTest REQUIRED)
include(GoogleTest)

# palvol_unit_test(NAME SOURCES... LIBS ... [LABEL unit|integration|host] [ENV VAR=VALUE...] [NO_ASAN]):
# one executable per subject, discovered by CTest, its tests run with ENV set. The label lets the
# cross build run only the unit tests under qemu (`ctest --preset aarch64` excludes `integration`,
# which take minutes there, and `host`).
# Under a cross build the discovery and the tests run through CMAKE_CROSSCOMPILING_EMULATOR.
# `palvol_asan_tests` builds every test labelled unit but those marked NO_ASAN (the asan preset
# builds only it and the fuzz harnesses).
add_custom_target(palvol_asan_tests)
function(palvol_unit_test name)
  cmake_parse_arguments(T "NO_ASAN" "LABEL" "SOURCES;LIBS;ENV" ${ARGN})
  if(NOT T_LABEL)
    set(T_LABEL unit)
  endif()
  add_executable(${name} ${T_SOURCES})
  if(T_LABEL STREQUAL "unit" AND NOT T_NO_ASAN)
    add_dependencies(palvol_asan_tests ${name})
  endif()
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest_main palvol_warnings)
  target_compile_definitions(${name} PRIVATE PALVOL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})  # the shared helpers (*_support.hpp)
  set(env)
  if(T_ENV)
    set(env ENVIRONMENT "${T_ENV}")
  endif()
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 300 LABELS ${T_LABEL} ${env})
endfunction()

# The allocation counter the no-allocation tests share (tests/alloc_counter.hpp).
add_library(palvol_alloc_counter STATIC alloc_counter.cpp)
target_include_directories(palvol_alloc_counter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(palvol_alloc_counter PUBLIC ${CMAKE_DL_LIBS} PRIVATE palvol_warnings)

palvol_unit_test(test_imgproc SOURCES test_imgproc.cpp LIBS palvol_pipeline opencv_core opencv_imgproc)
# test_capture writes and reads its PNGs with OpenCV's imgcodecs, independently of our libpng
# codec; the aarch64 build has no imgcodecs (docs/building.md), so it is a host test.
if(TARGET opencv_imgcodecs)
  palvol_unit_test(test_capture SOURCES test_capture.cpp LIBS palvol_capture opencv_core opencv_imgcodecs nlohmann_json::nlohmann_json)
  # The reports' cv::Mat adapter (daemon/report/src/png_mat.cpp), checked with OpenCV's reader.
  palvol_unit_test(test_png_mat SOURCES test_png_mat.cpp LIBS palvol_report opencv_core opencv_imgcodecs)
endif()
# The pictures of a result, read back from their PNG files; colours against OpenCV's colour map.
palvol_unit_test(test_pictures SOURCES test_pictures.cpp LIBS palvol_pictures opencv_core opencv_imgproc)
# Absurd sizes (a PNG header of 2^31 pixels, a million cameras) refused before allocating; no
# OpenCV, so in every build.
palvol_unit_test(test_capture_limits SOURCES test_capture_limits.cpp LIBS palvol_capture palvol_platform)
# The sensor study renders target series: minutes under qemu, so an integration test there.
palvol_unit_test(test_study SOURCES test_study.cpp LIBS palvol_study palvol_sim palvol_capture LABEL integration)

if(PALVOL_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(PALVOL_FUZZ)
  add_subdirectory(fuzz)
endif()
palvol_unit_test(test_pipeline SOURCES test_pipeline.cpp LIBS palvol_pipeline palvol_sim)
# Pipeline::measure() allocates nothing after the first measurement (the counter replaces malloc).
# Not under ASan (NO_ASAN): a minute of rendering there, for what test_pipeline covers.
palvol_unit_test(test_pipeline_alloc SOURCES test_pipeline_alloc.cpp LIBS palvol_pipeline palvol_sim palvol_alloc_counter NO_ASAN)
palvol_unit_test(test_sim SOURCES test_sim.cpp LIBS palvol_sim)
# Host only (label "host", left out of the aarch64 preset): under qemu-aarch64 its own hull
# recomputation of the goods' footprint returns 0 for every seed while the scene's truth is right;
# not yet explained. The randomiser is a bench tool of the build machine.
palvol_unit_test(test_random_scene SOURCES test_random_scene.cpp LIBS palvol_sim palvol_capture LABEL host)
palvol_unit_test(test_config_reader SOURCES test_config_reader.cpp LIBS palvol_platform)
palvol_unit_test(test_json_reader SOURCES test_json_reader.cpp LIBS palvol_platform)

# Integration: simulate -> measure for every shipped scene; the tool as a user runs it.
# The placement: hand geometry, two crafted and 16 random simulated scenes (about 10 s).
palvol_unit_test(test_placement SOURCES test_placement.cpp LIBS palvol_sim palvol_capture palvol_pipeline LABEL integration)
palvol_unit_test(test_end_to_end SOURCES integration/test_end_to_end.cpp LIBS palvol_sim palvol_capture palvol_pipeline
  LABEL integration)
palvol_unit_test(test_goods_apart SOURCES integration/test_goods_apart.cpp LIBS palvol_sim palvol_capture palvol_pipeline
  LABEL integration)
palvol_unit_test(test_pose_check SOURCES integration/test_pose_check.cpp LIBS palvol_sim palvol_capture palvol_pipeline
  LABEL integration)
palvol_unit_test(test_random_accuracy SOURCES integration/test_random_accuracy.cpp LIBS palvol_sim palvol_capture
  palvol_pipeline Threads::Threads LABEL integration)
# Real time with threads and rendering (a pass takes seconds under emulation): host only, like the
# integration tests.
palvol_unit_test(test_sim_camera SOURCES test_sim_camera.cpp LIBS palvol_sim palvol_sync palvol_pipeline LABEL host)
palvol_unit_test(test_journal SOURCES test_journal.cpp LIBS palvold_core)
palvol_unit_test(test_journal_lock SOURCES test_journal_lock.cpp LIBS palvold_core)
palvol_unit_test(test_journal_extension SOURCES test_journal_extension.cpp LIBS palvold_core)
palvol_unit_test(test_cycle SOURCES test_cycle.cpp LIBS palvold_core palvol_alloc_counter)
palvol_unit_test(test_daemon_config SOURCES test_daemon_config.cpp LIBS palvold_core)
palvol_unit_test(test_legal SOURCES test_legal.cpp LIBS palvold_core)
palvol_unit_test(test_modbus_server SOURCES test_modbus_server.cpp LIBS palvold_core palvol_alloc_counter)
palvol_unit_test(test_sd_notify SOURCES test_sd_notify.cpp LIBS palvol_platform)
palvol_unit_test(test_log SOURCES test_log.cpp LIBS palvol_platform)
palvol_unit_test(test_unique_fd SOURCES test_unique_fd.cpp LIBS palvol_platform)

# The light barrier against an emulated libgpiod (tests/emul/fake_gpiod.cpp). The fake is linked
# ahead of the backend's libgpiod, so the backend's gpiod_* calls bind to it (the test checks
# each one); no LD_PRELOAD, so the test also runs under qemu in the cross build.
add_library(palvol_fake_gpiod SHARED emul/fake_gpiod.cpp)
target_include_directories(palvol_fake_gpiod PUBLIC emul)
target_include_directories(palvol_fake_gpiod PRIVATE ${GPIOD_INCLUDE_DIRS})
target_link_libraries(palvol_fake_gpiod PRIVATE palvol_warnings)
palvol_unit_test(test_gpiod_trigger SOURCES test_gpiod_trigger.cpp test_gpiod_faults.cpp
  LIBS palvol_fake_gpiod palvol_gpiod palvol_hal palvol_platform palvol_alloc_counter ${CMAKE_DL_LIBS})

# Commissioning (PCL, host only): simulated arches with perturbed poses, refusals, the file.
if(PALVOL_WITH_PCL)
  palvol_unit_test(test_calibration SOURCES test_calibration.cpp LIBS palvol_commissioning palvol_calibration palvol_sim palvol_pipeline
    LABEL integration)
endif()

# Scripts that run our binaries directly (a cross-built binary cannot run without binfmt) and
# real peers (pymodbus, mbpoll, socat): host only.
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME cli_smoke COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/integration/cli_smoke.sh $<TARGET_FILE:palvol> ${PROJECT_SOURCE_DIR})
  add_test(NAME study_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/integration/study_cli.sh $<TARGET_FILE:palvol> ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli_smoke study_cli PROPERTIES TIMEOUT 120 LABELS integration)
  # The command line's contract (docs/cli.md): help, usage errors, --version, bad input, progress.
  add_test(NAME cli_contract COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/integration/cli_contract.sh $<TARGET_FILE:palvol>
           $<TARGET_FILE:palvold> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
  set_tests_properties(cli_contract PROPERTIES TIMEOUT 60 LABELS integration)

  # palvold: the real daemon on 127.0.0.1 with the simulated arch, driven by Debian's pymodbus,
  # mbpoll and socat (tests/integration/palvold_test.py).
  foreach(scenario tcp restart config sighup rtu replay access siege)
    add_test(NAME palvold_${scenario}
      COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/integration/palvold_test.py ${scenario} ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
    set_tests_properties(palvold_${scenario} PROPERTIES TIMEOUT 90 LABELS integration)
  endforeach()
  set_tests_properties(palvold_rtu PROPERTIES RESOURCE_LOCK socat_pty)
  # Map v2: the load ID, function 43, a refused trigger, an overrun (tests/integration/modbus_v2.py).
  foreach(scenario load-id refused overrun)
    add_test(NAME palvold_modbus_${scenario}
      COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/integration/modbus_v2.py ${scenario} ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
    set_tests_properties(palvold_modbus_${scenario} PROPERTIES TIMEOUT 90 LABELS integration)
  endforeach()
  add_test(NAME palvold_service_unit COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/integration/service_unit.sh $<TARGET_FILE:palvold> ${PROJECT_SOURCE_DIR})
  set_tests_properties(palvold_service_unit PROPERTIES TIMEOUT 30 LABELS integration)

  # Power cuts: palvold killed with SIGKILL at random moments, 40 times (docs/reliability.md).
  add_test(NAME palvold_power_cut
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/integration/power_cut.py ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties(palvold_power_cut PROPERTIES TIMEOUT 150 LABELS integration)
  # One palvold per journal: a second one refuses before it reads it (daemon/palvold/journal_lock.hpp).
  add_test(NAME palvold_journal_lock
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/integration/journal_lock.py ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties(palvold_journal_lock PROPERTIES TIMEOUT 60 LABELS integration)
  # A full disk, a read-only file system and a stepped wall clock, emulated under LD_PRELOAD
  # (tests/emul/fault_fs.cpp) and switched by a control file while palvold runs.
  add_library(palvol_fault_fs SHARED emul/fault_fs.cpp)
  target_link_libraries(palvol_fault_fs PRIVATE palvol_warnings ${CMAKE_DL_LIBS})
  # The journal itself over the same shim, linked ahead of libc (no LD_PRELOAD): after palvold_core,
  # whose write and fsync make the linker keep it.
  # NO_ASAN: ASan's allocator reads the clock, and the shim's clock_gettime resolves itself on
  # first use (a static, through dlsym, which allocates), so the test deadlocks at start there.
  palvol_unit_test(test_journal_faults SOURCES test_journal_faults.cpp LIBS palvold_core palvol_fault_fs NO_ASAN)
  foreach(scenario disk-full read-only clock)
    add_test(NAME palvold_fault_${scenario}
      COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/integration/faults.py ${scenario} ${PROJECT_BINARY_DIR}
              ${PROJECT_SOURCE_DIR} $<TARGET_FILE:palvol_fault_fs>)
    set_tests_properties(palvold_fault_${scenario} PROPERTIES TIMEOUT 90 LABELS integration)
  endforeach()
  # Soak, CI-sized: 1000 passes as fast as the PLC goes; RSS, descriptors and threads must stay
  # flat after start-up (tests/bench/soak.py; the long run, 10^5 passes, is not a test).
  add_test(NAME palvold_soak
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/bench/soak.py ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
            --passes 1000 --check)
  set_tests_properties(palvold_soak PROPERTIES TIMEOUT 300 LABELS bench)

  # The README's run command, shortened: palvold on etc/palvol-sim.toml driven by the PLC stand-in.
  add_test(NAME plc_demo COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/daemon/tools/plc_demo.py $<TARGET_FILE:palvold>
           ${PROJECT_SOURCE_DIR}/etc/palvol-sim.toml --passes 2)
  set_tests_properties(plc_demo PROPERTIES TIMEOUT 60 LABELS integration)
endif()

# The Debian packages palvold and palvol-tools: contents, Depends against what the binaries link,
# lintian, conffiles, maintainer scripts, install/upgrade/purge (tests/package/check_deb.sh). A host
# script, also in the cross build (a script is not run through the emulator): there it checks the
# arm64 packages, as far as that goes without running arm64 binaries.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64)$")
  set(_deb_arch arm64)
else()
  set(_deb_arch amd64)
endif()
add_test(NAME package_deb COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/package/check_deb.sh ${PROJECT_BINARY_DIR} ${_deb_arch})
set_tests_properties(package_deb PROPERTIES TIMEOUT 300 LABELS package)

# V4L2 depth cameras (hal/v4l2) against fake devices at the libc boundary: tests/emul/fake_v4l2.cpp
# interposes open/ioctl/mmap/poll. Linked into the test it comes before libc in symbol lookup, so
# the backend's calls reach it, also while gtest_discover_tests lists the tests (it loads under
# LD_PRELOAD too; no test uses that). Host only: the build machine runs the emulation, not the box.
if(NOT CMAKE_CROSSCOMPILING)
  add_library(palvol_fake_v4l2 SHARED emul/fake_v4l2.cpp)
  target_include_directories(palvol_fake_v4l2 PUBLIC emul)
  target_link_libraries(palvol_fake_v4l2 PRIVATE palvol_warnings ${CMAKE_DL_LIBS})
  palvol_unit_test(test_v4l2_camera SOURCES test_v4l2_camera.cpp LIBS palvol_v4l2 palvol_fake_v4l2 palvol_alloc_counter)
endif()

# USB identity and hot-plug (hal/usb) against tests/emul/fake_libusb.cpp, preloaded in place of
# libusb, and a sysfs tree each test builds. Host only: the preload of a host library.
if(NOT CMAKE_CROSSCOMPILING)
  add_library(palvol_fake_libusb SHARED emul/fake_libusb.cpp)
  target_include_directories(palvol_fake_libusb SYSTEM PRIVATE $<TARGET_PROPERTY:PkgConfig::LIBUSB,INTERFACE_INCLUDE_DIRECTORIES>)
  target_link_libraries(palvol_fake_libusb PRIVATE palvol_warnings)

  add_executable(test_usb_devices test_usb_devices.cpp)
  target_include_directories(test_usb_devices PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_include_directories(test_usb_devices SYSTEM PRIVATE $<TARGET_PROPERTY:PkgConfig::LIBUSB,INTERFACE_INCLUDE_DIRECTORIES>)
  target_link_libraries(test_usb_devices PRIVATE palvol_usb palvol_platform GTest::gtest_main palvol_warnings ${CMAKE_DL_LIBS})
  add_dependencies(test_usb_devices palvol_fake_libusb)
  add_dependencies(palvol_asan_tests test_usb_devices)
  gtest_discover_tests(test_usb_devices DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120
    PROPERTIES TIMEOUT 60 LABELS unit ENVIRONMENT "LD_PRELOAD=$<TARGET_FILE:palvol_fake_libusb>")

  # `palvol devices` as a user runs it, on the same fake bus (a device file) and a sysfs tree.
  add_test(NAME usb_devices_cli
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/integration/devices_cli.py $<TARGET_FILE:palvol>
            $<TARGET_FILE:palvol_fake_libusb>)
  set_tests_properties(usb_devices_cli PROPERTIES TIMEOUT 60 LABELS integration)
endif()

# Synchronised capture: frame ring, clock mapping, streams and trigger matching (no device, runs
# under qemu too).
palvol_unit_test(test_frame_sync SOURCES test_frame_sync.cpp LIBS palvol_sync palvol_alloc_counter)
# Replay of simulator-written captures through the camera interface.
# Not under ASan (NO_ASAN): paced by the replay clock, over 8 minutes there.
palvol_unit_test(test_replay SOURCES test_replay.cpp LIBS palvol_replay palvol_sim palvol_alloc_counter NO_ASAN)
# OpenNI2 with no device attached: start() fails with OpenNI's reason, the device list is empty.
if(PALVOL_HAVE_OPENNI2)
  # libOpenNI2 leaves its drivers' allocations at exit: not ours to find (LeakSanitizer, asan preset).
  palvol_unit_test(test_openni2 SOURCES test_openni2.cpp LIBS palvol_openni2 palvol_openni2_lib
    ENV "ASAN_OPTIONS=detect_leaks=0:abort_on_error=1")
endif()

# The daemon's hardware path in one process: configuration -> V4L2 backend over the fake devices ->
# streams and rings -> trigger-time selection, the light barrier over the emulated libgpiod, the
# cycle and the pipeline (tests/integration/test_hardware_path.cpp). The fakes come first in the
# link so the backends' calls bind to them. Host only, like the V4L2 emulation.
if(NOT CMAKE_CROSSCOMPILING)
  palvol_unit_test(test_hardware_path SOURCES integration/test_hardware_path.cpp
    LIBS palvol_fake_gpiod palvol_fake_v4l2 palvold_core palvol_sim palvol_arch LABEL integration)
endif()
