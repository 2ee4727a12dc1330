# The vocabulary every floor shares (Result and its error, kNaN, median, the number formatter):
# header-only, no OS call, so the pure pipeline may use it without reaching the platform.
add_library(palvol_base INTERFACE)
target_include_directories(palvol_base INTERFACE include)
