# The soak test (docs/testbed.md): abcd-soak runs abcd against two CiA 401 modules on
# vcan with faults at random; tests/vm/run-vcan-suite runs it after the vcan cases, in the
# same guest boot, and scripts/soak for hours.
add_executable(abcd-soak soak.cpp bus_watch.cpp site.cpp plan.cpp)
add_dependencies(abcd-soak abcd-plant abcd-daemon)
target_link_libraries(abcd-soak PRIVATE abcd::daemon CLI11::CLI11 abcd_options)
target_compile_definitions(abcd-soak PRIVATE ABCD_PLANT="$<TARGET_FILE:abcd-plant>"
                                             ABCD_DAEMON="$<TARGET_FILE:abcd-daemon>")

add_executable(abcd_soak_plan_tests plan_test.cpp plan.cpp)
target_link_libraries(abcd_soak_plan_tests PRIVATE GTest::gtest_main abcd_options)
gtest_discover_tests(abcd_soak_plan_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

add_executable(abcd_soak_watch_tests bus_watch_test.cpp bus_watch.cpp)
target_link_libraries(abcd_soak_watch_tests PRIVATE abcd::daemon GTest::gtest_main abcd_options)
gtest_discover_tests(abcd_soak_watch_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
