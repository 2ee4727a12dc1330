# The measuring pipeline: pure computation on frames. No I/O, no global state, no OpenCV.
add_library(palvol_pipeline
  src/types.cpp
  src/calibration.cpp
  src/imgproc.cpp
  src/pipeline.cpp
  src/deproject.cpp
  src/locate.cpp
  src/deck.cpp
  src/underside.cpp
  src/pallet.cpp
  src/reflection.cpp
  src/cluster.cpp
  src/voxel_method.cpp
  src/planes_method.cpp
  src/heightmap_method.cpp
  src/shadows.cpp
  src/faces.cpp
  src/placement.cpp
  src/pose_check.cpp
)
target_include_directories(palvol_pipeline PUBLIC include)
target_link_libraries(palvol_pipeline PUBLIC Eigen3::Eigen palvol_base PRIVATE palvol_warnings)
add_subdirectory(calibration)  # the PCL part only in host builds (docs/building.md)
# The per-pixel and per-cell loops are written for the vectoriser (docs/performance.md): -O3
# turns it on with its full cost model whatever the build type says (-O2 only vectorises the
# trivially cheap loops). The pipeline reads no errno and traps no floating-point exception, so
# the compiler may assume neither (it then if-converts float code inside loops). Every file of
# the steps, so a hot loop moved from one to another keeps its code.
set_source_files_properties(src/pipeline.cpp src/deproject.cpp src/locate.cpp src/deck.cpp src/underside.cpp src/pallet.cpp src/reflection.cpp
  src/cluster.cpp src/voxel_method.cpp src/planes_method.cpp src/heightmap_method.cpp src/shadows.cpp src/faces.cpp
  src/placement.cpp src/pose_check.cpp src/imgproc.cpp PROPERTIES COMPILE_OPTIONS "-O3;-fno-math-errno;-fno-trapping-math")
