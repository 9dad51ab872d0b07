# What `cmake --install` puts where, relative to the prefix (GNUInstallDirs; the .deb uses /usr):
#   bin/tandem                                  the launcher, its layout line filled in
#   libexec/tandem/tandem_*, plot_*.sh          every service and tool, the plot scripts, and
#                                               tandem_media.so (OpenCV's videoio, imgcodecs)
#   share/tandem/profiles/, supervisord.conf    what `tandem up`/`sim`/`replay` read
#   share/tandem/lcmtypes/*.lcm                 the message definitions
#   share/tandem/examples/load_log.py           a log into plain Python lists
#   lib/systemd/system/                         tandem@.service, tandem-logger.service, tandem.target,
#                                               tandem-arm-pc.target, tandem-robot-pc.target (the two hosts)
#   share/java/tandem_lcmtypes.jar              the types for lcm-spy (when Java built it)
#   include/tandem/*.hpp                        lcm-gen's C++ headers
#   lib/cmake/tandem/                           find_package(tandem CONFIG): tandem::lcmtypes
#   lib/python3/dist-packages/                  tandem/ (lcm-gen -p types), tandem_lcmlog.py (reader)
#   share/bash-completion/completions/tandem
include(CMakePackageConfigHelpers)

set(TANDEM_INSTALL_LIBEXECDIR ${CMAKE_INSTALL_LIBEXECDIR}/tandem)
set(TANDEM_INSTALL_DATADIR ${CMAKE_INSTALL_DATADIR}/tandem)
set(TANDEM_INSTALL_JAR ${CMAKE_INSTALL_DATADIR}/java/tandem_lcmtypes.jar)
set(TANDEM_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/tandem)
set(TANDEM_INSTALL_PYTHONDIR lib/python3/dist-packages CACHE STRING
  "where the Python types and log reader go, relative to the prefix (Debian's python3 reads /usr/lib/python3/dist-packages)")
set(TANDEM_INSTALL_SYSTEMDDIR lib/systemd/system CACHE STRING "systemd units, relative to the prefix")
set(TANDEM_INSTALL_COMPLETIONDIR ${CMAKE_INSTALL_DATADIR}/bash-completion/completions)

# every executable target defined under DIR and its subfolders (services/, tools/: not the tests)
function(tandem_executables_in dir out)
  get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  set(found)
  foreach(t ${targets})
    get_target_property(type ${t} TYPE)
    if(type STREQUAL "EXECUTABLE")
      list(APPEND found ${t})
    endif()
  endforeach()
  foreach(d ${subdirs})
    tandem_executables_in(${d} sub)
    list(APPEND found ${sub})
  endforeach()
  set(${out} ${found} PARENT_SCOPE)
endfunction()
tandem_executables_in(${CMAKE_SOURCE_DIR}/services service_programs)
tandem_executables_in(${CMAKE_SOURCE_DIR}/tools tool_programs)
install(TARGETS ${service_programs} ${tool_programs} RUNTIME DESTINATION ${TANDEM_INSTALL_LIBEXECDIR})
# the camera's video and image module goes beside them: media() looks in the executable's folder
install(TARGETS tandem_media LIBRARY DESTINATION ${TANDEM_INSTALL_LIBEXECDIR})
install(PROGRAMS tools/plot_log.sh tools/plot_interaction.sh DESTINATION ${TANDEM_INSTALL_LIBEXECDIR})

install(DIRECTORY deploy/profiles/ DESTINATION ${TANDEM_INSTALL_DATADIR}/profiles FILES_MATCHING PATTERN "*.yaml")
install(FILES deploy/supervisord.conf DESTINATION ${TANDEM_INSTALL_DATADIR})
install(DIRECTORY lcmtypes/ DESTINATION ${TANDEM_INSTALL_DATADIR}/lcmtypes FILES_MATCHING PATTERN "*.lcm")
install(PROGRAMS python/examples/load_log.py DESTINATION ${TANDEM_INSTALL_DATADIR}/examples)
install(FILES tools/tandem.bash-completion DESTINATION ${TANDEM_INSTALL_COMPLETIONDIR} RENAME tandem)

