// The daemon on a CAN bus, against baselines running on the same bus at the same time:
//
//   latency  a scripted plant that reaches a switch whenever abcd moves the level, so abcd
//            keeps answering: switch change in -> pump frame out, against a plain-C controller
//            answering an identical plant of its own on the same bus at the same time. Both are
//            timed by one passive observer from kernel timestamps. A first run with a second
//            plain-C controller in abcd's place checks that the arrangement favours neither.
//            abcd's runs, which are judged, last three times SECONDS (ABCD_BENCH_JUDGED_FACTOR
//            sets another factor; bench/trace-latency sets 1).
//   hold     abcd holding a constant output at the default frame rates: its CPU time
//            against candump's listening to the same bus, and abcd's peak RSS.
//   many     64 loops on one bus, one abcd-plant per loop: no frame lost, no setpoint gap
//            longer than its period plus 50 ms.
//   bridge   abcd-bridge publishing that holding loop to a mosquitto broker on localhost, with
//            discovery and Modbus: its CPU time while the state is idle against mosquitto_sub's
//            subscribed to the same topics, and the bridge's peak RSS.
//
// Each target is named with its figure and said met or missed, and the run ends with the
// lists of both; it exits 1 when any target is missed.
//
//   abcd_daemon_bench INTERFACE ABCD ABCD_PLANT SOURCE_DIR [SECONDS [PARTS]]
#include <arpa/inet.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "../tests/spawn.hpp"
#include "abcd/can/layout.hpp"
#include "abcd/can/signal.hpp"
#include "abcd/can/socket.hpp"
#include "abcd/daemon/loop_set.hpp"
#include "plain_can.hpp"

namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
constexpr unsigned kTestedNode = 1;    // the plant abcd (or the check run's stand-in) answers
constexpr unsigned kBaselineNode = 2;  // the plant the plain-C controller answers
// A judged latency run lasts this many times a part: the p50 ratio of a 40 s run (about 190
// answers a side) moves by about +-0.15 from its sampling alone (its bootstrap interval), as
// much as the figures' distance from the target; 180 s at the default 60 s narrow it to about
// +-0.09.
constexpr int kJudgedRunFactor = 3;

int judged_run_factor() {
  // Read while no other thread runs (between runs); nothing sets the environment.
  const char* text = std::getenv("ABCD_BENCH_JUDGED_FACTOR");  // NOLINT(concurrency-mt-unsafe)
  const int factor = text != nullptr ? std::atoi(text) : kJudgedRunFactor;
  return factor > 0 ? factor : kJudgedRunFactor;
}
constexpr double kApart = 0.01;  // switch changes of both plants this close are not counted
constexpr const char* kDaemonLog = "/tmp/abcd-bench-daemon.log";
constexpr const char* kStandInLog = "/tmp/abcd-bench-stand-in.log";
constexpr const char* kBaselineLog = "/tmp/abcd-bench-plain.log";
constexpr std::uint8_t kPhaseConstant = 5;

// The targets judged in a run, in the order they were judged.
class Targets {
 public:
  // Records and prints one target: `figure` is what was measured, in the target's terms.
  void judge(const std::string& target, const std::string& figure, bool met) {
    std::printf("  target %s: %s, %s\n", target.c_str(), figure.c_str(), met ? "met" : "MISSED");
    (met ? met_ : missed_).push_back(target + " (" + figure + ")");
  }
  [[nodiscard]] bool all_met() const { return missed_.empty(); }
  void summarize() const {
    std::printf("\ntargets met: %zu\n", met_.size());
    for (const auto& t : met_) std::printf("  %s\n", t.c_str());
    std::printf("targets missed: %zu\n", missed_.size());
    for (const auto& t : missed_) std::printf("  %s\n", t.c_str());
    std::printf("%s\n", all_met() ? "all targets met" : "some target missed");
  }

 private:
  std::vector<std::string> met_;
  std::vector<std::string> missed_;
};

std::string decimal(double value, int digits) {
  std::ostringstream text;
  text.setf(std::ios::fixed);
  text.precision(digits);
  text << value;
  return text.str();
}

class Process {
 public:
  Process(std::vector<std::string> args, const std::string& output) {
    const std::string program = args.front();
    pid_ =
        abcd::testing::spawn(std::move(args), {abcd::testing::null_stream(STDOUT_FILENO),
                                               abcd::testing::file_stream(STDERR_FILENO, output)});
    if (pid_ == -1) {
      (void)std::fprintf(stderr, "cannot start %s\n", program.c_str());
      abcd::bench::give_up(2);
    }
  }
  ~Process() {
    if (!ended_) kill(pid_, SIGTERM);
    waitpid(pid_, nullptr, 0);
  }
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;
  [[nodiscard]] pid_t pid() const { return pid_; }
  // Whether the process has ended already, said on standard output with its log.
  bool report_if_ended(const std::string& what, const std::string& output) {
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) != pid_) return false;
    ended_ = true;
    std::printf("  %s ended early (%s %d): see %s\n", what.c_str(),
                WIFEXITED(status) ? "exit status" : "signal",
                WIFEXITED(status) ? WEXITSTATUS(status) : WTERMSIG(status), output.c_str());
    return true;
  }

 private:
  pid_t pid_ = -1;
  bool ended_ = false;
};

