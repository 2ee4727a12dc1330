# palvol_study: the sensor study of the paper's §2 (Figs. 4-11) behind `palvol study`: per-pixel
# precision and accuracy of one camera over capture directories, interference between two runs,
# and the distance sweep on the simulated sensors. Numbers only (the pictures are palvol_report's);
# tool path, allocates per study.
add_library(palvol_study STATIC src/study.cpp)
target_include_directories(palvol_study PUBLIC include)
target_link_libraries(palvol_study
  PUBLIC palvol_sim palvol_arch palvol_capture palvol_pipeline palvol_base
  PRIVATE palvol_warnings)
