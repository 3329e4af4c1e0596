# The one library that the daemon, the tools and the tests link.
add_library(abcd
  config/controller_params.cpp
  can/interface_control.cpp
  can/layout.cpp
  can/signal.cpp
  can/socket.cpp
  config/yaml_reader.cpp
  control/adaptive_controller.cpp
  control/baselines.cpp
  control/identification.cpp
  daemon/config.cpp
  daemon/loop.cpp
  daemon/service.cpp
  daemon/state_file.cpp
  plant/plant.cpp
  plant/power.cpp
  plant/switches.cpp
  sim/emulator.cpp
  sim/plot.cpp
  sim/report.cpp
  sim/scenario.cpp
  sim/simulator.cpp
  sim/sweep.cpp
  util/clock.cpp
  util/posix.cpp
)
add_library(abcd::abcd ALIAS abcd)
target_include_directories(abcd PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(abcd
  PUBLIC yaml-cpp nlohmann_json::nlohmann_json
  PRIVATE Boost::boost PkgConfig::SocketCan abcd_options)
target_compile_features(abcd PUBLIC cxx_std_20)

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
