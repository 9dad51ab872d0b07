# `cpack` in the build folder: build/tandem_<version>_<arch>.deb (CPack's DEB generator), the
# install of cmake/Install.cmake under /usr. Runtime libraries become Depends through
# dpkg-shlibdeps (dpkg-dev); the tools the launcher runs beside the executables are Recommends.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME tandem)
set(CPACK_PACKAGE_VENDOR tandem)
set(CPACK_PACKAGE_CONTACT "tandem maintainers <tandem@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "tandem: the vision/EKF mobile manipulator cell as LCM services, with its tools")
set(CPACK_PACKAGE_DESCRIPTION "LCM services of the tandem cell (simulated world, sensors, EKF, vision, switch, arm), the tandem launcher and log tools, the message types for C++ (CMake package tandem::lcmtypes), Python (lcm-gen types and a pure-Python log reader) and Java (lcm-spy).")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# stripped executables, as Debian ships them (about a third of the unstripped size)
set(CPACK_STRIP_FILES ON)
# bash for the launcher; lcm-logger (liblcm-bin) for record and up; gnuplot for plot,
# supervisord for up; python3 for the Python types, reader and example
set(CPACK_DEBIAN_PACKAGE_DEPENDS "bash")
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "liblcm-bin, supervisor, gnuplot-nox, python3, bash-completion")
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "liblcm-java, libjchart2d-java, default-jre-headless, liblcm-dev")
# installed with DESTDIR and the package's prefix, so the files written at install time
# (cmake/InstallConfigure.cmake: launcher, systemd units) name /usr, not the staging folder
set(CPACK_SET_DESTDIR ON)
set(CPACK_INSTALL_PREFIX /usr)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
# Python writes __pycache__ beside the modules when root imports them; they go with the package
configure_file(${CMAKE_SOURCE_DIR}/cmake/deb-prerm.in ${CMAKE_BINARY_DIR}/deb/prerm @ONLY
  FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${CMAKE_BINARY_DIR}/deb/prerm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
