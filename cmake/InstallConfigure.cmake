# Run by `cmake --install` (cmake/Install.cmake): writes into TANDEM_GEN_DIR the files that name
# installed paths, for the prefix of this install (CMAKE_INSTALL_PREFIX as the install sees it):
#   tandem                      tools/tandem with its INSTALLED_LAYOUT line filled in
#   tandem@.service, tandem-logger.service   deploy/systemd/*.in with the installed paths
set(prefix "${CMAKE_INSTALL_PREFIX}")
# GNU's rule for the two folders outside the prefix: /usr keeps its configuration in /etc and
# its logs in /var, any other prefix under itself
if(prefix STREQUAL "/usr")
  set(TANDEM_SYSCONFDIR /etc)
  set(TANDEM_LOGDIR /var/log/tandem)
else()
  set(TANDEM_SYSCONFDIR "${prefix}/etc")
  set(TANDEM_LOGDIR "${prefix}/var/log/tandem")
endif()
set(TANDEM_LIBEXECDIR "${prefix}/${TANDEM_INSTALL_LIBEXECDIR}")
set(TANDEM_DATADIR "${prefix}/${TANDEM_INSTALL_DATADIR}")

file(READ "${TANDEM_SOURCE_DIR}/tools/tandem" launcher)
set(empty_layout "\nINSTALLED_LAYOUT=()\n")
string(FIND "${launcher}" "${empty_layout}" at)
if(at EQUAL -1)
  message(FATAL_ERROR "tools/tandem has no line 'INSTALLED_LAYOUT=()' to fill in")
endif()
string(REPLACE "${empty_layout}" "\nINSTALLED_LAYOUT=(${TANDEM_LAUNCHER_LAYOUT})\n" launcher "${launcher}")
file(WRITE "${TANDEM_GEN_DIR}/tandem" "${launcher}")

foreach(unit tandem@.service tandem-logger.service)
  configure_file("${TANDEM_SOURCE_DIR}/deploy/systemd/${unit}.in" "${TANDEM_GEN_DIR}/${unit}" @ONLY)
endforeach()
