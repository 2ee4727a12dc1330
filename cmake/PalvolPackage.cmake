# install() rules and the Debian package (cpack -G DEB): palvol_<version>_<arch>.deb.
#
#   cmake --build --preset default && cpack --preset default    # build/palvol_0.1.0_amd64.deb
#   cmake --workflow --preset deb-aarch64                       # build-aarch64/palvol_0.1.0_arm64.deb
#
# Layout: binaries in /usr/bin, the arch and scene files in /etc/palvol (conffiles: an upgrade
# keeps a site's calibrated arch), docs in /usr/share/doc/palvol, the system user from
# /usr/lib/sysusers.d/palvol.conf or postinst (adduser --system). The daemon, its systemd unit
# and its udev rules are installed when they exist in the tree (palvold is developed beside this).

# Absolute paths for what Debian puts outside the prefix.
set(PALVOL_ETC_DIR /etc/palvol)
set(PALVOL_UNIT_DIR /lib/systemd/system)
set(PALVOL_UDEV_DIR /lib/udev/rules.d)

install(TARGETS palvol RUNTIME DESTINATION bin)
if(TARGET palvold)
  install(TARGETS palvold RUNTIME DESTINATION bin)
endif()

# Config files: listed here once, installed, and declared conffiles.
file(GLOB _palvol_arch RELATIVE ${PROJECT_SOURCE_DIR}/etc CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/etc/arch/*.toml)
file(GLOB _palvol_scenes RELATIVE ${PROJECT_SOURCE_DIR}/etc CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/etc/scenes/*.json)
file(GLOB _palvol_etc_top RELATIVE ${PROJECT_SOURCE_DIR}/etc CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/etc/*.toml)
set(_palvol_conffiles "")
foreach(f IN LISTS _palvol_arch _palvol_scenes _palvol_etc_top)
  get_filename_component(_dir "${f}" DIRECTORY)
  install(FILES ${PROJECT_SOURCE_DIR}/etc/${f} DESTINATION ${PALVOL_ETC_DIR}/${_dir})
  string(APPEND _palvol_conffiles "${PALVOL_ETC_DIR}/${f}\n")
endforeach()

# The daemon's unit and udev rules, when their branch has landed: etc/palvold.service,
# etc/*.rules or etc/udev/*.rules.
if(EXISTS ${PROJECT_SOURCE_DIR}/etc/palvold.service)
  install(FILES ${PROJECT_SOURCE_DIR}/etc/palvold.service DESTINATION ${PALVOL_UNIT_DIR})
endif()
# The unit's optional drop-ins (SCHED_FIFO, the PLC network): examples a site copies to
# /etc/systemd/system/palvold.service.d/, so not installed where systemd would read them.
file(GLOB _palvol_dropins CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/etc/palvold.service.d/*.conf)
if(_palvol_dropins)
  install(FILES ${_palvol_dropins} DESTINATION share/doc/palvol/palvold.service.d)
endif()
file(GLOB _palvol_udev CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/etc/*.rules ${PROJECT_SOURCE_DIR}/etc/udev/*.rules)
if(_palvol_udev)
  install(FILES ${_palvol_udev} DESTINATION ${PALVOL_UDEV_DIR})
endif()

install(FILES ${PROJECT_SOURCE_DIR}/packaging/sysusers.conf DESTINATION lib/sysusers.d RENAME palvol.conf)
file(GLOB _palvol_docs CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/docs/*.md)
install(FILES ${PROJECT_SOURCE_DIR}/README.md ${_palvol_docs} DESTINATION share/doc/palvol)

# --- cpack ----------------------------------------------------------------------------------
file(WRITE ${PROJECT_BINARY_DIR}/packaging/conffiles "${_palvol_conffiles}")
foreach(s postinst prerm postrm)
  file(COPY ${PROJECT_SOURCE_DIR}/packaging/${s} DESTINATION ${PROJECT_BINARY_DIR}/packaging
       FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
endforeach()

if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64)$")
  set(_deb_arch arm64)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set(_deb_arch amd64)
else()
  set(_deb_arch ${CMAKE_SYSTEM_PROCESSOR})
endif()

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME palvol)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "palvol maintainers <palvol@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Pallet load volume from an arch of depth cameras")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # palvol_<version>_<arch>.deb
set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE ${_deb_arch})  # dpkg --print-architecture would say the host's
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
# Stated, not computed by dpkg-shlibdeps: the same list for both architectures, from the
# libraries the binaries link (ldd).
set(_palvol_deps "adduser, libc6 (>= 2.36), libstdc++6 (>= 12), libgcc-s1, libopencv-core406, libopencv-imgproc406, libpng16-16, libtomlplusplus3, libmodbus5")
if(PALVOL_WITH_PCL)  # the host build's palvol calibrate
  string(APPEND _palvol_deps ", libpcl-common1.13, libpcl-kdtree1.13, libpcl-search1.13, libpcl-sample-consensus1.13, libpcl-segmentation1.13, libpcl-registration1.13")
endif()
set(CPACK_DEBIAN_PACKAGE_DEPENDS "${_palvol_deps}")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
  ${PROJECT_BINARY_DIR}/packaging/conffiles ${PROJECT_BINARY_DIR}/packaging/postinst
  ${PROJECT_BINARY_DIR}/packaging/prerm ${PROJECT_BINARY_DIR}/packaging/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION TRUE)
set(CPACK_STRIP_FILES TRUE)
set(CPACK_PACKAGE_FILE_NAME palvol_${PROJECT_VERSION}_${_deb_arch})  # the same, for generators without DEB-DEFAULT
include(CPack)
