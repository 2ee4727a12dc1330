cmake_minimum_required(VERSION 3.25)
# C is enabled because PCL's VTK config asks for the MPI C component (see docs/building.md).
project(palvol VERSION 0.2.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 23)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

option(PALVOL_BUILD_TESTS "Build unit and integration tests" ON)
option(PALVOL_BUILD_BENCH "Build benchmarks" ON)
# libFuzzer harnesses for the readers of outside data (tests/fuzz, docs/reliability.md); clang only.
# Every target gets libFuzzer's coverage instrumentation, so the harnesses see the readers' edges.
option(PALVOL_FUZZ "Build the libFuzzer harnesses (clang)" OFF)
if(PALVOL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "PALVOL_FUZZ=ON needs clang (libFuzzer); use the asan preset")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
# PCL is used only off the measuring path (commissioning, and the PCL baseline benchmark), on the
# host: Debian's libpcl-dev:arm64 cannot be installed beside the host's (docs/building.md).
if(CMAKE_CROSSCOMPILING)
  set(_pcl_default OFF)
else()
  set(_pcl_default ON)
endif()
option(PALVOL_WITH_PCL "Build the parts that need PCL (host only: commissioning, bench_pcl_baseline)" ${_pcl_default})
if(CMAKE_CROSSCOMPILING)
  message(STATUS "palvol: cross build for ${CMAKE_SYSTEM_PROCESSOR}: pipeline, simulator, palvol tool and unit tests; "
    "PCL left out (only commissioning needs it, and that runs on the host; docs/building.md)")
  if(PALVOL_WITH_PCL)
    message(FATAL_ERROR "PALVOL_WITH_PCL=ON is not supported in a cross build: there is no arm64 PCL that installs beside the host's")
  endif()
endif()

# Warnings are errors in our code only; third-party headers come in as SYSTEM.
add_library(palvol_warnings INTERFACE)
target_compile_options(palvol_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
  -Wno-sign-conversion -Werror)
# GCC 12 at -O3 (Release) reports -Wrestrict and -Warray-bounds inside libstdc++'s inlined
# std::string and std::vector copies that cannot happen (GCC bugs 105329 and 107852, fixed in 13):
# there they stay warnings, so a Release build shows them and still builds.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(palvol_warnings INTERFACE $<$<CONFIG:Release>:-Wno-error=restrict -Wno-error=array-bounds>)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(PalvolOpenCV)  # find_package(OpenCV) on the host; arm64 runtime libraries when cross-building
find_package(nlohmann_json 3 REQUIRED)
find_package(PNG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)

add_subdirectory(base)
add_subdirectory(platform)
add_subdirectory(pipeline)
add_subdirectory(hal)
add_subdirectory(daemon)

if(PALVOL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

include(PalvolPackage)  # install() rules and cpack (DEB), docs/building.md
