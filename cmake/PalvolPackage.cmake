# install() rules and the two Debian packages (cpack -G DEB, one package per component):
#
#   palvold_<version>_<arch>.deb       the daemon, its unit, udev rules, system user, the default
#                                      configuration and the simulated arch's files; no PCL, no OpenCV
#   palvol-tools_<version>_<arch>.deb  the palvol command (PCL in host builds, OpenCV), its docs
#
#   cmake --build --preset default && cpack --preset default    # build/palvold_0.2.0_amd64.deb, ...
#   cmake --workflow --preset deb-aarch64                       # build-aarch64/palvold_0.2.0_arm64.deb, ...
#
# Depends come from dpkg-shlibdeps (the arm64 libraries' shlibs/symbols files in a cross build,
# from the :arm64 packages .ci/setup --aarch64 installs), plus what the maintainer scripts call.
# palvol-tools recommends palvold, whose /etc/palvol holds the scenes `palvol bench` reads by
# default and the configuration `palvol record/devices --config` read; it works without it.
# Layout and maintainer scripts: docs/building.md.

set(PALVOL_ETC_DIR /etc/palvol)
set(PALVOL_UNIT_DIR /lib/systemd/system)
set(PALVOL_UDEV_DIR /lib/udev/rules.d)
set(_src ${PROJECT_SOURCE_DIR})
set(_pkg ${PROJECT_BINARY_DIR}/packaging)