// utime + stime of a process, in seconds.
double cpu_seconds(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::istringstream fields(text.substr(text.rfind(')') + 2));
  std::string field;
  double ticks = 0.0;
  for (int i = 3; i <= 15 && fields >> field; ++i) {
    if (i == 14 || i == 15) ticks += std::stod(field);
  }
  return ticks / static_cast<double>(sysconf(_SC_CLK_TCK));
}

// CPU time of every thread of a process, in seconds, from the scheduler's nanosecond count
// (/proc/PID/task/*/schedstat): an idle process uses less than one clock tick a minute.
double cpu_seconds_fine(pid_t pid) {
  double total = 0.0;
  bool any = false;
  std::error_code error;
  for (const auto& task :
       std::filesystem::directory_iterator("/proc/" + std::to_string(pid) + "/task", error)) {
    std::ifstream in(task.path() / "schedstat");
    double ns = 0.0;
    if (in >> ns) {
      total += ns * 1e-9;
      any = true;
    }
  }
  return any ? total : cpu_seconds(pid);
}

// A /proc/PID/status value in KiB (VmHWM: peak resident set).
long status_kib(pid_t pid, const std::string& key) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind(key + ":", 0) == 0) return std::stol(line.substr(key.size() + 1));
  }
  return -1;
}

std::string write_file(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
  return path;
}

bool file_contains(const std::string& path, const std::string& text) {
  std::ifstream in(path);
  const std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return all.find(text) != std::string::npos;
}

using abcd::bench::plain_socket;

// A scripted plant for the latency part, faster than any tank: after each new setpoint it
// lets the level reach the switch in the direction that setpoint moves it (80 to 200 ms
// later), then back into the band 30 ms after that. A constant output is pushed out of the
// band after 500 ms, and an arrival the controller ignores is tried the other way. Every arrival is
// a switch change the adaptive controller answers with a new setpoint in each of its phases, so the
// benchmark gets a sample several times a second.
class ScriptedPlant {
 public:
  // `seed`: the plants of one run differ in their travel times.
  ScriptedPlant(int fd, unsigned node, unsigned seed)
      : fd_(fd), node_(node), pump_(abcd::can::layout::pump_setpoint(node)), random_(seed) {}

  void run(const std::atomic<bool>& stop) {
    while (!stop) {
      const Time next = std::min({arrive_, back_in_band_, next_cyclic_});
      const auto wait = std::chrono::duration_cast<std::chrono::milliseconds>(next - Clock::now());
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, static_cast<int>(std::max<std::int64_t>(wait.count(), 0))) > 0) {
        if (const auto setpoint = read_setpoint()) on_setpoint(*setpoint);
        continue;
      }
      on_time(Clock::now());
    }
  }

 private:
  using Time = Clock::time_point;
  static constexpr Time kNever = Time::max();
  static constexpr std::uint8_t kInBand = 0x01;  // lower switch wet, upper dry

  // The setpoint in the next frame, if a whole frame came.
  std::optional<double> read_setpoint() {
    can_frame frame{};
    if (read(fd_, &frame, sizeof frame) != sizeof frame) return std::nullopt;
    abcd::can::Frame decoded;
    decoded.id = frame.can_id & CAN_SFF_MASK;
    decoded.length = frame.len;
    std::copy_n(frame.data, 8, decoded.data.begin());
    return abcd::can::decode(pump_, decoded.payload()).value_or(0.0);
  }

  void on_setpoint(double value) {
    if (output_ && value != *output_) {
      rising_ = value > *output_;
      answered_ = true;
      arrive_ = Clock::now() + std::chrono::milliseconds(travel_ms_(random_));
      if (state_ != kInBand) back_in_band_ = Clock::now() + 30ms;
    }
    output_ = value;
  }

  void on_time(Time now) {
    if (now >= back_in_band_) {
      back_in_band_ = kNever;
      state_ = kInBand;
      send();
      if (!answered_) rising_ = !rising_;  // the controller was moving the level the other way
      if (arrive_ == kNever) arrive_ = now + 500ms;
    } else if (now >= arrive_) {
      arrive_ = kNever;
      state_ = rising_ ? 0x03 : 0x00;
      answered_ = false;
      send();
      back_in_band_ = now + 500ms;  // unanswered: back into the band and try again
    } else if (now >= next_cyclic_) {
      send();
    }
  }

  void send() {
    can_frame frame{};
    frame.can_id = abcd::protocol::kTpdo1Base + node_;
    frame.len = 1;
    frame.data[0] = state_;
    (void)write(fd_, &frame, sizeof frame);
    next_cyclic_ = Clock::now() + 100ms;
  }

  int fd_;
  unsigned node_;
  abcd::can::Signal pump_;
  std::minstd_rand random_;
  std::uniform_int_distribution<int> travel_ms_{80, 200};
  std::uint8_t state_ = kInBand;
  std::optional<double> output_;
  bool rising_ = true;
  bool answered_ = true;
  Time arrive_ = Clock::now() + 500ms;
  Time back_in_band_ = kNever;
  Time next_cyclic_ = Clock::now();
};

