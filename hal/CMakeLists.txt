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
# The camera interface every backend implements.
add_library(palvol_hal depth_camera.cpp)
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
