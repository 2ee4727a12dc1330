# Capture directories (docs/capture-format.md): read and written by the tools, the replay camera
# and the simulator. PNG through libpng (hal/capture/png.cpp), the manifest through nlohmann::json.
add_library(palvol_capture
  capture/capture_io.cpp
  capture/png.cpp
)
target_include_directories(palvol_capture PUBLIC include)
target_link_libraries(palvol_capture
  PUBLIC palvol_pipeline palvol_platform
  PUBLIC opencv_core
  PRIVATE palvol_warnings nlohmann_json::nlohmann_json PNG::PNG)

# The simulated arch: scenes, arch layout, renderer with sensor models.
# The device interfaces every backend implements (cameras, the pallet-present trigger) and the
# software trigger.
add_library(palvol_hal depth_camera.cpp trigger.cpp)
target_include_directories(palvol_hal PUBLIC include)
target_link_libraries(palvol_hal PUBLIC palvol_pipeline palvol_platform PRIVATE palvol_warnings)

add_library(palvol_sim
  sim/sim_camera.cpp
  sim/scene.cpp
  sim/arch.cpp
  sim/renderer.cpp
)
target_include_directories(palvol_sim PUBLIC include)
target_link_libraries(palvol_sim
  PUBLIC palvol_hal palvol_capture palvol_pipeline palvol_platform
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
