// The exit codes of abcd, abcd-plant, abcd-sim and abcd-bridge (sysexits.h), and the one mapping
// from what a program throws to its code: a configuration error is EX_CONFIG, a CAN interface that
// cannot be used EX_UNAVAILABLE, anything else EX_SOFTWARE.
// Beside the programs, above every layer: it knows the errors of can and config.
#pragma once

#include <sysexits.h>

#include <functional>

namespace abcd::programs {

inline constexpr int kExitUsage = EX_USAGE;              // 64: the command line
inline constexpr int kExitData = EX_DATAERR;             // 65: an unusable input file
inline constexpr int kExitUnavailable = EX_UNAVAILABLE;  // 69: the CAN interface
inline constexpr int kExitSoftware = EX_SOFTWARE;        // 70: an internal error
inline constexpr int kExitTempFail = EX_TEMPFAIL;        // 75: busy, try again later
inline constexpr int kExitConfig = EX_CONFIG;            // 78: configuration or scenario

// For a catch (...) block: prints "PROGRAM: what" to stderr and returns the exception's
// exit code.
[[nodiscard]] int report_exception(const char* program) noexcept;
// Runs `body` and returns its exit code, or report_exception's for what it throws.
[[nodiscard]] int exit_code_of(const char* program, const std::function<int()>& body);

}  // namespace abcd::programs
