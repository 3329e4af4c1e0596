add_executable(abcd_sim_cli_tests abcd_sim_cli_test.cpp)
target_link_libraries(abcd_sim_cli_tests PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json
                                                 abcd_options)
target_compile_definitions(abcd_sim_cli_tests PRIVATE
  ABCD_SIM="$<TARGET_FILE:abcd-sim>" ABCD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(abcd_sim_cli_tests abcd-sim)
gtest_discover_tests(abcd_sim_cli_tests PROPERTIES LABELS integration DISCOVERY_TIMEOUT 60)

# The systemd units, checked offline by this machine's systemd-analyze.
add_test(NAME systemd.verify
         COMMAND ${PROJECT_SOURCE_DIR}/tests/systemd/verify-units ${PROJECT_BINARY_DIR})
set_tests_properties(systemd.verify PROPERTIES LABELS integration)

# The Debian package, built from this tree as configured and checked in a fresh root, and
# cmake --install into other prefixes. Serial: both install through the tree's
# systemd/install (cmake/install-config-and-units.cmake).
add_test(NAME package.deb
         COMMAND ${PROJECT_SOURCE_DIR}/tests/packaging/check-deb ${PROJECT_BINARY_DIR})
add_test(NAME install.prefix
         COMMAND ${PROJECT_SOURCE_DIR}/tests/packaging/check-install ${PROJECT_BINARY_DIR})
set_tests_properties(package.deb install.prefix PROPERTIES LABELS integration RUN_SERIAL TRUE)

add_executable(abcd_cli_tests abcd_cli_test.cpp)
target_link_libraries(abcd_cli_tests PRIVATE abcd::abcd GTest::gtest_main abcd_options)
target_compile_definitions(abcd_cli_tests PRIVATE ABCD_DAEMON="$<TARGET_FILE:abcd-daemon>")
add_dependencies(abcd_cli_tests abcd-daemon)
gtest_discover_tests(abcd_cli_tests PROPERTIES LABELS integration DISCOVERY_TIMEOUT 60)

# docs/abcd.dbc against the protocol headers and the frames the library sends, through
# canmatrix.
add_executable(abcd_dbc_tests dbc_test.cpp dbc_protocol_test.cpp)
target_link_libraries(abcd_dbc_tests PRIVATE abcd::abcd GTest::gtest_main nlohmann_json::nlohmann_json
                                             abcd_options)
target_compile_definitions(abcd_dbc_tests PRIVATE ABCD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(abcd_dbc_tests PROPERTIES LABELS integration DISCOVERY_TIMEOUT 60)
