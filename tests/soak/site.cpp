#include "site.hpp"

#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "../spawn.hpp"
#include "abcd/daemon/state_file.hpp"

namespace abcd::soak {

Process::~Process() {
  (void)stop(SIGKILL, 5.0);
}

void Process::start(const std::vector<std::string>& argv, const std::string& log) {
  pid_ = testing::spawn(argv,
                        {testing::null_stream(STDIN_FILENO), testing::null_stream(STDOUT_FILENO),
                         testing::appended_stream(STDERR_FILENO, log)},
                        testing::Lookup::kAsGiven);
}

void Process::signal(int number) const {
  if (pid_ > 0) (void)kill(pid_, number);
}

int Process::stop(int number, double within_s) {
  if (pid_ <= 0) return -1;
  (void)kill(pid_, number);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(within_s);
  int status = 0;
  while (waitpid(pid_, &status, WNOHANG) == 0) {
    if (std::chrono::steady_clock::now() > deadline) {
      (void)kill(pid_, SIGKILL);
      (void)waitpid(pid_, &status, 0);
      pid_ = -1;
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  pid_ = -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

std::optional<int> Process::ended() {
  int status = 0;
  if (pid_ <= 0 || waitpid(pid_, &status, WNOHANG) != pid_) return std::nullopt;
  pid_ = -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

void StateWatch::check() {
  struct stat st {};
  if (stat(path_.c_str(), &st) == 0 && st.st_ino != inode_) {
    inode_ = st.st_ino;
    ++writes_;
  }
  const daemon::StateRead read = daemon::read_state_file(path_);
  if (read.missing) {
    // Before abcd's first write, and after it set a damaged file aside.
    if (ever_written_ && !damaged_) verdicts_.fail("the state file " + path_ + " is gone");
    return;
  }
  if (!read.state) {
    if (!damaged_) verdicts_.fail("the state file does not parse: " + read.problem);
    return;
  }
  ever_written_ = true;
  damaged_ = false;
  for (const auto& [loop, floor] : floor_pump_run_s_) {
    // A loop without a model has no entry (a relearn in progress): nothing to compare.
    const auto it = read.state->loops.find(loop);
    if (it == read.state->loops.end()) continue;
    const double now = it->second.counters.pump_run;
    if (now + 1e-6 < floor) {
      verdicts_.fail("the state file is older than the last clean stop: loop " + loop +
                     " pump run " + std::to_string(now) + " s, at the stop " +
                     std::to_string(floor) + " s");
    }
  }
}

void StateWatch::clean_stop() {
  const daemon::StateRead read = daemon::read_state_file(path_);
  if (!read.state) {
    verdicts_.fail("no valid state file after a clean stop: " +
                   (read.missing ? std::string("none") : read.problem));
    return;
  }
  ever_written_ = true;
  damaged_ = false;
  for (const auto& [loop, entry] : read.state->loops)
    floor_pump_run_s_[loop] = entry.counters.pump_run;
  check();
}

void StateWatch::damaged() {
  damaged_ = true;
  floor_pump_run_s_.clear();  // abcd sets the file aside and starts from nothing
}

namespace {

long status_field_kib(pid_t pid, const std::string& field) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind(field + ":", 0) == 0) return std::stol(line.substr(field.size() + 1));
  }
  return -1;
}

long open_descriptors(pid_t pid) {
  std::error_code error;
  const std::filesystem::directory_iterator fds("/proc/" + std::to_string(pid) + "/fd", error);
  if (error) return -1;
  return std::distance(std::filesystem::begin(fds), std::filesystem::end(fds));
}

// The sample a minute into a process's life: buffers and caches have grown once by then.
constexpr double kWarmUpS = 60.0;
constexpr long kRssMarginKib = 1024;
constexpr long kFdMargin = 2;  // the state file's temporary file and its directory, mid-write

// The sample a minute into a process's life, or the end when it did not live that long.
std::vector<ResourceWatch::Sample>::const_iterator warm_sample(
    const std::vector<ResourceWatch::Sample>& samples) {
  return std::find_if(samples.begin(), samples.end(), [&](const ResourceWatch::Sample& s) {
    return s.t - samples.front().t >= kWarmUpS;
  });
}

}  // namespace

void ResourceWatch::sample(pid_t pid) {
  if (pid <= 0) return;
  const long rss = status_field_kib(pid, "VmRSS");
  const long fds = open_descriptors(pid);
  if (rss < 0 || fds < 0) return;
  series_[pid].push_back({now_s(), rss, fds});
}

#if defined(__SANITIZE_ADDRESS__)
#define ABCD_SOAK_UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define ABCD_SOAK_UNDER_ASAN 1
#endif
#endif
#ifdef ABCD_SOAK_UNDER_ASAN
// ASan's quarantine keeps freed memory resident by design: only descriptors are judged.
constexpr bool kJudgeMemory = false;
#else
constexpr bool kJudgeMemory = true;
#endif

void ResourceWatch::judge(Verdicts& verdicts) const {
  for (const auto& entry : series_) {
    const pid_t pid = entry.first;
    const std::vector<Sample>& samples = entry.second;
    const auto warm = warm_sample(samples);
    if (warm == samples.end()) continue;
    for (auto s = warm; s != samples.end(); ++s) {
      if ((kJudgeMemory && s->rss_kib > warm->rss_kib + kRssMarginKib) ||
          s->fds > warm->fds + kFdMargin) {
        verdicts.fail("abcd (pid " + std::to_string(pid) +
                      ") grew: " + std::to_string(warm->rss_kib) + " kB and " +
                      std::to_string(warm->fds) + " descriptors a minute in, " +
                      std::to_string(s->rss_kib) + " kB and " + std::to_string(s->fds) + " after " +
                      std::to_string(static_cast<long>(s->t - samples.front().t)) + " s");
        break;
      }
    }
  }
}

std::string ResourceWatch::describe() const {
  // The longest-lived process tells the drift best.
  const std::vector<Sample>* longest = nullptr;
  for (const auto& [pid, samples] : series_) {
    if (longest == nullptr ||
        samples.back().t - samples.front().t > longest->back().t - longest->front().t) {
      longest = &samples;
    }
  }
  std::ostringstream out;
  out << series_.size() << " abcd processes sampled";
  if (longest != nullptr && longest->size() >= 2) {
    const auto warm = warm_sample(*longest);
    const Sample& from = warm == longest->end() ? longest->front() : *warm;
    const Sample& to = longest->back();
    out << "; the longest-lived for " << static_cast<long>(to.t - longest->front().t) << " s: RSS "
        << from.rss_kib << " -> " << to.rss_kib << " kB (drift " << to.rss_kib - from.rss_kib
        << " kB), descriptors " << from.fds << " -> " << to.fds;
  }
  return out.str();
}

}  // namespace abcd::soak
