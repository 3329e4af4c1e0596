# The layers (cmake/layers.cmake: what each may use, and the order), each a library
# abcd_LAYER (alias abcd::LAYER) of the sources in src/LAYER, linked to the layers the table
# gives it: PUBLIC where its headers include them, PRIVATE where only its sources do.
include(${PROJECT_SOURCE_DIR}/cmake/layers.cmake)
abcd_layer_table_errors(ABCD_LAYER_TABLE_ERRORS)
if(ABCD_LAYER_TABLE_ERRORS)
  list(JOIN ABCD_LAYER_TABLE_ERRORS "\n" ABCD_LAYER_TABLE_ERRORS)
  message(FATAL_ERROR "${ABCD_LAYER_TABLE_ERRORS}")
endif()

# Before any layer compiles, every include in src/LAYER and include/abcd/LAYER is held to the
# table (cmake/check-layers.cmake; CTest's layers.includes runs the same check): a wrong one
# fails the build.
file(GLOB_RECURSE ABCD_LAYER_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/*
     ${PROJECT_SOURCE_DIR}/include/abcd/*)
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/layers.checked
  COMMAND ${CMAKE_COMMAND} -DABCD_SOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DABCD_STAMP=${CMAKE_CURRENT_BINARY_DIR}/layers.checked
          -P ${PROJECT_SOURCE_DIR}/cmake/check-layers.cmake
  DEPENDS ${ABCD_LAYER_FILES} ${PROJECT_SOURCE_DIR}/cmake/layers.cmake
          ${PROJECT_SOURCE_DIR}/cmake/check-layers.cmake
  COMMENT "Checking each layer's includes against cmake/layers.cmake"
  VERBATIM)
add_custom_target(abcd_layer_check ALL DEPENDS ${CMAKE_CURRENT_BINARY_DIR}/layers.checked)

# abcd_layer(LAYER [SOURCES...]): the library of one layer, of sources in src/LAYER only
# (none: a header-only layer, an interface library).
function(abcd_layer layer)
  foreach(source IN LISTS ARGN)
    if(NOT source MATCHES "^${layer}/")
      message(FATAL_ERROR "${source} is not in src/${layer}: add it to its own layer")
    endif()
  endforeach()
  if(ARGN)
    add_library(abcd_${layer} STATIC ${ARGN})
    set(public PUBLIC)
    set(private PRIVATE)
    target_link_libraries(abcd_${layer} PRIVATE abcd_options)
    add_dependencies(abcd_${layer} abcd_layer_check)
  else()
    add_library(abcd_${layer} INTERFACE)
    set(public INTERFACE)
    set(private INTERFACE)
  endif()
  add_library(abcd::${layer} ALIAS abcd_${layer})
  target_include_directories(abcd_${layer} ${public}
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_features(abcd_${layer} ${public} cxx_std_20)
  foreach(used IN LISTS ABCD_LAYER_${layer}_PUBLIC)
    target_link_libraries(abcd_${layer} ${public} abcd_${used})
  endforeach()
  foreach(used IN LISTS ABCD_LAYER_${layer}_PRIVATE)
    target_link_libraries(abcd_${layer} ${private} abcd_${used})
  endforeach()
endfunction()

find_package(Threads REQUIRED)

abcd_layer(core)

abcd_layer(protocol
  protocol/cia301.cpp
)

abcd_layer(util
  util/clock.cpp
  util/posix.cpp
  util/reactor.cpp
)
target_link_libraries(abcd_util PRIVATE Threads::Threads)  # pthread_sigmask

abcd_layer(can
  can/interface_control.cpp
  can/layout.cpp
  can/signal.cpp
  can/socket.cpp
)
target_link_libraries(abcd_can PRIVATE PkgConfig::SocketCan)

abcd_layer(control
  control/adaptive_controller.cpp
  control/baselines.cpp
  control/float_diagnosis.cpp
  control/flow_estimate.cpp
  control/limit_forecast.cpp
  control/pump_station.cpp
  control/identification.cpp
)
target_link_libraries(abcd_control PRIVATE Boost::boost)

abcd_layer(plant
  plant/plant.cpp
  plant/power.cpp
  plant/station.cpp
  plant/switches.cpp
)
target_link_libraries(abcd_plant PRIVATE Boost::boost)

abcd_layer(canopen
  canopen/cia401_device.cpp
  canopen/configuration.cpp
  canopen/eds.cpp
  canopen/emcy.cpp
  canopen/heartbeat_producer.cpp
  canopen/node_manager.cpp
  canopen/object_dictionary.cpp
  canopen/sdo_client.cpp
  canopen/sdo_server.cpp
)

abcd_layer(config
  config/controller_params.cpp
  config/yaml_reader.cpp
)
target_link_libraries(abcd_config PUBLIC yaml-cpp)

abcd_layer(daemon
  daemon/config.cpp
  daemon/frames.cpp
  daemon/loop.cpp
  daemon/loop_set.cpp
  daemon/nodes.cpp
  daemon/runner.cpp
  daemon/socket_bus.cpp
  daemon/state_file.cpp
  daemon/state_store.cpp
)
target_link_libraries(abcd_daemon PUBLIC Threads::Threads  # the state store's writer thread
                                  PRIVATE Boost::boost spdlog::spdlog)

abcd_layer(sim
  sim/emulator.cpp
  sim/flow_check.cpp
  sim/plot.cpp
  sim/report.cpp
  sim/scenario.cpp
  sim/simulator.cpp
  sim/sweep.cpp
  sim/field_sweep.cpp
)
target_link_libraries(abcd_sim PUBLIC nlohmann_json::nlohmann_json)

# The bridge's network I/O is added below, where libmosquitto and libmodbus are.
abcd_layer(bridge
  bridge/bridge.cpp
  bridge/modbus_request.cpp
)
target_link_libraries(abcd_bridge PRIVATE nlohmann_json::nlohmann_json spdlog::spdlog)

abcd_layer(programs
  programs/exit_codes.cpp
)
# The version every program's --version gives (and help2man its man page): the project's
# one version, which the package carries too (CPACK_PACKAGE_VERSION).
target_compile_definitions(abcd_programs PUBLIC ABCD_VERSION="${PROJECT_VERSION}")

# The one name for all of it, which the tests, the benchmarks and the fuzzers link.
add_library(abcd INTERFACE)
add_library(abcd::abcd ALIAS abcd)
foreach(layer IN LISTS ABCD_LAYERS)
  target_link_libraries(abcd INTERFACE abcd_${layer})
endforeach()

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

# Each program links the layers it includes.
add_executable(abcd-sim bin/abcd_sim.cpp)
target_link_libraries(abcd-sim PRIVATE abcd::sim abcd::programs CLI11::CLI11 abcd_options)

# The daemon; the umbrella library owns the target name abcd.
add_executable(abcd-daemon bin/abcd.cpp)
set_target_properties(abcd-daemon PROPERTIES OUTPUT_NAME abcd)
target_link_libraries(abcd-daemon PRIVATE abcd::daemon abcd::config abcd::can abcd::util
                                          abcd::programs CLI11::CLI11 spdlog::spdlog
                                          PkgConfig::Systemd abcd_options)

add_executable(abcd-plant bin/abcd_plant.cpp)
target_link_libraries(abcd-plant PRIVATE abcd::sim abcd::canopen abcd::can abcd::protocol
                                         abcd::util abcd::programs CLI11::CLI11 abcd_options)

install(TARGETS abcd-daemon abcd-sim abcd-plant RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(Mosquitto_FOUND AND Modbus_FOUND)
  # The bridge's network I/O, in its layer where libmosquitto and libmodbus are
  # (modbus_server.hpp includes libmodbus's header).
  target_sources(abcd_bridge PRIVATE bridge/modbus_server.cpp bridge/mqtt_client.cpp
                                     bridge/service.cpp)
  target_link_libraries(abcd_bridge PUBLIC PkgConfig::Modbus PRIVATE PkgConfig::Mosquitto)
  add_executable(abcd-bridge bin/abcd_bridge.cpp)
  target_link_libraries(abcd-bridge PRIVATE abcd::bridge abcd::util abcd::programs CLI11::CLI11
                                            spdlog::spdlog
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
