#include "abcd/programs/exit_codes.hpp"

#include <exception>
#include <iostream>

#include "abcd/can/socket.hpp"
#include "abcd/config/yaml_reader.hpp"

namespace abcd::programs {
namespace {

int code_of_current_exception(const char*& what) {
  try {
    throw;
  } catch (const config::ConfigError& e) {
    what = e.what();
    return kExitConfig;
  } catch (const can::CanError& e) {
    what = e.what();
    return kExitUnavailable;
  } catch (const std::exception& e) {
    what = e.what();
    return kExitSoftware;
  } catch (...) {
    what = "unknown exception";
    return kExitSoftware;
  }
}

}  // namespace

int report_exception(const char* program) noexcept {
  const char* what = "";
  const int code = code_of_current_exception(what);
  try {
    std::cerr << program << ": " << what << '\n';
  } catch (...) {  // NOLINT(bugprone-empty-catch): stderr gone; the exit code still tells
  }
  return code;
}

int exit_code_of(const char* program, const std::function<int()>& body) {
  try {
    return body();
  } catch (...) {
    return report_exception(program);
  }
}

}  // namespace abcd::programs
