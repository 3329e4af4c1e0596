cmake_minimum_required(VERSION 3.25)
project(abcd VERSION 0.1.0 DESCRIPTION "Adaptive binary control daemon" LANGUAGES CXX)

# Off for users' and distributions' builds, which must not break on a new compiler's new
# warning; scripts/build (developers, CI) turns it on.
option(ABCD_WERROR "Treat compiler warnings as errors" OFF)
option(ABCD_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(ABCD_BUILD_TESTS "Build the GoogleTest suites" ON)
option(ABCD_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(ABCD_FUZZ "Build the libFuzzer targets (needs clang)" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

include(GNUInstallDirs)

find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SocketCan REQUIRED IMPORTED_TARGET libsocketcan)
pkg_check_modules(Systemd REQUIRED IMPORTED_TARGET libsystemd)
# abcd-bridge only (MQTT, Modbus TCP): without them the rest builds and the bridge is left out.
pkg_check_modules(Mosquitto IMPORTED_TARGET libmosquitto)
pkg_check_modules(Modbus IMPORTED_TARGET libmodbus)
find_package(spdlog REQUIRED)

# Compile options shared by every target of the project, carried by an interface target.
# No -Wnull-dereference: GCC 12 reports it inside libstdc++'s vector relocation (reached
# from CLI11); clang-tidy's path-sensitive analyzer checks null dereferences instead.
add_library(abcd_options INTERFACE)
target_compile_options(abcd_options INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wsign-conversion -Wnon-virtual-dtor
  -Wold-style-cast -Woverloaded-virtual -Wdouble-promotion
  $<$<BOOL:${ABCD_WERROR}>:-Werror>)
if(ABCD_SANITIZE)
  target_compile_options(abcd_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                                                -fno-sanitize-recover=all)
  target_link_options(abcd_options INTERFACE -fsanitize=address,undefined)
endif()
# The fuzzers are guided by the coverage of the code they test, the library's included.
if(ABCD_FUZZ)
  target_compile_options(abcd_options INTERFACE -fsanitize=fuzzer-no-link)
endif()

add_subdirectory(src)

if(ABCD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(ABCD_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(ABCD_FUZZ)
  add_subdirectory(fuzz)
endif()

install(DIRECTORY config/scenarios DESTINATION ${CMAKE_INSTALL_DATADIR}/abcd)
install(FILES docs/abcd.dbc DESTINATION ${CMAKE_INSTALL_DATADIR}/abcd)
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR} FILES_MATCHING PATTERN "*.md")

# The units for this tree's own checks (tests/systemd/verify-units), naming the configured
# prefix.
foreach(unit abcd.service abcd@.service)
  configure_file(systemd/${unit}.in systemd/${unit} @ONLY)
endforeach()
# The configuration and the installed units, whose ExecStart= names the daemon and the
# configuration, follow the prefix of the install itself (cmake --install --prefix, CPack's
# /usr), not the configured one: cmake/install-config-and-units.cmake works them out then.
# The units go where systemd looks: for prefix /usr where pkg-config systemd says, otherwise
# PREFIX/lib/systemd/system, unless ABCD_SYSTEMD_UNIT_DIR names a directory.
pkg_get_variable(ABCD_SYSTEMD_SYSTEM_UNIT_DIR systemd systemdsystemunitdir)
set(ABCD_SYSTEMD_UNIT_DIR "" CACHE PATH
    "Where to install the units (empty: from the install's prefix and pkg-config systemd)")
install(CODE "
  set(ABCD_SOURCE_DIR [[${PROJECT_SOURCE_DIR}]])
  set(ABCD_STAGING_DIR [[${PROJECT_BINARY_DIR}/systemd/install]])
  set(ABCD_BINDIR [[${CMAKE_INSTALL_BINDIR}]])
  set(ABCD_SYSCONFDIR [[${CMAKE_INSTALL_SYSCONFDIR}]])
  set(ABCD_LIBDIR [[${CMAKE_INSTALL_LIBDIR}]])
  set(ABCD_SYSTEMD_SYSTEM_UNIT_DIR [[${ABCD_SYSTEMD_SYSTEM_UNIT_DIR}]])
  set(ABCD_SYSTEMD_UNIT_DIR [[${ABCD_SYSTEMD_UNIT_DIR}]])
  set(ABCD_WITH_BRIDGE $<TARGET_EXISTS:abcd-bridge>)
  include([[${PROJECT_SOURCE_DIR}/cmake/install-config-and-units.cmake]])")
install(FILES systemd/80-can0.network config/lift-station.yaml config/pump-station.yaml
        DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples)

# A Debian package: cpack -G DEB in the build tree (docs/development.md, "Packaging"). It
# installs with prefix /usr into a staging DESTDIR whatever this tree's prefix is, so that
# the install-time paths above (the conffile in /etc, ExecStart= in /usr/bin) are the
# package's.
set(CPACK_GENERATOR DEB)
set(CPACK_SET_DESTDIR ON)
set(CPACK_INSTALL_PREFIX /usr)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_PACKAGE_NAME abcd)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "abcd developers <abcd@example.invalid>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "adaptive binary control daemon: a constant pump speed from two float switches over CAN")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "can-utils")
# The conffiles: abcd's configuration, and abcd-bridge's where the bridge is built.
set(ABCD_CONFFILES "/etc/abcd/abcd.yaml\n")
if(TARGET abcd-bridge)
  string(APPEND ABCD_CONFFILES "/etc/abcd/abcd-bridge.yaml\n")
endif()
file(WRITE ${PROJECT_BINARY_DIR}/packaging/conffiles "${ABCD_CONFFILES}")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA "${PROJECT_SOURCE_DIR}/packaging/postinst;${PROJECT_BINARY_DIR}/packaging/conffiles")
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
