# palvol_pictures: the pictures of a result (false-colour depth, the top view, the stamp), drawn
# without OpenCV: palvold's evidence and `palvol measure --report` both draw with it.
add_library(palvol_pictures STATIC src/picture.cpp src/picture_tables.cpp src/result_pictures.cpp)
target_include_directories(palvol_pictures PUBLIC include)
target_link_libraries(palvol_pictures PUBLIC palvol_capture palvol_pipeline palvol_base PRIVATE palvol_warnings)

# palvol_report: the pictures the tools draw (measurement reports, the sensor study's maps and
# sweep plot, the calibration check's fused views) and the cv::Mat -> PNG adapter. The only place
# the tools use OpenCV, and the only place its exceptions are caught (src/opencv_boundary.hpp);
# palvold links none of it (it draws its evidence with palvol_pictures).
add_library(palvol_report STATIC
  src/png_mat.cpp
  src/measurement_report.cpp
  src/study_pictures.cpp
  src/fused_views.cpp
)
target_include_directories(palvol_report PUBLIC include)
# png_mat.hpp takes a cv::Mat: OpenCV core is part of the interface, imgproc is not.
target_link_libraries(palvol_report
  PUBLIC palvol_pictures palvol_study palvol_capture palvol_pipeline palvol_base opencv_core
  PRIVATE palvol_warnings opencv_imgproc)
