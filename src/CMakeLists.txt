# The one library that the daemon, the tools and the tests link.
add_library(abcd
  config/controller_params.cpp
  can/interface_control.cpp
  canopen/cia401_device.cpp
  canopen/configuration.cpp
  canopen/eds.cpp
  canopen/emcy.cpp
  canopen/heartbeat_producer.cpp
  canopen/node_manager.cpp
  canopen/object_dictionary.cpp
  protocol/cia301.cpp
  canopen/sdo_client.cpp
  canopen/sdo_server.cpp
  can/layout.cpp
  can/signal.cpp
  can/socket.cpp
  config/yaml_reader.cpp
  control/adaptive_controller.cpp
  control/baselines.cpp
  control/float_diagnosis.cpp
  control/flow_estimate.cpp
  control/limit_forecast.cpp
  control/identification.cpp
  bridge/bridge.cpp
  bridge/modbus_request.cpp
  daemon/config.cpp
  daemon/frames.cpp
  daemon/loop.cpp
  daemon/loop_set.cpp
  daemon/nodes.cpp
  daemon/runner.cpp
  daemon/socket_bus.cpp
  daemon/state_file.cpp
  daemon/state_store.cpp
  plant/plant.cpp
  plant/power.cpp
  plant/switches.cpp
  sim/emulator.cpp
  sim/flow_check.cpp
  sim/plot.cpp
  sim/report.cpp
  sim/scenario.cpp
  sim/simulator.cpp
  sim/sweep.cpp
  sim/field_sweep.cpp
  util/clock.cpp
  programs/exit_codes.cpp
  util/posix.cpp
  util/reactor.cpp
)
add_library(abcd::abcd ALIAS abcd)
target_include_directories(abcd PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(abcd
  PUBLIC yaml-cpp nlohmann_json::nlohmann_json
  PRIVATE Boost::boost PkgConfig::SocketCan spdlog::spdlog abcd_options)
target_compile_features(abcd PUBLIC cxx_std_20)
# The version every program's --version gives (and help2man its man page): the project's
# one version, which the package carries too (CPACK_PACKAGE_VERSION).
target_compile_definitions(abcd PUBLIC ABCD_VERSION="${PROJECT_VERSION}")
find_package(Threads REQUIRED)
target_link_libraries(abcd PUBLIC Threads::Threads)  # the state store's writer thread

# No clock reads earlier than this source's date (docs/daemon.md, "State file"): a state
# stamped before it was stamped by an unset clock. SOURCE_DATE_EPOCH when set (reproducible
# builds), else the last commit's date, else the time of configuring.
if(DEFINED ENV{SOURCE_DATE_EPOCH})
  set(ABCD_SOURCE_DATE $ENV{SOURCE_DATE_EPOCH})
else()
  find_package(Git QUIET)
  if(GIT_FOUND)
    execute_process(COMMAND ${GIT_EXECUTABLE} log -1 --format=%ct
                    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                    OUTPUT_VARIABLE ABCD_SOURCE_DATE OUTPUT_STRIP_TRAILING_WHITESPACE
                    RESULT_VARIABLE git_status ERROR_QUIET)
    if(NOT git_status EQUAL 0)
      unset(ABCD_SOURCE_DATE)
    endif()
  endif()
  if(NOT ABCD_SOURCE_DATE MATCHES "^[0-9]+$")
    string(TIMESTAMP ABCD_SOURCE_DATE "%s" UTC)
  endif()
endif()
if(NOT ABCD_SOURCE_DATE MATCHES "^[0-9]+$")
  message(FATAL_ERROR "SOURCE_DATE_EPOCH is not a Unix time: ${ABCD_SOURCE_DATE}")
endif()
set_source_files_properties(daemon/state_file.cpp PROPERTIES
                            COMPILE_DEFINITIONS ABCD_SOURCE_DATE=${ABCD_SOURCE_DATE})

add_executable(abcd-sim bin/abcd_sim.cpp)
target_link_libraries(abcd-sim PRIVATE abcd::abcd CLI11::CLI11 abcd_options)

# The daemon; the library owns the target name abcd.
add_executable(abcd-daemon bin/abcd.cpp)
set_target_properties(abcd-daemon PROPERTIES OUTPUT_NAME abcd)
target_link_libraries(abcd-daemon PRIVATE abcd::abcd CLI11::CLI11 spdlog::spdlog
                                          PkgConfig::Systemd abcd_options)

add_executable(abcd-plant bin/abcd_plant.cpp)
target_link_libraries(abcd-plant PRIVATE abcd::abcd CLI11::CLI11 abcd_options)

install(TARGETS abcd-daemon abcd-sim abcd-plant RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(Mosquitto_FOUND AND Modbus_FOUND)
  # The bridge's network I/O is in the library too, where libmosquitto and libmodbus are.
  target_sources(abcd PRIVATE bridge/modbus_server.cpp bridge/mqtt_client.cpp bridge/service.cpp)
  target_link_libraries(abcd PRIVATE PkgConfig::Mosquitto PkgConfig::Modbus)
  add_executable(abcd-bridge bin/abcd_bridge.cpp)
  target_link_libraries(abcd-bridge PRIVATE abcd::abcd CLI11::CLI11 spdlog::spdlog
                                            PkgConfig::Mosquitto PkgConfig::Modbus abcd_options)
  install(TARGETS abcd-bridge RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
else()
  message(STATUS "libmosquitto or libmodbus not found: abcd-bridge is not built "
                 "(apt-get install libmosquitto-dev libmodbus-dev)")
endif()

# Man pages from each program's own --help (help2man) and the sections in man/*.h2m.
find_program(ABCD_HELP2MAN help2man REQUIRED)
set(ABCD_MAN_abcd "adaptive binary control daemon")
set(ABCD_MAN_abcd-plant "tank and float-switch emulator on a CAN bus, for abcd")
set(ABCD_MAN_abcd-sim "closed-loop simulator of abcd's controller, on-off and PI control")
set(ABCD_MAN_abcd-bridge "abcd's state and commands over MQTT, with Home Assistant discovery")
set(ABCD_MAN_PROGRAMS abcd-daemon:abcd:8 abcd-plant:abcd-plant:1 abcd-sim:abcd-sim:1)
if(TARGET abcd-bridge)
  list(APPEND ABCD_MAN_PROGRAMS abcd-bridge:abcd-bridge:1)
endif()
foreach(program IN LISTS ABCD_MAN_PROGRAMS)
  string(REPLACE ":" ";" parts ${program})
  list(GET parts 0 target)
  list(GET parts 1 name)
  list(GET parts 2 section)
  set(summary ${ABCD_MAN_${name}})
  set(page ${PROJECT_BINARY_DIR}/man/${name}.${section})
  set(program_file $<TARGET_FILE:${target}>)
  if(CMAKE_CROSSCOMPILING_EMULATOR)
    # help2man runs the program itself: a cross-built one through the emulator.
    list(JOIN CMAKE_CROSSCOMPILING_EMULATOR " " emulator)
    set(program_file ${PROJECT_BINARY_DIR}/man/run/${name})
    file(
      GENERATE
      OUTPUT ${program_file}
      CONTENT "#!/bin/sh\nexec ${emulator} $<TARGET_FILE:${target}> \"$@\"\n"
      FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ
                       WORLD_EXECUTE)
  endif()
  add_custom_command(
    OUTPUT ${page}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/man
    COMMAND ${ABCD_HELP2MAN} --no-info --section=${section} --name=${summary}
            --include=${PROJECT_SOURCE_DIR}/man/${name}.h2m --output=${page} ${program_file}
    DEPENDS ${target} ${PROJECT_SOURCE_DIR}/man/${name}.h2m
    VERBATIM)
  list(APPEND ABCD_MAN_PAGES ${page})
  install(FILES ${page} DESTINATION ${CMAKE_INSTALL_MANDIR}/man${section})
endforeach()
add_custom_target(abcd-man ALL DEPENDS ${ABCD_MAN_PAGES})
