# libFuzzer targets (clang only): scripts/test runs each for a bounded time.
foreach(target signal_fuzz config_fuzz)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE abcd::abcd)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
