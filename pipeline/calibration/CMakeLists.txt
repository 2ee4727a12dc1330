# Commissioning an arch (docs/calibration.md): the algorithms that compute a calibration.
# The commissioning itself is offline, so PCL is allowed here, and only here, inside
# src/pcl_backend.cpp; the public header has no PCL types. Host builds only.
if(PALVOL_WITH_PCL)
  find_package(PCL 1.13 REQUIRED COMPONENTS common kdtree search sample_consensus segmentation registration)
  add_library(palvol_calibration
    src/calibration.cpp
    src/pcl_backend.cpp
    src/relevel.cpp
  )
  target_include_directories(palvol_calibration PUBLIC include)
  target_link_libraries(palvol_calibration
    PUBLIC palvol_pipeline Eigen3::Eigen
    PRIVATE palvol_warnings ${PCL_LIBRARIES})
  # PCL's headers warn under our flags: SYSTEM, and only for the backend.
  target_include_directories(palvol_calibration SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_compile_definitions(palvol_calibration PRIVATE ${PCL_DEFINITIONS})
  # GCC 12 reports a false -Warray-bounds inside Eigen's SSE code as inlined from PCL's templates
  # (not our code, but it lands in our translation unit): off for this one file.
  set_source_files_properties(src/pcl_backend.cpp PROPERTIES COMPILE_OPTIONS "-Wno-array-bounds")
endif()
