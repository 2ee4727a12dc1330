add_library(palvol_platform
  src/files.cpp
  src/config_reader.cpp
  src/crc32.cpp
  src/sd_notify.cpp
  src/log.cpp
  src/realtime.cpp
)
target_include_directories(palvol_platform PUBLIC include)
target_link_libraries(palvol_platform PUBLIC palvol_base PRIVATE palvol_warnings PkgConfig::TOMLPP)
