# Capture directories (docs/capture-format.md): read and written by the tools, the replay camera
# and the simulator. PNG through libpng (hal/capture/png.cpp), the manifest through nlohmann::json.
# No OpenCV: palvold links this, and libopencv_core would map (and mlockall pin) LAPACK, BLAS, TBB
# and X11 libraries; the reports adapt cv::Mat in daemon/report/src/png_mat.cpp.
add_library(palvol_capture
  capture/capture_io.cpp
  capture/png.cpp
)
target_include_directories(palvol_capture PUBLIC include)
target_link_libraries(palvol_capture
  PUBLIC palvol_pipeline palvol_platform
  PRIVATE palvol_warnings nlohmann_json::nlohmann_json PNG::PNG)

# The simulated arch: scenes, arch layout, renderer with sensor models.
# The device interfaces every backend implements (cameras, the pallet-present trigger) and the
# software trigger.
add_library(palvol_hal depth_camera.cpp trigger.cpp)
target_include_directories(palvol_hal PUBLIC include)
target_link_libraries(palvol_hal PUBLIC palvol_pipeline palvol_platform PRIVATE palvol_warnings)

# The arch as files describe it (docs/arch-format.md, docs/calibration.md): the cameras' kinds,
# intrinsics and poses, the working volume, and the calibration and commissioning files. Every
# backend's cameras and the simulator are built from it.
add_library(palvol_arch arch/arch.cpp arch/calibration_file.cpp)
target_include_directories(palvol_arch PUBLIC include)
target_link_libraries(palvol_arch
  PUBLIC palvol_pipeline palvol_platform
  PRIVATE palvol_warnings nlohmann_json::nlohmann_json)

add_library(palvol_sim
  sim/sim_arch.cpp
  sim/scene.cpp
  sim/renderer.cpp
  sim/random_scene.cpp
  sim/knock.cpp
)
target_include_directories(palvol_sim PUBLIC include)
target_link_libraries(palvol_sim
  PUBLIC palvol_hal palvol_arch palvol_capture palvol_pipeline palvol_platform
  PRIVATE palvol_warnings nlohmann_json::nlohmann_json)

# V4L2 depth cameras (Z16/Y16 over raw ioctls and mmap'ed buffers); docs/hardware.md.
add_library(palvol_v4l2 v4l2/v4l2_camera.cpp)
target_include_directories(palvol_v4l2 PUBLIC include)
target_link_libraries(palvol_v4l2 PUBLIC palvol_hal palvol_platform PRIVATE palvol_warnings)

# The light barrier on a GPIO line (libgpiod 1.6, the v1 API): debounce, second barrier, camera
# trigger output (docs/hardware.md). GLOBAL: tests/ links the backend, and with it libgpiod.
pkg_check_modules(GPIOD REQUIRED IMPORTED_TARGET GLOBAL libgpiod)
add_library(palvol_gpiod gpiod/gpiod_trigger.cpp)
target_include_directories(palvol_gpiod PUBLIC include)
target_link_libraries(palvol_gpiod PUBLIC palvol_hal palvol_platform PRIVATE palvol_warnings PkgConfig::GPIOD)

# USB identity of the cameras (serial / port path -> role -> /dev/videoN) and hot-plug reporting.
# GLOBAL: tests/emul/fake_libusb.cpp compiles against the same libusb.h.
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET GLOBAL libusb-1.0)
add_library(palvol_usb usb/usb_devices.cpp)
target_include_directories(palvol_usb PUBLIC include)
target_link_libraries(palvol_usb PUBLIC palvol_hal palvol_platform PRIVATE PkgConfig::LIBUSB palvol_warnings)

# Synchronised capture (docs/hardware.md "Synchronised capture"): a frame ring per camera filled
# by a streaming thread, device clocks mapped onto the monotonic clock, frames matched to a trigger.
find_package(Threads REQUIRED)
add_library(palvol_sync
  sync/frame_ring.cpp
  sync/clock_mapper.cpp
  sync/camera_stream.cpp
  sync/capture_sync.cpp
)
target_include_directories(palvol_sync PUBLIC include)
target_link_libraries(palvol_sync PUBLIC palvol_hal Threads::Threads PRIVATE palvol_warnings)

# Recorded captures played back as cameras (docs/hardware.md "Replay").
add_library(palvol_replay replay/replay.cpp)
target_include_directories(palvol_replay PUBLIC include)
target_link_libraries(palvol_replay PUBLIC palvol_hal palvol_capture Threads::Threads PRIVATE palvol_warnings)

# The Asus Xtion Pro / Pro Live through Debian's libopenni2 (docs/hardware.md "OpenNI2 (Asus Xtion)").
# AUTO builds it when the headers and the library for the target are there; in a cross build that
# means libopenni2-dev:arm64 (.ci/setup --aarch64 installs it). Found by path, not by pkg-config:
# Debian's libopenni2.pc lives in /usr/share/pkgconfig, so it would be found for any architecture.
set(PALVOL_WITH_OPENNI2 AUTO CACHE STRING "Build the OpenNI2 camera backend: ON, OFF or AUTO (when libopenni2 is found)")
set_property(CACHE PALVOL_WITH_OPENNI2 PROPERTY STRINGS ON OFF AUTO)
set(PALVOL_HAVE_OPENNI2 OFF)
if(PALVOL_WITH_OPENNI2)  # AUTO and ON
  find_path(OPENNI2_INCLUDE_DIR OpenNI.h PATH_SUFFIXES openni2)
  find_library(OPENNI2_LIBRARY OpenNI2)
  if(OPENNI2_INCLUDE_DIR AND OPENNI2_LIBRARY)
    set(PALVOL_HAVE_OPENNI2 ON)
    message(STATUS "palvol: OpenNI2 backend (palvol_openni2) built with ${OPENNI2_LIBRARY}")
  elseif(PALVOL_WITH_OPENNI2 STREQUAL "ON")
    message(FATAL_ERROR "PALVOL_WITH_OPENNI2=ON but libopenni2 was not found for ${CMAKE_SYSTEM_PROCESSOR} "
      "(headers: ${OPENNI2_INCLUDE_DIR}, library: ${OPENNI2_LIBRARY}); install libopenni2-dev")
  else()
    message(STATUS "palvol: OpenNI2 backend left out: libopenni2 not found for ${CMAKE_SYSTEM_PROCESSOR} "
      "(headers: ${OPENNI2_INCLUDE_DIR}, library: ${OPENNI2_LIBRARY}; install libopenni2-dev)")
  endif()
else()
  message(STATUS "palvol: OpenNI2 backend left out: PALVOL_WITH_OPENNI2=${PALVOL_WITH_OPENNI2}")
endif()
set(PALVOL_HAVE_OPENNI2 ${PALVOL_HAVE_OPENNI2} PARENT_SCOPE)
if(PALVOL_HAVE_OPENNI2)
  add_library(palvol_openni2_lib UNKNOWN IMPORTED GLOBAL)
  set_target_properties(palvol_openni2_lib PROPERTIES IMPORTED_LOCATION ${OPENNI2_LIBRARY}
    INTERFACE_INCLUDE_DIRECTORIES ${OPENNI2_INCLUDE_DIR})
  add_library(palvol_openni2 openni2/openni2_camera.cpp)
  target_include_directories(palvol_openni2 PUBLIC include)
  target_link_libraries(palvol_openni2 PUBLIC palvol_sync PRIVATE palvol_openni2_lib palvol_warnings)
endif()
