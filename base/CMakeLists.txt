# The vocabulary every floor shares (Result and its error, kNaN, median, the number formatter,
# the version): header-only, no OS call, so the pure pipeline may use it without reaching the platform.
add_library(palvol_base INTERFACE)
target_include_directories(palvol_base INTERFACE include ${CMAKE_CURRENT_BINARY_DIR}/include)

# palvol/base/version.hpp: the project's version and the commit the tree was configured at.
set(PALVOL_BUILD_COMMIT unknown)
find_package(Git QUIET)
if(GIT_FOUND AND EXISTS ${PROJECT_SOURCE_DIR}/.git)
  execute_process(COMMAND ${GIT_EXECUTABLE} describe --always --dirty WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                  OUTPUT_VARIABLE _commit OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE _git_rc)
  if(_git_rc EQUAL 0 AND _commit)
    set(PALVOL_BUILD_COMMIT ${_commit})
  endif()
endif()
configure_file(version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/include/palvol/base/version.hpp @ONLY)
