# palvold's parts as a library, so unit tests link the same code the daemon runs.
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
add_library(palvold_core STATIC
  palvold/config.cpp
  palvold/cycle.cpp
  palvold/journal.cpp
  palvold/journal_lock.cpp
  palvold/journal_record.cpp
  palvold/legal.cpp
  palvold/modbus_frame.cpp
  palvold/modbus_ident.cpp
  palvold/modbus_server.cpp
  palvold/modbus_rtu.cpp
  palvold/registers.cpp
  palvold/arch_source.cpp
  palvold/assembly.cpp
  palvold/evidence.cpp
  palvold/calibration_watch.cpp
)
target_include_directories(palvold_core PUBLIC palvold)
target_link_libraries(palvold_core
  PUBLIC palvol_sim palvol_pipeline palvol_platform palvol_usb palvol_gpiod palvol_v4l2 palvol_sync palvol_replay
         palvol_arch palvol_pictures PkgConfig::MODBUS
  PRIVATE palvol_warnings)
if(TARGET palvol_openni2)
  target_link_libraries(palvold_core PUBLIC palvol_openni2)
  target_compile_definitions(palvold_core PRIVATE PALVOL_WITH_OPENNI2_BACKEND=1)
endif()

# palvold: the appliance (docs/config.md, docs/modbus.md).
add_executable(palvold palvold/main.cpp)
# No palvol_report: palvold loads no OpenCV; its evidence pictures come from palvol_pictures.
target_link_libraries(palvold PRIVATE palvold_core palvol_capture palvol_warnings)

# The tools' libraries: the sensor study, the pictures (the only OpenCV user), commissioning in
# the simulator (host only: PCL).
add_subdirectory(study)
add_subdirectory(report)
add_subdirectory(commissioning)

# palvol: the command-line tool (measure, simulate, bench, demo, study, journal, calibrate, devices,
# record). It parses arguments, calls the libraries and prints.
add_executable(palvol
  tools/main.cpp
  tools/cli.cpp
  tools/progress.cpp
  tools/cmd_measure.cpp
  tools/cmd_bench.cpp
  tools/random_bench.cpp
  tools/cmd_journal.cpp
  tools/cmd_devices.cpp
  tools/cmd_record.cpp
  tools/cmd_study.cpp
)
target_compile_definitions(palvol PRIVATE PALVOL_DEFAULT_DATA_DIR="${PROJECT_SOURCE_DIR}/etc")
target_link_libraries(palvol PRIVATE
  palvol_study palvol_report palvol_arch palvol_sim palvol_capture palvol_pipeline palvol_platform palvold_core
  palvol_usb palvol_warnings nlohmann_json::nlohmann_json)
# Commissioning needs PCL, which only the host build has (docs/building.md).
if(TARGET palvol_commissioning)
  target_sources(palvol PRIVATE tools/cmd_calibrate.cpp)
  target_link_libraries(palvol PRIVATE palvol_commissioning)
  target_compile_definitions(palvol PRIVATE PALVOL_WITH_CALIBRATION=1)
else()
  target_compile_definitions(palvol PRIVATE PALVOL_WITH_CALIBRATION=0)
endif()

# The README's run command: the appliance (palvold on etc/palvol-sim.toml) driven over Modbus by a
# PLC stand-in for a few passes, each printed with its error against the scene's ground truth.
add_custom_target(demo
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/plc_demo.py $<TARGET_FILE:palvold>
          ${PROJECT_SOURCE_DIR}/etc/palvol-sim.toml --passes 6
  DEPENDS palvold
  WORKING_DIRECTORY ${PROJECT_BINARY_DIR}
  USES_TERMINAL)
