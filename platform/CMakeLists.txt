add_library(palvol_platform
  src/files.cpp
  src/config_reader.cpp
  src/json_reader.cpp
  src/crc32.cpp
  src/sd_notify.cpp
  src/log.cpp
  src/realtime.cpp
)
target_include_directories(palvol_platform PUBLIC include)
# json_reader.hpp reads nlohmann::json values: the (header-only) library is part of its interface.
target_link_libraries(palvol_platform PUBLIC palvol_base nlohmann_json::nlohmann_json PRIVATE palvol_warnings PkgConfig::TOMLPP)
