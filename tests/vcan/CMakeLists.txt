# Suites that need a real Linux CAN stack. CTest runs them through tests/vm/abcd-vm, which
# brings up vcan interfaces natively or boots a kernel with CAN under qemu: one test here,
# every gtest case inside it. ABCD_SKIP_VCAN=1 skips them on purpose (shown as skipped).
add_executable(abcd_vcan_tests can_socket_vcan_test.cpp daemon_canopen_vcan_test.cpp
                               daemon_robustness_vcan_test.cpp
                               daemon_pump_policy_vcan_test.cpp daemon_state_vcan_test.cpp
                               daemon_diagnosis_vcan_test.cpp daemon_sump_vcan_test.cpp
                               daemon_drive_vcan_test.cpp
                               daemon_vcan_test.cpp
                               plant_vcan_test.cpp)
add_dependencies(abcd_vcan_tests abcd-plant abcd-daemon abcd-sim)
target_link_libraries(abcd_vcan_tests PRIVATE abcd::abcd GTest::gtest_main
                                              nlohmann_json::nlohmann_json abcd_options)
target_compile_definitions(abcd_vcan_tests PRIVATE ABCD_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                   ABCD_PLANT="$<TARGET_FILE:abcd-plant>"
                                                   ABCD_DAEMON="$<TARGET_FILE:abcd-daemon>"
                                                   ABCD_SIM="$<TARGET_FILE:abcd-sim>")
# abcd-bridge against mosquitto, where libmosquitto was found and the bridge is built.
if(TARGET abcd-bridge)
  target_sources(abcd_vcan_tests PRIVATE bridge_vcan_test.cpp)
  add_dependencies(abcd_vcan_tests abcd-bridge)
  target_compile_definitions(abcd_vcan_tests PRIVATE ABCD_BRIDGE="$<TARGET_FILE:abcd-bridge>")
endif()
# After the cases, in the same guest boot, ten minutes of the soak test (docs/testbed.md).
add_test(NAME vcan.suite
         COMMAND ${PROJECT_SOURCE_DIR}/tests/vm/run-vcan-suite --soak $<TARGET_FILE:abcd-soak> 600
                 $<TARGET_FILE:abcd_vcan_tests>)
set_tests_properties(vcan.suite PROPERTIES LABELS vcan SKIP_RETURN_CODE 77 TIMEOUT 2700)

# The state file on ext4 on a virtual disk, the guest cut off hard while abcd writes.
add_test(NAME vcan.power_cut
         COMMAND ${PROJECT_SOURCE_DIR}/tests/vm/power-cut-test ${PROJECT_BINARY_DIR} 6)
set_tests_properties(vcan.power_cut PROPERTIES LABELS vcan SKIP_RETURN_CODE 77 TIMEOUT 900)

# The units under real systemd as PID 1 in the guest: start, READY, STATUS, watchdog, crash
# restarts, reload, stop (tests/systemd/under-systemd).
add_test(NAME vcan.systemd COMMAND ${PROJECT_SOURCE_DIR}/tests/systemd/systemd-test
                                   ${PROJECT_BINARY_DIR})
set_tests_properties(vcan.systemd PROPERTIES LABELS vcan SKIP_RETURN_CODE 77 TIMEOUT 900)

# The state directory on a disk that qemu throttles (one fsync takes seconds): while abcd
# rewrites its state file, no PumpSetpoint gap may exceed the I/O module's RPDO deadline.
add_test(NAME vcan.slow_disk
         COMMAND ${PROJECT_SOURCE_DIR}/tests/vm/slow-disk-test ${PROJECT_BINARY_DIR})
set_tests_properties(vcan.slow_disk PROPERTIES LABELS vcan SKIP_RETURN_CODE 77 TIMEOUT 900)
