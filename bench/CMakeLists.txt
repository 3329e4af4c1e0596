find_package(benchmark REQUIRED)
find_package(Threads REQUIRED)
add_executable(abcd_sim_bench sim_bench.cpp)
target_link_libraries(abcd_sim_bench PRIVATE abcd::sim benchmark::benchmark abcd_options)
target_compile_definitions(abcd_sim_bench PRIVATE ABCD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(abcd_can_roundtrip_bench can_roundtrip_bench.cpp)
target_link_libraries(abcd_can_roundtrip_bench PRIVATE abcd::can Threads::Threads abcd_options)

add_executable(abcd_daemon_bench daemon_bench.cpp)
target_link_libraries(abcd_daemon_bench PRIVATE abcd::daemon Threads::Threads abcd_options)

add_executable(abcd_plain_controller plain_controller.cpp)
target_link_libraries(abcd_plain_controller PRIVATE abcd_options)
# abcd's frame layout (a header of constants), without linking abcd: the baseline loads none
# of abcd's code.
target_include_directories(abcd_plain_controller
                           PRIVATE $<TARGET_PROPERTY:abcd_can,INTERFACE_INCLUDE_DIRECTORIES>)
add_dependencies(abcd_daemon_bench abcd_plain_controller)  # its baseline, started by path