void scripted_plant(const char* interface, unsigned node, unsigned seed,
                    const std::atomic<bool>& stop) {
  const int fd = plain_socket(interface, abcd::protocol::kRpdo2Base + node);
  ScriptedPlant(fd, node, seed).run(stop);
  close(fd);
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

double seconds_of(std::chrono::nanoseconds t) {
  return std::chrono::duration<double>(t).count();
}

// Everything the observer saw in `duration`, passed to `on_frame(t, frame)`.
template <typename OnFrame>
std::uint32_t observe(abcd::can::CanSocket& observer, std::chrono::seconds duration,
                      OnFrame on_frame) {
  const auto end = Clock::now() + duration;
  while (Clock::now() < end) {
    const auto r = observer.receive_wait(100ms);
    if (r.status != abcd::can::ReceiveStatus::kReceived || r.received.is_error) continue;
    on_frame(seconds_of(r.received.timestamp), r.received.frame);
  }
  return observer.drops();
}

// Whether loop 0's AbcdStatus says constant output within `limit`.
bool reaches_constant(abcd::can::CanSocket& observer, std::chrono::seconds limit) {
  const auto phase = abcd::daemon::frames::status_phase(0);
  bool constant = false;
  const auto end = Clock::now() + limit;
  while (!constant && Clock::now() < end) {
    (void)observe(observer, 1s, [&](double, const auto& f) {
      if (phase.matches(f)) constant = abcd::can::decode(phase, f.payload()) == kPhaseConstant;
    });
  }
  return constant;
}

// The plant runs faster than real time, so the daemon's chatter filter is shortened to match.
// `priority`: SCHED_FIFO, as an integrator would run a latency-sensitive daemon.
std::string daemon_config(const std::string& interface, int loops, double debounce_s = 0.5,
                          int priority = 0) {
  std::string text = "interface: " + interface +
                     "\nlog_level: warning\nrealtime: {priority: " + std::to_string(priority) +
                     ", lock_memory: " + (priority > 0 ? "true" : "false") + "}\nloops:\n";
  for (int i = 1; i <= loops; ++i) {
    text += "  - {name: tank" + std::to_string(i) + ", node_id: " + std::to_string(i) +
            ", controller: {debounce_s: " + std::to_string(debounce_s) + "}}\n";
  }
  return text;
}

// The answers seen on the bus: each node's new setpoint right after its plant's switch change.
class LatencySamples {
  struct Answer {
    double change;  // when the switch changed (s)
    double us;      // how long the new setpoint took
  };
  struct Node {
    explicit Node(unsigned node)
        : lower(abcd::can::layout::lower_switch(node)),
          upper(abcd::can::layout::upper_switch(node)),
          pump(abcd::can::layout::pump_setpoint(node)) {}
    abcd::can::Signal lower;
    abcd::can::Signal upper;
    abcd::can::Signal pump;
    std::optional<double> last_state;
    double last_switch_change = -1.0;
    std::optional<double> last_output;
    std::vector<double> changes;
    std::vector<Answer> answers;
    int output_changes = 0;
  };

 public:
  void on_frame(double t, const abcd::can::Frame& f) {
    for (Node* node : {&tested_, &baseline_}) {
      if (node->lower.matches(f)) {
        const double state = abcd::can::decode(node->lower, f.payload()).value_or(0) +
                             2 * abcd::can::decode(node->upper, f.payload()).value_or(0);
        if (node->last_state != state) {
          node->last_switch_change = t;
          node->changes.push_back(t);
        }
        node->last_state = state;
      } else if (node->pump.matches(f)) {
        on_setpoint(*node, t, abcd::can::decode(node->pump, f.payload()).value_or(-1));
      }
    }
  }

  // The answers to switch changes with no change of the other plant within kApart either
  // side: two changes close together would wait for each other.
  [[nodiscard]] std::vector<double> tested_us() const { return apart(tested_, baseline_); }
  [[nodiscard]] std::vector<double> baseline_us() const { return apart(baseline_, tested_); }
  [[nodiscard]] int tested_output_changes() const { return tested_.output_changes; }

 private:
  // A setpoint that changed right after a switch change is the answer to it; cyclic
  // repetitions and deadline-driven changes are not.
  static void on_setpoint(Node& node, double t, double value) {
    const bool changed = node.last_output && value != *node.last_output;
    if (changed) ++node.output_changes;
    if (changed && node.last_switch_change >= 0 && t - node.last_switch_change < kApart) {
      node.answers.push_back({node.last_switch_change, (t - node.last_switch_change) * 1e6});
    }
    node.last_output = value;
  }
  static std::vector<double> apart(const Node& node, const Node& other) {
    std::vector<double> us;
    for (const Answer& a : node.answers) {
      // `changes` is in time order: the earliest at or after change - kApart is the one
      // that may lie within the window.
      const auto near =
          std::lower_bound(other.changes.begin(), other.changes.end(), a.change - kApart);
      if (near == other.changes.end() || *near > a.change + kApart) us.push_back(a.us);
    }
    return us;
  }

  Node tested_{kTestedNode};
  Node baseline_{kBaselineNode};
};

// Where the p50 ratio of these samples lies with 95 % confidence, by the bootstrap (both sets
// drawn again with replacement): how far a run's figure is from the next run's by the sampling
// alone. The guest's speed, which changes between runs, widens the spread beyond this.
std::pair<double, double> ratio50_interval(const std::vector<double>& daemon_us,
                                           const std::vector<double>& baseline_us) {
  if (daemon_us.empty() || baseline_us.empty()) return {std::nan(""), std::nan("")};
  constexpr int kResamples = 2000;
  std::minstd_rand random(3);
  const auto median_of_a_draw = [&random](const std::vector<double>& from,
                                          std::vector<double>& draw) {
    std::uniform_int_distribution<std::size_t> pick(0, from.size() - 1);
    for (double& x : draw) x = from[pick(random)];
    return percentile(draw, 0.5);
  };
  std::vector<double> daemon_draw(daemon_us.size());
  std::vector<double> baseline_draw(baseline_us.size());
  std::vector<double> ratios;
  ratios.reserve(kResamples);
  for (int i = 0; i < kResamples; ++i) {
    const double daemon = median_of_a_draw(daemon_us, daemon_draw);
    ratios.push_back(daemon / median_of_a_draw(baseline_us, baseline_draw));
  }
  return {percentile(ratios, 0.025), percentile(ratios, 0.975)};
}

struct LatencyRatios {
  double p50;
  double p99;
};

// The answers counted on both sides of one run.
struct CountedAnswers {
  explicit CountedAnswers(const LatencySamples& samples)
      : daemon_us(samples.tested_us()),
        baseline_us(samples.baseline_us()),
        output_changes(samples.tested_output_changes()) {}
  std::vector<double> daemon_us;
  std::vector<double> baseline_us;
  int output_changes;
};

// Prints both answerers' figures; `answerer` names what answered node 1's plant.
LatencyRatios print_latency(const CountedAnswers& answers, const char* answerer) {
  const std::vector<double>& daemon_us = answers.daemon_us;
  const std::vector<double>& baseline_us = answers.baseline_us;
  const LatencyRatios ratios{percentile(daemon_us, 0.5) / percentile(baseline_us, 0.5),
                             percentile(daemon_us, 0.99) / percentile(baseline_us, 0.99)};
  std::printf("  plain-C:       %5zu answers, p50 %7.1f us, p99 %7.1f us\n", baseline_us.size(),
              percentile(baseline_us, 0.5), percentile(baseline_us, 0.99));
  std::printf("  %-14s %5zu answers, p50 %7.1f us, p99 %7.1f us (%d setpoint changes)\n",
              (std::string(answerer) + ":").c_str(), daemon_us.size(), percentile(daemon_us, 0.5),
              percentile(daemon_us, 0.99), answers.output_changes);
  const auto [low50, high50] = ratio50_interval(daemon_us, baseline_us);
  std::printf("  ratio %s / plain-C: p50 %.2f (95 %% bootstrap interval %.2f to %.2f), p99 %.2f\n",
              answerer, ratios.p50, low50, high50, ratios.p99);
  for (const auto& [name, samples_us] :
       {std::pair{"plain-C", &baseline_us}, std::pair{answerer, &daemon_us}}) {
    std::printf("  %s quantiles (us):", name);
    for (const double q : {0.1, 0.25, 0.5, 0.75, 0.9})
      std::printf(" %.0f", percentile(*samples_us, q));
    std::printf("\n");
  }
  return ratios;
}

// A plain-C controller, the baseline, is a program of its own next to this one.
std::string plain_controller_program() {
  return (std::filesystem::read_symlink("/proc/self/exe").parent_path() / "abcd_plain_controller")
      .string();
}

struct LatencyRun {
  LatencySamples samples;
  std::uint32_t observer_drops = 0;
};

// One latency run: both scripted plants, the plain-C baseline on node 2, and on node 1 abcd
// or, without `abcd`, a second plain-C controller.
LatencyRun run_latency(const std::string& interface, const std::optional<std::string>& abcd,
                       int seconds, int priority) {
  abcd::can::SocketOptions options;
  options.error_frames = false;
  abcd::can::CanSocket observer(interface, options);
  std::atomic<bool> stop{false};
  std::thread tested_plant(scripted_plant, interface.c_str(), kTestedNode, 2U, std::cref(stop));
  std::thread baseline_plant(scripted_plant, interface.c_str(), kBaselineNode, 3U, std::cref(stop));
  const auto start_plain_controller = [&](unsigned node, const std::string& log) {
    return std::make_unique<Process>(
        std::vector<std::string>{plain_controller_program(), interface, std::to_string(node),
                                 std::to_string(priority)},
        log);
  };
  std::unique_ptr<Process> tested;
  if (abcd) {
    const std::string config =
        write_file("/tmp/abcd-bench-latency.yaml", daemon_config(interface, 1, 0.01, priority));
    tested = std::make_unique<Process>(std::vector<std::string>{*abcd, "-c", config}, kDaemonLog);
  } else {
    tested = start_plain_controller(kTestedNode, kStandInLog);
  }
  const auto baseline = start_plain_controller(kBaselineNode, kBaselineLog);
  LatencyRun run;
  run.observer_drops = observe(observer, std::chrono::seconds(seconds),
                               [&run](double t, const auto& f) { run.samples.on_frame(t, f); });
  (void)tested->report_if_ended(abcd ? "abcd" : "the stand-in", abcd ? kDaemonLog : kStandInLog);
  (void)baseline->report_if_ended("the plain-C baseline", kBaselineLog);
  stop = true;
  tested_plant.join();
  baseline_plant.join();
  return run;
}

std::string scheduling_of(int priority) {
  return priority > 0 ? "both at SCHED_FIFO " + std::to_string(priority)
                      : "normal scheduling, abcd's default";
}

// `judge_p99`: the tail is judged only where both run at SCHED_FIFO; at normal scheduling it
// is the kernel scheduler's, for the baseline as much as for abcd, and only reported.
void latency(const std::string& interface, const std::string& abcd, int seconds, int priority,
             bool judge_p99, Targets& targets) {
  const LatencyRun run = run_latency(interface, abcd, seconds, priority);
  const std::string scheduling = scheduling_of(priority);
  std::printf(
      "latency, %d s, each against a scripted fast plant of its own, %s: switch change "
      "in -> setpoint out\n",
      seconds, scheduling.c_str());
  const CountedAnswers answers(run.samples);
  const LatencyRatios ratios = print_latency(answers, "abcd");
  // Figures from too few answers, or with frames missing, judge nothing.
  const bool trusted = run.observer_drops == 0 &&
                       std::min(answers.daemon_us.size(), answers.baseline_us.size()) >= 20;
  if (!trusted) {
    std::printf(
        "  the observer lost %u frames, abcd and plain-C answered %zu and %zu times: "
        "figures not trusted\n",
        run.observer_drops, answers.daemon_us.size(), answers.baseline_us.size());
  }
  targets.judge("latency p50 abcd/plain-C at most 1.5, " + scheduling,
                decimal(ratios.p50, 2) + (trusted ? "" : ", not trusted"),
                trusted && ratios.p50 <= 1.5);
  if (judge_p99) {
    targets.judge("latency p99 abcd/plain-C at most 1.5, " + scheduling,
                  decimal(ratios.p99, 2) + (trusted ? "" : ", not trusted"),
                  trusted && ratios.p99 <= 1.5);
  }
}

// The instrument's own check, reported and not judged: with the same plain-C controller on
// both nodes the p50 ratio should come out near 1, or the arrangement favours one node.
void latency_check(const std::string& interface, int seconds, int priority) {
  const LatencyRun run = run_latency(interface, std::nullopt, seconds, priority);
  std::printf(
      "latency check, %d s, %s: plain-C in abcd's place (near 1 when the arrangement "
      "is fair)\n",
      seconds, scheduling_of(priority).c_str());
  (void)print_latency(CountedAnswers(run.samples), "stand-in");
  if (run.observer_drops != 0) std::printf("  the observer lost %u frames\n", run.observer_drops);
}

void hold(const std::string& interface, const std::string& abcd, const std::string& plant,
          const std::string& source, int seconds, Targets& targets) {
  const std::string scenario = source + "/config/scenarios/fast-tank-steady.yaml";
  const std::string config = write_file("/tmp/abcd-bench-hold.yaml", daemon_config(interface, 1));
  abcd::can::SocketOptions options;
  options.error_frames = false;
  abcd::can::CanSocket observer(interface, options);
  Process plant_process({plant, scenario, "-i", interface}, "/tmp/abcd-bench-plant.log");
  Process daemon({abcd, "-c", config}, "/tmp/abcd-bench-daemon.log");
  Process candump({"candump", interface}, "/dev/null");

  const auto phase = abcd::daemon::frames::status_phase(0);
  if (!reaches_constant(observer, 120s)) {
    std::printf("hold: abcd did not reach constant output within 120 s\n");
    targets.judge("hold: constant output within 120 s", "not reached", false);
    return;
  }
  const double abcd_start = cpu_seconds(daemon.pid());
  const double candump_start = cpu_seconds(candump.pid());
  bool left_constant = false;
  (void)observe(observer, std::chrono::seconds(seconds), [&](double, const auto& f) {
    if (phase.matches(f)) {
      left_constant = left_constant || abcd::can::decode(phase, f.payload()) != kPhaseConstant;
    }
  });
  const double abcd_cpu = cpu_seconds(daemon.pid()) - abcd_start;
  const double candump_cpu = cpu_seconds(candump.pid()) - candump_start;
  const long peak_kib = status_kib(daemon.pid(), "VmHWM");
  std::printf(
      "hold, %d s at constant output (10 Hz switches in, 10 Hz setpoint + 1 Hz status out)\n",
      seconds);
  std::printf("  CPU: abcd %.3f s, candump %.3f s, ratio %.2f%s\n", abcd_cpu, candump_cpu,
              candump_cpu > 0 ? abcd_cpu / candump_cpu : std::nan(""),
              left_constant ? " (abcd left constant output: not a hold)" : "");
  targets.judge("hold: constant output kept", left_constant ? "left" : "kept", !left_constant);
  targets.judge("peak RSS of abcd under 8 MiB",
                decimal(static_cast<double>(peak_kib) / 1024.0, 2) + " MiB",
                peak_kib > 0 && peak_kib < 8L * 1024);
}

void many(const std::string& interface, const std::string& abcd, const std::string& plant,
          const std::string& source, int loops, int seconds, Targets& targets) {
  const std::string config =
      write_file("/tmp/abcd-bench-many.yaml", daemon_config(interface, loops));
  abcd::can::SocketOptions options;
  options.error_frames = false;
  abcd::can::CanSocket observer(interface, options);
  // Root in the guest: a buffer past rmem_max, so that the observer keeps up with 64 loops.
  const int buffer = 8 << 20;
  (void)setsockopt(observer.fd(), SOL_SOCKET, SO_RCVBUFFORCE, &buffer, sizeof buffer);
  std::vector<std::unique_ptr<Process>> plants;
  for (int i = 1; i <= loops; ++i) {
    plants.push_back(std::make_unique<Process>(
        std::vector<std::string>{plant, source + "/config/scenarios/fast-tank.yaml", "-i",
                                 interface, "--node-id", std::to_string(i), "--duration", "0"},
        "/tmp/abcd-bench-plant" + std::to_string(i) + ".log"));
  }
  const std::string log = "/tmp/abcd-bench-many-daemon.log";
  Process daemon({abcd, "-c", config}, log);
  std::this_thread::sleep_for(2s);  // every process bound and sending

  std::map<std::uint32_t, double> last_setpoint;
  std::map<std::uint32_t, std::uint64_t> setpoints;
  std::uint64_t statuses = 0;
  double worst_gap = 0.0;
  const std::uint32_t drops =
      observe(observer, std::chrono::seconds(seconds), [&](double t, const auto& f) {
        if (!f.extended && f.id > abcd::protocol::kRpdo2Base &&
            f.id <= abcd::protocol::kRpdo2Base + static_cast<unsigned>(loops)) {
          if (auto it = last_setpoint.find(f.id); it != last_setpoint.end()) {
            worst_gap = std::max(worst_gap, t - it->second);
          }
          last_setpoint[f.id] = t;
          ++setpoints[f.id];
        } else if (f.extended && (f.id & ~0xFFU) == abcd::protocol::kStatusBase) {
          ++statuses;
        }
      });
  const bool daemon_dropped = file_contains(log, "dropped");
  const bool all_loops = static_cast<int>(setpoints.size()) == loops;
  std::printf("many, %d loops on one bus for %d s\n", loops, seconds);
  std::printf("  setpoint frames: %zu loops sending, longest gap %.1f ms\n", setpoints.size(),
              worst_gap * 1e3);
  std::printf("  status frames: %llu; frames lost: abcd %s, observer %u\n",
              static_cast<unsigned long long>(statuses), daemon_dropped ? "some" : "none", drops);
  targets.judge("many: every loop sending",
                std::to_string(setpoints.size()) + " of " + std::to_string(loops) + " loops",
                all_loops);
  targets.judge("many: longest setpoint gap at most 150 ms", decimal(worst_gap * 1e3, 1) + " ms",
                worst_gap <= 0.150);
  targets.judge("many: no frame lost", daemon_dropped || drops != 0 ? "some lost" : "none lost",
                !daemon_dropped && drops == 0);
}

// How late each counters message reached mosquitto_sub after the frame it follows (the last
// AbcdCounters page of a round), in seconds: `received` has mosquitto_sub's "%U %t" lines,
// `last_pages` the kernel times of those frames, both CLOCK_REALTIME.
std::vector<double> state_delays(const std::string& received, const std::string& topic,
                                 const std::vector<double>& last_pages) {
  std::vector<double> delays;
  std::ifstream in(received);
  for (std::string line; std::getline(in, line);) {
    std::istringstream fields(line);
    double at = 0.0;
    std::string got;
    if (!(fields >> at >> got) || got != topic) continue;
    // The frame it follows: the latest at or before it, and no more than a second before.
    const auto after = std::upper_bound(last_pages.begin(), last_pages.end(), at);
    if (after == last_pages.begin() || at - *std::prev(after) > 1.0) continue;
    delays.push_back(at - *std::prev(after));
  }
  return delays;
}

// What the bridge part measured, as figures and judged targets.
struct BridgeRun {
  int seconds = 0;
  std::uint64_t frames = 0;
  long messages = 0;
  double bridge_cpu = 0.0;
  double sub_cpu = 0.0;
  long peak_kib = 0;
  bool left_constant = false;
  std::vector<double> delays;  // s
};

// The bus for run.seconds: its frames counted, whether loop 0 left the constant phase, and
// the kernel times of the last AbcdCounters page of each round (CLOCK_REALTIME).
std::vector<double> observe_idle(abcd::can::CanSocket& observer, BridgeRun& run) {
  const auto phase = abcd::daemon::frames::status_phase(0);
  const auto page = abcd::daemon::frames::counters_page(0);
  const double last_page =
      abcd::daemon::frames::page::kPhaseBase + abcd::daemon::kStatusPhaseCount - 1;
  std::vector<double> last_pages;
  (void)observe(observer, std::chrono::seconds(run.seconds), [&](double t, const auto& f) {
    ++run.frames;
    if (phase.matches(f)) {
      run.left_constant =
          run.left_constant || abcd::can::decode(phase, f.payload()) != kPhaseConstant;
    }
    if (page.matches(f) && abcd::can::decode(page, f.payload()) == last_page) {
      last_pages.push_back(t);
    }
  });
  return last_pages;
}

void report(const BridgeRun& run, Targets& targets) {
  std::printf(
      "bridge, %d s with abcd at constant output (%llu frames on the bus, %ld MQTT "
      "messages to the subscriber)\n",
      run.seconds, static_cast<unsigned long long>(run.frames), run.messages);
  std::printf("  CPU: abcd-bridge %.4f s (%.3f %% of a core), mosquitto_sub %.4f s, ratio %.2f\n",
              run.bridge_cpu, 100.0 * run.bridge_cpu / run.seconds, run.sub_cpu,
              run.sub_cpu > 0 ? run.bridge_cpu / run.sub_cpu : std::nan(""));
  const double worst = run.delays.empty() ? std::nan("") : percentile(run.delays, 1.0);
  std::printf(
      "  state delay (counters message after its frame, at mosquitto_sub): median "
      "%.1f ms, max %.1f ms, %zu messages\n",
      percentile(run.delays, 0.5) * 1e3, worst * 1e3, run.delays.size());
  std::printf("  peak RSS of abcd-bridge: %.2f MiB\n", static_cast<double>(run.peak_kib) / 1024.0);
  targets.judge("bridge: constant output kept", run.left_constant ? "left" : "kept",
                !run.left_constant);
  // An idle state topic stays idle: the counters once per 15 s round, nothing else.
  const long most = run.seconds / 15 + 2;
  targets.judge("bridge: at most one counters message per 15 s while idle",
                std::to_string(run.messages) + " messages in " + std::to_string(run.seconds) + " s",
                run.messages <= most);
  targets.judge("bridge: under 0.5 % of a core while idle",
                decimal(100.0 * run.bridge_cpu / run.seconds, 3) + " %",
                run.bridge_cpu / run.seconds < 0.005);
  targets.judge("bridge: idle CPU at most 2x mosquitto_sub's",
                decimal(run.sub_cpu > 0 ? run.bridge_cpu / run.sub_cpu : std::nan(""), 2) + "x",
                run.bridge_cpu <= 2.0 * run.sub_cpu);
  targets.judge("bridge: state on the broker within 20 ms of the frame",
                run.delays.empty() ? "no message" : decimal(worst * 1e3, 1) + " ms",
                !run.delays.empty() && worst <= 0.020);
}

// Whether something accepts TCP connections on 127.0.0.1:`port` within `limit`: a broker
// under TCG takes longer than a second to listen, and a subscriber started before it exits.
bool listening(int port, std::chrono::seconds limit) {
  const auto end = Clock::now() + limit;
  while (Clock::now() < end) {
    const int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(static_cast<std::uint16_t>(port));
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    const bool accepted =
        fd >= 0 && connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) == 0;
    if (fd >= 0) close(fd);
    if (accepted) return true;
    std::this_thread::sleep_for(100ms);
  }
  return false;
}

