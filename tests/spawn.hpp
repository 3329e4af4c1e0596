// Starting a program as a child process, shared by the vcan suites, the soak test and the
// daemon benchmark: one posix_spawn with the standard streams a caller names opened on files.
#pragma once

#include <fcntl.h>
#include <spawn.h>
#include <sys/types.h>
#include <unistd.h>

#include <string>
#include <utility>
#include <vector>

extern char** environ;

namespace abcd::testing {

// One of the child's standard streams opened on a file, with open(2)'s flags (a file
// created is created 0644).
struct Stream {
  int fd = -1;
  std::string path;
  int flags = O_WRONLY;
};

// `fd` on /dev/null: read from for standard input, written to otherwise.
inline Stream null_stream(int fd) {
  return {fd, "/dev/null", fd == STDIN_FILENO ? O_RDONLY : O_WRONLY};
}
// `fd` written to `path`, which is created or truncated.
inline Stream file_stream(int fd, std::string path) {
  return {fd, std::move(path), O_WRONLY | O_CREAT | O_TRUNC};
}
// `fd` appended to `path`, which is created when missing.
inline Stream appended_stream(int fd, std::string path) {
  return {fd, std::move(path), O_WRONLY | O_CREAT | O_APPEND};
}

// How argv[0] is found: through PATH when it names no directory (posix_spawnp, as a shell
// does), or as it is given (posix_spawn, relative to the working directory).
enum class Lookup { kPath, kAsGiven };

// Starts `argv` with this process's environment and the other streams inherited: its
// process ID, or -1 when it could not be started.
inline pid_t spawn(std::vector<std::string> argv, const std::vector<Stream>& streams,
                   Lookup lookup = Lookup::kPath) {
  std::vector<char*> pointers;
  pointers.reserve(argv.size() + 1);
  for (auto& a : argv) pointers.push_back(a.data());
  pointers.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  for (const Stream& s : streams) {
    posix_spawn_file_actions_addopen(&actions, s.fd, s.path.c_str(), s.flags, 0644);
  }
  pid_t pid = -1;
  const int error =
      lookup == Lookup::kPath
          ? posix_spawnp(&pid, pointers[0], &actions, nullptr, pointers.data(), environ)
          : posix_spawn(&pid, pointers[0], &actions, nullptr, pointers.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  return error == 0 ? pid : -1;
}

}  // namespace abcd::testing