# --- palvold --------------------------------------------------------------------------------
install(TARGETS palvold RUNTIME DESTINATION bin COMPONENT palvold)
install(FILES ${_src}/etc/palvold.service DESTINATION ${PALVOL_UNIT_DIR} COMPONENT palvold)
install(FILES ${_src}/etc/udev/70-palvol.rules DESTINATION ${PALVOL_UDEV_DIR} COMPONENT palvold)
install(FILES ${_src}/etc/sysusers.d/palvol.conf DESTINATION lib/sysusers.d COMPONENT palvold)
# /etc/palvol: the default configuration (the simulated arch, packaging/palvold.toml), the arch
# and the scenes it names, and the examples. All conffiles: an upgrade keeps a site's edits.
install(FILES ${_src}/packaging/palvold.toml DESTINATION ${PALVOL_ETC_DIR} COMPONENT palvold)
file(GLOB _palvol_arch RELATIVE ${_src}/etc CONFIGURE_DEPENDS ${_src}/etc/arch/*.toml)
file(GLOB _palvol_scenes RELATIVE ${_src}/etc CONFIGURE_DEPENDS ${_src}/etc/scenes/*.json)
# The small files the docs' commands use (a box, a calibration, a replay configuration: docs/cli.md).
file(GLOB _palvol_examples RELATIVE ${_src}/etc CONFIGURE_DEPENDS ${_src}/etc/examples/*)
set(_palvol_conffiles "${PALVOL_ETC_DIR}/palvold.toml\n")
foreach(f IN LISTS _palvol_arch _palvol_scenes _palvol_examples)
  get_filename_component(_dir "${f}" DIRECTORY)
  install(FILES ${_src}/etc/${f} DESTINATION ${PALVOL_ETC_DIR}/${_dir} COMPONENT palvold)
  string(APPEND _palvol_conffiles "${PALVOL_ETC_DIR}/${f}\n")
endforeach()
# Examples a site copies: its own configuration, and the unit's drop-ins (SCHED_FIFO, the PLC
# network) for /etc/systemd/system/palvold.service.d/ (not installed where systemd would read them).
install(FILES ${_src}/etc/palvol-site.example.toml DESTINATION share/doc/palvold/examples COMPONENT palvold)
file(GLOB _palvol_dropins CONFIGURE_DEPENDS ${_src}/etc/palvold.service.d/*.conf)
install(FILES ${_palvol_dropins} DESTINATION share/doc/palvold/examples/palvold.service.d COMPONENT palvold)
install(FILES ${_src}/README.md ${_src}/docs/config.md ${_src}/docs/modbus.md ${_src}/docs/hardware.md
        DESTINATION share/doc/palvold COMPONENT palvold)

# --- palvol-tools ---------------------------------------------------------------------------
install(TARGETS palvol RUNTIME DESTINATION bin COMPONENT tools)
file(GLOB _palvol_docs CONFIGURE_DEPENDS ${_src}/docs/*.md)
install(FILES ${_src}/README.md ${_palvol_docs} DESTINATION share/doc/palvol-tools COMPONENT tools)

# --- both: changelog, copyright, manual pages, lintian overrides ----------------------------
# A native package (version without a Debian revision): the changelog is changelog.gz.
# Manual pages from the binaries' own --help and --version (help2man), run through the
# emulator in a cross build (qemu-aarch64, as ctest does), dated by the changelog's last entry.
find_program(PALVOL_HELP2MAN help2man REQUIRED)
find_program(PALVOL_GZIP gzip REQUIRED)
execute_process(COMMAND dpkg-parsechangelog -l ${_src}/packaging/changelog -S Timestamp OUTPUT_VARIABLE _changelog_epoch
                OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
string(REPLACE ";" " " _emulator "${CMAKE_CROSSCOMPILING_EMULATOR}")
add_custom_command(OUTPUT ${_pkg}/changelog.gz
  COMMAND ${CMAKE_COMMAND} -E copy ${_src}/packaging/changelog ${_pkg}/changelog
  COMMAND ${PALVOL_GZIP} -9nf ${_pkg}/changelog
  DEPENDS ${_src}/packaging/changelog VERBATIM)
set(_package_files ${_pkg}/changelog.gz)
foreach(m "palvold;8;palvold;pallet load volume appliance daemon"
          "palvol;1;tools;measure, simulate, calibrate and inspect pallet load volumes")
  list(GET m 0 bin)
  list(GET m 1 section)
  list(GET m 2 component)
  list(GET m 3 name)
  # help2man runs one program: this script is it, the binary (under the emulator) behind it.
  file(GENERATE OUTPUT ${_pkg}/run/${bin} CONTENT "#!/bin/sh\nexec ${_emulator} $<TARGET_FILE:${bin}> \"$@\"\n"
       FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
  add_custom_command(OUTPUT ${_pkg}/man/${bin}.${section}.gz
    COMMAND ${CMAKE_COMMAND} -E env SOURCE_DATE_EPOCH=${_changelog_epoch}
            ${PALVOL_HELP2MAN} --no-info --section ${section} --name ${name} --output ${_pkg}/man/${bin}.${section} ${_pkg}/run/${bin}
    COMMAND ${PALVOL_GZIP} -9nf ${_pkg}/man/${bin}.${section}
    DEPENDS ${bin} ${_pkg}/run/${bin} VERBATIM)
  install(FILES ${_pkg}/man/${bin}.${section}.gz DESTINATION share/man/man${section} COMPONENT ${component})
  list(APPEND _package_files ${_pkg}/man/${bin}.${section}.gz)
endforeach()
add_custom_target(palvol_package_files ALL DEPENDS ${_package_files})
install(FILES ${_pkg}/changelog.gz ${_src}/packaging/copyright DESTINATION share/doc/palvold COMPONENT palvold)
install(FILES ${_pkg}/changelog.gz ${_src}/packaging/copyright DESTINATION share/doc/palvol-tools COMPONENT tools)

# --- cpack ----------------------------------------------------------------------------------
file(WRITE ${_pkg}/palvold/conffiles "${_palvol_conffiles}")
foreach(s postinst prerm postrm)
  configure_file(${_src}/packaging/palvold.${s} ${_pkg}/palvold/${s} COPYONLY
                 FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
endforeach()

if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64)$")
  set(_deb_arch arm64)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set(_deb_arch amd64)
else()
  set(_deb_arch ${CMAKE_SYSTEM_PROCESSOR})
endif()
# dpkg-shlibdeps looks for libraries of the architecture it is told (DEB_HOST_ARCH, else the
# build machine's): in a cross build, cpack is told the target's (cmake/PalvolCPackEnv.cmake.in).
configure_file(${_src}/cmake/PalvolCPackEnv.cmake.in ${_pkg}/PalvolCPackEnv.cmake @ONLY)
set(CPACK_PROJECT_CONFIG_FILE ${_pkg}/PalvolCPackEnv.cmake)

set(CPACK_GENERATOR DEB)
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_ALL palvold tools)
set(CPACK_PACKAGE_NAME palvol)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
# The maintainer's address: example.com until the project has a domain (lintian accepts it; a
# host without a dot, such as localhost, is its bogus-mail-host error).
set(PALVOL_PACKAGE_CONTACT "palvol maintainers <maintainers@palvol.example.com>" CACHE STRING "Maintainer of the Debian packages")
set(CPACK_PACKAGE_CONTACT "${PALVOL_PACKAGE_CONTACT}")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES TRUE)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # <package>_<version>_<arch>.deb
set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE ${_deb_arch})  # dpkg --print-architecture would say the host's
set(CPACK_DEBIAN_PACKAGE_SOURCE palvol)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION TRUE)
# Before 0.2.0 one package, palvol, held both binaries and /etc/palvol: both packages take its
# files over and apt removes it.
set(CPACK_DEBIAN_PACKAGE_BREAKS "palvol (<< 0.2.0~)")
set(CPACK_DEBIAN_PACKAGE_REPLACES "palvol (<< 0.2.0~)")

set(CPACK_DEBIAN_PALVOLD_PACKAGE_NAME palvold)
# adduser: postinst makes the system user. deb-systemd-helper and deb-systemd-invoke come from
# init-system-helpers, which is Essential in Debian 12.
set(CPACK_DEBIAN_PALVOLD_PACKAGE_DEPENDS adduser)
set(CPACK_DEBIAN_PALVOLD_PACKAGE_CONTROL_EXTRA
  ${_pkg}/palvold/conffiles ${_pkg}/palvold/postinst ${_pkg}/palvold/prerm ${_pkg}/palvold/postrm)
set(CPACK_COMPONENT_PALVOLD_DESCRIPTION
"pallet load volume appliance: the daemon
palvold measures the volume and the length, width and height of a pallet's
load under an arch of depth cameras and hands every result to the PLC over
Modbus TCP or RTU. Each result is journaled, with a checksum and on disk,
before it is published, so a restart loses nothing the PLC has not taken.
.
This package holds the daemon, its systemd unit, the udev rules that give the
palvol system user the cameras, the light barrier's GPIO chip and the serial
line, and a default configuration that runs on the simulated arch, so the
PLC side can be commissioned before the cameras are mounted.")

set(CPACK_DEBIAN_TOOLS_PACKAGE_NAME palvol-tools)
set(CPACK_DEBIAN_TOOLS_PACKAGE_RECOMMENDS palvold)
set(CPACK_COMPONENT_TOOLS_DESCRIPTION
"pallet load volume appliance: the palvol command
palvol measures depth captures offline, simulates the arch of depth cameras,
benchmarks the accuracy against the scenes' ground truth, studies the
cameras' precision, lists the USB cameras, records captures from palvold's
cameras and reads palvold's journal. Host builds also commission the arch
(calibration, with PCL).")
include(CPack)