// The bridge and mosquitto_sub, side by side on one broker, while abcd holds a constant output:
// both are idle but for the bridge's AbcdStatus and AbcdCounters frames (1 Hz each) and the
// counters topic every 15 s, which mosquitto_sub receives too.
void bridge(const std::string& interface, const std::string& abcd, const std::string& plant,
            const std::string& source, int seconds, Targets& targets) {
  const std::string bridge_binary = abcd.substr(0, abcd.rfind('/') + 1) + "abcd-bridge";
  const std::string port = "21883";
  const std::string broker_config = write_file(
      "/tmp/abcd-bench-mosquitto.conf", "listener " + port + " 127.0.0.1\nallow_anonymous true\n");
  const std::string bridge_config = write_file(
      "/tmp/abcd-bench-bridge.yaml",
      "interface: " + interface + "\nloops: [{name: tank1, node_id: 1}]\nmqtt: {host: 127.0.0.1, " +
          "port: " + port + ", commands: true}\nmodbus: {port: 21502, commands: true}\n");
  const std::string scenario = source + "/config/scenarios/fast-tank-steady.yaml";
  const std::string config =
      write_file("/tmp/abcd-bench-bridge-daemon.yaml", daemon_config(interface, 1));
  abcd::can::SocketOptions options;
  options.error_frames = false;
  abcd::can::CanSocket observer(interface, options);
  Process broker({"mosquitto", "-c", broker_config}, "/tmp/abcd-bench-mosquitto.log");
  if (!listening(std::stoi(port), 20s)) {
    targets.judge("bridge: the broker listening within 20 s", "not listening", false);
    return;
  }
  Process plant_process({plant, scenario, "-i", interface}, "/tmp/abcd-bench-plant.log");
  Process daemon({abcd, "-c", config}, "/tmp/abcd-bench-daemon.log");
  Process bridge_process({bridge_binary, "-c", bridge_config}, "/tmp/abcd-bench-bridge.log");
  const std::string received = "/tmp/abcd-bench-sub.txt";
  Process subscriber({"sh", "-c",
                      "exec mosquitto_sub -h 127.0.0.1 -p " + port +
                          " -t 'abcd/#' -t 'homeassistant/#' -F '%U %t' >" + received},
                     "/tmp/abcd-bench-sub.log");

  if (!reaches_constant(observer, 120s)) {
    targets.judge("bridge: abcd at constant output within 120 s", "not reached", false);
    return;
  }
  std::this_thread::sleep_for(5s);  // the constant phase's own state message is out
  const auto lines = [&received] {
    std::ifstream in(received);
    return std::count(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>(), '\n');
  };
  BridgeRun run;
  run.seconds = seconds;
  const auto messages_before = lines();
  const double bridge_start = cpu_seconds_fine(bridge_process.pid());
  const double sub_start = cpu_seconds_fine(subscriber.pid());
  const std::vector<double> last_pages = observe_idle(observer, run);
  run.bridge_cpu = cpu_seconds_fine(bridge_process.pid()) - bridge_start;
  run.sub_cpu = cpu_seconds_fine(subscriber.pid()) - sub_start;
  std::this_thread::sleep_for(1s);  // the message of the last frame observed
  run.messages = static_cast<long>(lines() - messages_before);
  run.peak_kib = status_kib(bridge_process.pid(), "VmHWM");
  run.delays = state_delays(received, "abcd/tank1/counters", last_pages);
  report(run, targets);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 5) {
    (void)std::fprintf(stderr, "usage: %s INTERFACE ABCD ABCD_PLANT SOURCE_DIR [SECONDS [PARTS]]\n",
                       argv[0]);
    return 64;
  }
  const std::string interface = argv[1];
  const std::string abcd = argv[2];
  const std::string plant = argv[3];
  const std::string source = argv[4];
  const int seconds = argc > 5 ? std::atoi(argv[5]) : 60;
  (void)signal(SIGPIPE, SIG_IGN);
  const std::string parts = argc > 6 ? argv[6] : "latency,hold,many,bridge";
  const auto wanted = [&parts](const char* part) { return parts.find(part) != std::string::npos; };
  Targets targets;
  if (wanted("latency")) {
    // Normal scheduling is abcd's default, so its p50 is judged; SCHED_FIFO is how an
    // integrator deploys for latency (docs/configuration.md, realtime).
    for (const int priority : {0, 50}) {
      latency_check(interface, seconds, priority);
      latency(interface, abcd, judged_run_factor() * seconds, priority, priority > 0, targets);
    }
  }
  if (wanted("hold")) hold(interface, abcd, plant, source, seconds, targets);
  if (wanted("many")) many(interface, abcd, plant, source, 64, seconds, targets);
  if (wanted("bridge")) bridge(interface, abcd, plant, source, seconds, targets);
  // Every thread has ended here, and nothing sets the environment.
  if (!targets.all_met() &&
      std::getenv("ABCD_BENCH_LOGS") != nullptr) {          // NOLINT(concurrency-mt-unsafe)
    (void)std::system("tail -n 30 /tmp/abcd-bench-*.log");  // NOLINT(concurrency-mt-unsafe)
  }
  targets.summarize();
  return targets.all_met() ? 0 : 1;
}
