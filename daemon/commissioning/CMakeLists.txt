# palvol_commissioning: commissioning in the simulator for `palvol calibrate demo`, the accuracy
# bench's --calibration and the tests: the installer's scenes, perturbed poses, simulated clicks,
# and simulate -> perturb -> calibrate. Host only, like the PCL algorithms it drives
# (palvol_calibration, pipeline/calibration/); docs/calibration.md.
if(PALVOL_WITH_PCL)
  add_library(palvol_commissioning STATIC src/commissioning.cpp)
  target_include_directories(palvol_commissioning PUBLIC include)
  target_link_libraries(palvol_commissioning
    PUBLIC palvol_calibration palvol_sim palvol_arch palvol_capture palvol_platform
    PRIVATE palvol_warnings)
endif()
