add_executable(abcd_unit_tests
  adaptive_controller_test.cpp
  alarm_float_test.cpp
  baselines_test.cpp
  bridge_test.cpp
  canopen_configuration_test.cpp
  canopen_emcy_test.cpp
  canopen_node_manager_test.cpp
  canopen_sdo_client_test.cpp
  canopen_supervision_test.cpp
  daemon_config_test.cpp
  eds_test.cpp
  flow_estimate_test.cpp
  limit_forecast_test.cpp
  cia401_device_test.cpp
  daemon_loop_test.cpp
  loop_set_test.cpp
  loop_set_canopen_test.cpp
  modbus_request_test.cpp
  runner_test.cpp
  state_file_test.cpp
  state_store_test.cpp
  emulator_test.cpp
  dead_band_test.cpp
  duty_test.cpp
  envelope_test.cpp
  exit_codes_test.cpp
  float_diagnosis_test.cpp
  identification_test.cpp
  plant_test.cpp
  posix_test.cpp
  pump_policy_test.cpp
  pump_station_test.cpp
  drive_test.cpp
  reactor_test.cpp
  retry_delay_test.cpp
  scenario_test.cpp
  signal_test.cpp
  site_scenarios_test.cpp
  switches_test.cpp
)
target_link_libraries(abcd_unit_tests PRIVATE abcd::abcd GTest::gtest_main spdlog::spdlog abcd_options)
target_compile_definitions(abcd_unit_tests PRIVATE ABCD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(abcd_unit_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

# Its own program: it replaces the global operator new to count every allocation.
add_executable(abcd_allocation_tests steady_allocation_test.cpp)
target_link_libraries(abcd_allocation_tests PRIVATE abcd::abcd GTest::gtest_main spdlog::spdlog
                                                    abcd_options)
gtest_discover_tests(abcd_allocation_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

# No include from a layer to one it may not use (cmake/layers.cmake): the check the build
# runs before the layers compile, here as a test too.
add_test(NAME layers.includes
         COMMAND ${CMAKE_COMMAND} -DABCD_SOURCE_DIR=${PROJECT_SOURCE_DIR}
                 -P ${PROJECT_SOURCE_DIR}/cmake/check-layers.cmake)
set_tests_properties(layers.includes PROPERTIES LABELS unit)
