# Runs at install time (install(CODE) in CMakeLists.txt), when CMAKE_INSTALL_PREFIX is the
# install's own prefix: cmake --install --prefix X, or CPack's /usr. Installs abcd.yaml into
# that prefix's configuration directory and the units, their ExecStart= naming that
# prefix's daemon and configuration. The ABCD_* variables carry the configured values.
function(abcd_install_config_and_units)
  # GNUInstallDirs computes CMAKE_INSTALL_FULL_* from the prefix in force (/usr -> /etc,
  # /opt/X -> /etc/opt/X); LIBDIR is set first, or it asks for a target architecture.
  set(CMAKE_INSTALL_BINDIR "${ABCD_BINDIR}")
  set(CMAKE_INSTALL_SYSCONFDIR "${ABCD_SYSCONFDIR}")
  set(CMAKE_INSTALL_LIBDIR "${ABCD_LIBDIR}")
  include(GNUInstallDirs)

  file(INSTALL DESTINATION "${CMAKE_INSTALL_FULL_SYSCONFDIR}/abcd" TYPE FILE
       FILES "${ABCD_SOURCE_DIR}/config/abcd.yaml")
  set(units abcd.service abcd@.service)
  if(ABCD_WITH_BRIDGE)
    file(INSTALL DESTINATION "${CMAKE_INSTALL_FULL_SYSCONFDIR}/abcd" TYPE FILE
         FILES "${ABCD_SOURCE_DIR}/config/abcd-bridge.yaml")
    list(APPEND units abcd-bridge.service)
  endif()

  if(ABCD_SYSTEMD_UNIT_DIR)
    set(unit_dir "${ABCD_SYSTEMD_UNIT_DIR}")
  elseif(CMAKE_INSTALL_PREFIX MATCHES "^/(usr/?)?$" AND ABCD_SYSTEMD_SYSTEM_UNIT_DIR)
    set(unit_dir "${ABCD_SYSTEMD_SYSTEM_UNIT_DIR}")
  else()
    # systemd reads /usr/local/lib/systemd/system too; under another prefix the units stay
    # with the rest of that install, for `systemctl link` or a package to place.
    set(unit_dir "${CMAKE_INSTALL_PREFIX}/lib/systemd/system")
  endif()
  foreach(unit IN LISTS units)
    configure_file("${ABCD_SOURCE_DIR}/systemd/${unit}.in" "${ABCD_STAGING_DIR}/${unit}" @ONLY)
    file(INSTALL DESTINATION "${unit_dir}" TYPE FILE FILES "${ABCD_STAGING_DIR}/${unit}")
  endforeach()
  # file(INSTALL) lists what it installed in this scope; install_manifest.txt is the caller's.
  set(CMAKE_INSTALL_MANIFEST_FILES "${CMAKE_INSTALL_MANIFEST_FILES}" PARENT_SCOPE)
endfunction()
abcd_install_config_and_units()