# The launcher and the systemd units name installed paths: written at install time, when the
# prefix is known (`cmake --install --prefix P` may change it; cpack installs with DESTDIR and
# the package's prefix), by cmake/InstallConfigure.cmake into the build folder, then installed.
# The launcher gets its folders relative to its own, so a staged or moved install still runs.
file(RELATIVE_PATH launcher_to_libexec /p/${CMAKE_INSTALL_BINDIR} /p/${TANDEM_INSTALL_LIBEXECDIR})
file(RELATIVE_PATH launcher_to_data /p/${CMAKE_INSTALL_BINDIR} /p/${TANDEM_INSTALL_DATADIR})
file(RELATIVE_PATH launcher_to_jar /p/${CMAKE_INSTALL_BINDIR} /p/${TANDEM_INSTALL_JAR})
set(install_gen ${CMAKE_BINARY_DIR}/install-gen)
install(CODE "
  set(TANDEM_SOURCE_DIR \"${CMAKE_SOURCE_DIR}\")
  set(TANDEM_GEN_DIR \"${install_gen}\")
  set(TANDEM_LAUNCHER_LAYOUT \"${launcher_to_libexec} ${launcher_to_data} ${launcher_to_jar} ${PROJECT_VERSION}\")
  set(TANDEM_INSTALL_LIBEXECDIR \"${TANDEM_INSTALL_LIBEXECDIR}\")
  set(TANDEM_INSTALL_DATADIR \"${TANDEM_INSTALL_DATADIR}\")
  include(\"${CMAKE_SOURCE_DIR}/cmake/InstallConfigure.cmake\")")
install(PROGRAMS ${install_gen}/tandem DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES ${install_gen}/tandem@.service ${install_gen}/tandem-logger.service deploy/systemd/tandem.target
  deploy/systemd/tandem-arm-pc.target deploy/systemd/tandem-robot-pc.target DESTINATION ${TANDEM_INSTALL_SYSTEMDDIR})

# the types: C++ headers, the CMake package, Python, Java
get_property(lcm_cpp_dir GLOBAL PROPERTY TANDEM_LCM_CPP_DIR)
get_property(lcm_python_dir GLOBAL PROPERTY TANDEM_LCM_PYTHON_DIR)
get_property(lcm_jar GLOBAL PROPERTY TANDEM_LCM_JAR)
install(DIRECTORY ${lcm_cpp_dir}/tandem DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
install(TARGETS tandem_lcmtypes EXPORT tandemTargets)
install(EXPORT tandemTargets NAMESPACE tandem:: DESTINATION ${TANDEM_INSTALL_CMAKEDIR})
configure_package_config_file(cmake/tandemConfig.cmake.in ${CMAKE_BINARY_DIR}/tandemConfig.cmake
  INSTALL_DESTINATION ${TANDEM_INSTALL_CMAKEDIR} PATH_VARS TANDEM_INSTALL_DATADIR TANDEM_INSTALL_PYTHONDIR)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/tandemConfigVersion.cmake COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_BINARY_DIR}/tandemConfig.cmake ${CMAKE_BINARY_DIR}/tandemConfigVersion.cmake
  DESTINATION ${TANDEM_INSTALL_CMAKEDIR})
install(DIRECTORY ${lcm_python_dir}/tandem DESTINATION ${TANDEM_INSTALL_PYTHONDIR} FILES_MATCHING PATTERN "*.py")
install(FILES python/tandem_lcmlog.py DESTINATION ${TANDEM_INSTALL_PYTHONDIR})
if(lcm_jar)
  install(FILES ${lcm_jar} DESTINATION ${CMAKE_INSTALL_DATADIR}/java)
endif()
