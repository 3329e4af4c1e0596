// abcd as the NMT master of abcd-plant, a CiA 401 module that starts as it comes out of its
// box, on a real vcan bus. Every frame of each test is kept in a pcap file and decoded by
// Wireshark's CANopen dissector (tshark): the independent check of what abcd sends.
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <thread>

#include "abcd/can/layout.hpp"
#include "abcd/canopen/protocol.hpp"
#include "abcd/daemon/frames.hpp"
#include "vcan_support.hpp"

namespace abcd {
namespace {

using namespace std::chrono_literals;
using testing::Child;
using testing::kFastTank;
using testing::kSteadyTank;
using testing::receive_within;
using testing::slurp;

constexpr int kConstant = 5;

// A frame as the bus showed it, at its kernel receive time.
struct Seen {
  double t = 0.0;  // s, CLOCK_REALTIME
  can::Frame frame;
};

// Every frame on the bus, written to a pcap file (LINKTYPE_CAN_SOCKETCAN) as it arrives.
class Recorder {
 public:
  Recorder(const std::string& interface, const std::string& pcap)
      : socket_(interface, {}), out_(pcap, std::ios::binary), path_(pcap) {
    put32(0xA1B2C3D4);
    put16(2);
    put16(4);
    put32(0);
    put32(0);
    put32(65535);
    put32(227);  // LINKTYPE_CAN_SOCKETCAN
  }

  // Reads frames for `duration`, or until `done` says so; returns what `done` last said.
  bool run(std::chrono::milliseconds duration, const std::function<bool(const Seen&)>& done = {}) {
    const auto end = std::chrono::steady_clock::now() + duration;
    while (std::chrono::steady_clock::now() < end) {
      const auto r = receive_within(socket_, 100ms);
      if (r.status != can::ReceiveStatus::kReceived || r.received.is_error) continue;
      const Seen seen{std::chrono::duration<double>(r.received.timestamp).count(),
                      r.received.frame};
      record(seen);
      if (done && done(seen)) return true;
    }
    return false;
  }

  [[nodiscard]] const std::vector<Seen>& frames() const { return frames_; }
  [[nodiscard]] const std::string& path() const { return path_; }
  void flush() { out_.flush(); }

  // The last AbcdStatus phase of loop `index` among the frames from the `from`th on.
  [[nodiscard]] std::optional<int> phase(unsigned index, std::size_t from = 0) const {
    const auto signal = daemon::frames::status_phase(index);
    for (std::size_t i = frames_.size(); i > from; --i) {
      const can::Frame& f = frames_[i - 1].frame;
      if (signal.matches(f)) return static_cast<int>(*can::decode(signal, f.payload()));
    }
    return std::nullopt;
  }

 private:
  void record(const Seen& seen) {
    frames_.push_back(seen);
    const auto& f = seen.frame;
    std::uint32_t id = f.id | (f.extended ? 0x80000000U : 0U) | (f.remote ? 0x40000000U : 0U);
    const auto sec = static_cast<std::uint32_t>(seen.t);
    const auto usec = static_cast<std::uint32_t>(std::lround((seen.t - sec) * 1e6)) % 1000000U;
    put32(sec);
    put32(usec);
    put32(16);
    put32(16);
    // The SocketCAN header in network byte order, then eight data bytes.
    for (int shift = 24; shift >= 0; shift -= 8) out_.put(static_cast<char>((id >> shift) & 0xFFU));
    out_.put(static_cast<char>(f.length));
    for (int i = 0; i < 3; ++i) out_.put(0);
    for (int i = 0; i < 8; ++i) out_.put(static_cast<char>(f.data[static_cast<std::size_t>(i)]));
  }
  void put32(std::uint32_t v) {
    for (int i = 0; i < 4; ++i) out_.put(static_cast<char>((v >> (8 * i)) & 0xFFU));
  }
  void put16(std::uint16_t v) {
    out_.put(static_cast<char>(v & 0xFFU));
    out_.put(static_cast<char>(v >> 8U));
  }

  can::CanSocket socket_;
  std::ofstream out_;
  std::string path_;
  std::vector<Seen> frames_;
};

std::string run_command(const std::string& command) {
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return {};
  std::string text;
  std::array<char, 4096> buffer{};
  for (std::size_t n = 0; (n = fread(buffer.data(), 1, buffer.size(), pipe)) > 0;) {
    text.append(buffer.data(), n);
  }
  pclose(pipe);
  return text;
}

// Wireshark's CANopen dissector over the recording: no malformed frame, every NMT command
// and SDO request abcd sent named as CiA 301 names it, and every RPDO2 of the loop's node
// eight bytes long (but the `injected` short ones a test sent itself). Returns the
// dissector's one-line summaries of abcd's NMT commands and SDO requests.
std::string expect_valid_canopen(Recorder& recorder, unsigned node, int injected = 0) {
  recorder.flush();
  const std::string fields =
      run_command("tshark -r " + recorder.path() +
                  " -d can.subdissector=canopen -T fields -E separator='|' -e can.id -e "
                  "can.len -e _ws.col.Info -e canopen.sdo.main_idx -e canopen.sdo.sub_idx "
                  "-e _ws.expert.message 2>&1");
  EXPECT_FALSE(fields.empty()) << "tshark gave nothing: is it installed?";
  EXPECT_EQ(fields.find("Malformed"), std::string::npos) << fields;
  EXPECT_EQ(fields.find("tshark:"), std::string::npos) << fields;
  std::istringstream lines(fields);
  std::string summary;
  int nmt_starts = 0;
  int sdo_requests = 0;
  int short_rpdos = 0;
  for (std::string line; std::getline(lines, line);) {
    std::vector<std::string> f;
    std::istringstream cells(line);
    for (std::string cell; std::getline(cells, cell, '|');) f.push_back(cell);
    if (f.size() < 3) continue;
    const unsigned id = static_cast<unsigned>(std::stoul(f[0]));
    if (id == canopen::kNmtId) {
      EXPECT_NE(f[2].find("NMT: Start remote node"), std::string::npos) << line;
      ++nmt_starts;
      summary += f[2] + "\n";
    } else if (id == canopen::sdo_request_id(static_cast<canopen::NodeId>(node))) {
      EXPECT_NE(f[2].find("Default-SDO (rx)"), std::string::npos) << line;
      EXPECT_GE(f.size(), 5U) << "no OD index in " << line;
      ++sdo_requests;
      summary += f[2] + " " + (f.size() > 4 ? f[3] + " sub " + f[4] : "") + "\n";
    } else if (id == canopen::kRpdo2Base + node && f[1] != "8") {
      ++short_rpdos;
      if (short_rpdos > injected) ADD_FAILURE() << "RPDO2 of " << f[1] << " bytes: " << line;
    }
  }
  EXPECT_EQ(short_rpdos, injected);
  EXPECT_GE(nmt_starts, 1);
  EXPECT_GE(sdo_requests, 8);
  return summary;
}

// The switch and pump changes from the `from`th frame on, for a failure's message.
std::string changes(const std::vector<Seen>& frames, std::size_t from) {
  std::string text;
  std::optional<std::uint8_t> inputs;
  std::optional<int> pump;
  for (std::size_t i = from; i < frames.size(); ++i) {
    const can::Frame& f = frames[i].frame;
    const double t = frames[i].t - frames[from].t;
    if (f.id == 0x181 && !f.extended && f.length >= 1 && inputs != f.data[0]) {
      inputs = f.data[0];
      text += std::to_string(t) + " s: switches " + std::to_string(f.data[0]) + "\n";
    } else if (f.id == 0x301 && !f.extended && f.length >= 2 &&
               pump != (f.data[0] | (f.data[1] << 8U))) {
      pump = f.data[0] | (f.data[1] << 8U);
      text += std::to_string(t) + " s: pump " + std::to_string(*pump) + " mV\n";
    }
  }
  return text;
}

class DaemonCanopenOnVcan : public testing::VcanDirTest {
 protected:
  // The daemon with its journal in `log`.
  [[nodiscard]] std::vector<std::string> daemon(const std::string& config,
                                                const std::string& log) const {
    return {"/bin/sh", "-c", "exec " + std::string(ABCD_DAEMON) + " -c " + config + " 2>>" + log};
  }
};

bool is(const can::Frame& f, std::uint32_t id, std::initializer_list<std::uint8_t> data) {
  if (f.id != id || f.extended || f.length != data.size()) return false;
  return std::equal(data.begin(), data.end(), f.data.begin());
}

TEST_F(DaemonCanopenOnVcan, AModuleFreshFromItsBoxIsBroughtUpAndTheLoopReachesConstantOutput) {
  const auto config = write("abcd.yaml", "interface: " + bus() +
                                             "\nstate: {enabled: false}\nloops:\n"
                                             "  - {name: tank, node_id: 1}\n");
  const std::string log = path("abcd.log");
  Recorder bus_frames(bus(), path("fresh.pcap"));
  Child plant({ABCD_PLANT, kFastTank, "-i", bus()}, "/dev/null");
  std::this_thread::sleep_for(300ms);  // the module has booted and sent its boot-up: unheard
  Child abcd(daemon(config, log));
  const double start =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  std::optional<double> operational;
  std::optional<double> constant;
  (void)bus_frames.run(60s, [&](const Seen& s) {
    if (!operational && is(s.frame, 0x000, {0x01, 0x01})) operational = s.t;
    if (!constant && daemon::frames::status_phase(0).matches(s.frame) &&
        *can::decode(daemon::frames::status_phase(0), s.frame.payload()) == kConstant) {
      constant = s.t;
    }
    return constant.has_value();
  });
  EXPECT_EQ(abcd.stop(SIGTERM), 0);
  ASSERT_TRUE(operational) << slurp(log);
  ASSERT_TRUE(constant) << slurp(log);
  std::printf("fresh module: NMT start %.3f s after abcd started, constant output after %.1f s\n",
              *operational - start, *constant - start);
  // fast-tank with a cyclic module reached constant output after about 18 s.
  EXPECT_LT(*constant - start, 40.0);
  const std::string journal = slurp(log);
  EXPECT_NE(journal.find("node 1: inputs 0x6000 sub 1 = 0x00"), std::string::npos) << journal;
  EXPECT_NE(journal.find("node 1: configured, started; heartbeat watched"), std::string::npos)
      << journal;
  std::printf("%s", expect_valid_canopen(bus_frames, 1).c_str());
}

TEST_F(DaemonCanopenOnVcan, AModuleConfiguredFromItsEdsAloneReachesConstantOutput) {
  // Nothing but the node-ID and the file abcd-plant --eds writes, as a vendor ships it.
  const auto config =
      write("abcd.yaml", "interface: " + bus() +
                             "\nstate: {enabled: false}\nloops:\n  - {name: tank, node_id: 7, "
                             "canopen: {eds: " ABCD_SOURCE_DIR "/tests/eds/abcd-plant.eds}}\n");
  const std::string log = path("abcd.log");
  Recorder bus_frames(bus(), path("eds.pcap"));
  Child plant({ABCD_PLANT, kFastTank, "-i", bus(), "--node-id", "7"}, "/dev/null");
  Child abcd(daemon(config, log));
  const bool constant =
      bus_frames.run(60s, [&](const Seen&) { return bus_frames.phase(0) == kConstant; });
  EXPECT_EQ(abcd.stop(SIGTERM), 0);
  ASSERT_TRUE(constant) << slurp(log);
  const std::string journal = slurp(log);
  EXPECT_NE(journal.find("node 7: configured, started; heartbeat watched"), std::string::npos)
      << journal;
  // Its identity, from the EDS, was checked: the SDO uploads of 0x1018 sub 1 and 2.
  const std::string summary = expect_valid_canopen(bus_frames, 7);
  EXPECT_NE(summary.find("upload request 0x1018 sub 0x01"), std::string::npos) << summary;
  EXPECT_NE(summary.find("upload request 0x1018 sub 0x02"), std::string::npos) << summary;
  std::printf("%s", summary.c_str());
}

TEST_F(DaemonCanopenOnVcan, AModuleRebootIsOperationalAgainWithinTwoSecondsWithoutRelearning) {
  const auto config = write("abcd.yaml", "interface: " + bus() +
                                             "\nstate: {enabled: false}\nloops:\n"
                                             "  - {name: tank, node_id: 1}\n");
  const std::string log = path("abcd.log");
  Recorder bus_frames(bus(), path("reboot.pcap"));
  Child plant({ABCD_PLANT, kSteadyTank, "-i", bus()}, "/dev/null");
  Child abcd(daemon(config, log));
  ASSERT_TRUE(bus_frames.run(90s, [&](const Seen&) { return bus_frames.phase(0) == kConstant; }))
      << slurp(log);
  const std::size_t before = bus_frames.frames().size();
  ASSERT_EQ(kill(plant.pid(), SIGUSR1), 0);  // a power blip
  (void)bus_frames.run(5s);
  std::optional<double> boot_up;
  std::optional<double> started;
  std::optional<double> inputs_again;
  std::vector<int> phases;
  const auto status = daemon::frames::status_phase(0);
  for (std::size_t i = before; i < bus_frames.frames().size(); ++i) {
    const Seen& s = bus_frames.frames()[i];
    if (!boot_up && is(s.frame, 0x701, {0x00})) boot_up = s.t;
    if (boot_up && !started && is(s.frame, 0x000, {0x01, 0x01})) started = s.t;
    if (started && !inputs_again && s.frame.id == 0x181 && !s.frame.extended) inputs_again = s.t;
    if (status.matches(s.frame))
      phases.push_back(static_cast<int>(*can::decode(status, s.frame.payload())));
  }
  EXPECT_EQ(abcd.stop(SIGTERM), 0);
  ASSERT_TRUE(boot_up) << "no boot-up message after SIGUSR1";
  ASSERT_TRUE(started) << slurp(log);
  ASSERT_TRUE(inputs_again) << slurp(log);
  std::printf(
      "module reboot: NMT start %.0f ms after the boot-up message, TPDO1 again after "
      "%.0f ms\n",
      1e3 * (*started - *boot_up), 1e3 * (*inputs_again - *boot_up));
  EXPECT_LT(*started - *boot_up, 2.0);
  for (const int p : phases) {
    EXPECT_TRUE(p == kConstant || p == 10 || p == 6) << "phase " << p << " after the reboot";
  }
  ASSERT_FALSE(phases.empty());
  EXPECT_EQ(phases.back(), kConstant);
  const std::string journal = slurp(log);
  EXPECT_NE(journal.find("node 1: configuring (boot-up message)"), std::string::npos) << journal;
  (void)expect_valid_canopen(bus_frames, 1);
}

TEST_F(DaemonCanopenOnVcan, AbcdStoppedForTenSecondsComesBackToConstantOutputByItself) {
  const auto config =
      write("abcd.yaml", "interface: " + bus() + "\nstate: {file: " + path("state.yaml") +
                             ", min_interval_s: 0}\n" + "loops:\n  - {name: tank, node_id: 1}\n");
  const std::string log = path("abcd.log");
  Recorder bus_frames(bus(), path("restart.pcap"));
  Child plant({ABCD_PLANT, kSteadyTank, "-i", bus()}, "/dev/null");
  {
    Child abcd(daemon(config, log));
    ASSERT_TRUE(bus_frames.run(90s, [&](const Seen&) { return bus_frames.phase(0) == kConstant; }))
        << slurp(log);
    EXPECT_EQ(abcd.stop(SIGTERM), 0);
  }
  // The module times out abcd's RPDO, raises its EMCY and drops to pre-operational.
  bool went_pre_operational = false;
  (void)bus_frames.run(10s, [&](const Seen& s) {
    went_pre_operational = went_pre_operational || is(s.frame, 0x701, {0x7F});
    return false;
  });
  EXPECT_TRUE(went_pre_operational);
  const std::size_t before = bus_frames.frames().size();
  Child abcd(daemon(config, log));
  // The tank drained while the module held the pump at its fault value: abcd finds the level
  // below the band and re-identifies around what it learned (slow near the equilibrium at
  // μ* ± κ·δ*, about 40 s on fast-tank). That re-identification may also judge the plant
  // changed and learn again (seen once under ASan): what must hold is that abcd starts from
  // its state file and gets back to constant output with nobody's help.
  const bool constant =
      bus_frames.run(90s, [&](const Seen&) { return bus_frames.phase(0, before) == kConstant; });
  EXPECT_EQ(abcd.stop(SIGTERM), 0);
  EXPECT_TRUE(constant) << slurp(log) << changes(bus_frames.frames(), before);
  const auto status = daemon::frames::status_phase(0);
  bool learned_again = false;
  for (std::size_t i = before; i < bus_frames.frames().size(); ++i) {
    const Seen& s = bus_frames.frames()[i];
    if (!status.matches(s.frame)) continue;
    const int p = static_cast<int>(*can::decode(status, s.frame.payload()));
    learned_again = learned_again || p == 0;
  }
  if (constant) {
    std::printf("abcd away for 10 s: constant output again %.1f s after its restart (%s)\n",
                bus_frames.frames().back().t - bus_frames.frames()[before].t,
                learned_again ? "learned again" : "re-identified around the state file's model");
  }
  const std::string journal = slurp(log);
  EXPECT_NE(journal.find("warm start from the state file"), std::string::npos) << journal;
  (void)expect_valid_canopen(bus_frames, 1);
}

// What abcd-plant's level did after abcd was killed for good while constant: the module's
// own fault value drives the pump once abcd's RPDO deadline has run out.
struct AfterTheKill {
  std::optional<double> error_value_mv;  // what abcd last wrote to 0x6444 sub 1
  bool error_value_confirmed = false;    // and the module's answer to it
  double last_setpoint_mv = -1.0;        // abcd's last pump frame
  bool deadline_ran_out = false;         // the module's EMCY 0x8250
  double watched_s = 0.0;                // from the EMCY on
  double lowest = 1e9;                   // mm, PlantLevel from the EMCY on
  double highest = -1e9;
};

TEST_F(DaemonCanopenOnVcan, WithSafeOutputLearnedAKilledAbcdLeavesThePumpHoldingTheLevel) {
  // fast-tank-steady's band: the lower switch's lower and the upper switch's upper point.
  constexpr double kBottom = 216.25;
  constexpr double kTop = 248.75;
  constexpr double kTimeConstant = 2.7;
  const std::string log = path("abcd.log");
  const auto daemon_with = [&](const std::string& name, const std::string& safe) {
    return daemon(write(name, "interface: " + bus() +
                                  "\nstate: {enabled: false}\nloops:\n  - {name: tank, node_id: 1" +
                                  safe + "}\n"),
                  log);
  };
  const auto kill_abcd_once_constant = [this, &log](const std::string& pcap,
                                                    const std::vector<std::string>& command) {
    AfterTheKill result;
    Recorder frames(bus(), path(pcap));
    Child plant({ABCD_PLANT, kSteadyTank, "-i", bus(), "--level-frame"}, "/dev/null");
    Child abcd(command);
    const bool constant =
        frames.run(90s, [&](const Seen&) { return frames.phase(0) == kConstant; });
    EXPECT_TRUE(constant) << slurp(log);
    if (!constant) return result;
    // A moment at constant, for the error value's write and its confirmation.
    (void)frames.run(2s);
    (void)abcd.stop(SIGKILL);
    for (const Seen& s : frames.frames()) {
      const can::Frame& f = s.frame;
      if (is(f, 0x581, {0x60, 0x44, 0x64, 0x01, 0, 0, 0, 0})) {
        result.error_value_confirmed = result.error_value_mv.has_value();
      } else if (f.id == 0x601 && !f.extended && f.data[0] == 0x23 && f.data[1] == 0x44 &&
                 f.data[2] == 0x64 && f.data[3] == 0x01) {
        result.error_value_mv = static_cast<std::int16_t>(f.data[4] | (f.data[5] << 8U));
        result.error_value_confirmed = false;
      } else if (f.id == 0x301 && !f.extended && f.length >= 2) {
        result.last_setpoint_mv = static_cast<std::int16_t>(f.data[0] | (f.data[1] << 8U));
      }
    }
    const auto level = can::layout::plant_level(1);
    std::optional<double> emcy_at;
    (void)frames.run(35s, [&](const Seen& s) {
      if (s.frame.id == 0x081 && !s.frame.extended && s.frame.data[0] == 0x50 &&
          s.frame.data[1] == 0x82) {
        emcy_at = emcy_at.value_or(s.t);
      }
      if (emcy_at && level.matches(s.frame)) {
        const double y = *can::decode(level, s.frame.payload());
        result.lowest = std::min(result.lowest, y);
        result.highest = std::max(result.highest, y);
        result.watched_s = s.t - *emcy_at;
      }
      return result.watched_s >= 30.0;
    });
    result.deadline_ran_out = emcy_at.has_value();
    return result;
  };

  const AfterTheKill learned = kill_abcd_once_constant(
      "learned.pcap", daemon_with("learned.yaml", ", safe_output: learned"));
  ASSERT_TRUE(learned.error_value_mv.has_value()) << slurp(log);
  // The module holds what abcd held, to the count.
  EXPECT_EQ(*learned.error_value_mv, learned.last_setpoint_mv);
  EXPECT_TRUE(learned.error_value_confirmed);
  EXPECT_TRUE(learned.deadline_ran_out);
  EXPECT_GE(learned.watched_s, 10.0 * kTimeConstant);
  EXPECT_GT(learned.lowest, kBottom);
  EXPECT_LT(learned.highest, kTop);
  std::printf(
      "safe_output learned: fault value %.0f mV, level %.2f..%.2f mm for %.1f s "
      "after the module's deadline\n",
      *learned.error_value_mv, learned.lowest, learned.highest, learned.watched_s);

  const AfterTheKill fixed = kill_abcd_once_constant("fixed.pcap", daemon_with("fixed.yaml", ""));
  EXPECT_EQ(fixed.error_value_mv, 0.0);  // the boot's, never written again
  EXPECT_TRUE(fixed.deadline_ran_out);
  EXPECT_LT(fixed.lowest, kBottom) << "with the default fault value 0 the level leaves the band";
  std::printf("safe_output 0: level down to %.2f mm within %.1f s\n", fixed.lowest,
              fixed.watched_s);
}

// An expedited SDO download to node 1 from another client (a commissioning tool); whether
// the node confirmed it.
bool sdo_download(const std::string& interface, std::array<std::uint8_t, 8> request) {
  can::SocketOptions options;
  options.filters = {{0x581, false}};
  can::CanSocket socket(interface, options);
  can::Frame f;
  f.id = 0x601;
  f.length = 8;
  std::copy(request.begin(), request.end(), f.data.begin());
  if (socket.send(f) != can::SendStatus::kSent) return false;
  for (auto r = receive_within(socket, 1s); r.status == can::ReceiveStatus::kReceived;
       r = receive_within(socket, 1s)) {
    const can::Frame& answer = r.received.frame;
    if (answer.data[0] == 0x60 && answer.data[1] == request[1] && answer.data[2] == request[2] &&
        answer.data[3] == request[3]) {
      return true;
    }
  }
  return false;
}

TEST_F(DaemonCanopenOnVcan, EveryEmcyTheModuleRaisesIsDecodedInTheJournal) {
  const auto config = write("abcd.yaml", "interface: " + bus() +
                                             "\nstate: {enabled: false}\nloops:\n"
                                             "  - {name: tank, node_id: 1}\n");
  const std::string log = path("abcd.log");
  Recorder bus_frames(bus(), path("emcy.pcap"));
  Child plant({ABCD_PLANT, kSteadyTank, "-i", bus()}, "/dev/null");
  Child abcd(daemon(config, log));
  ASSERT_TRUE(bus_frames.run(20s, [](const Seen& s) {
    return is(s.frame, 0x000, {1, 1});
  })) << slurp(log);
  (void)bus_frames.run(1s);
  // 0x8210: a pump frame of two bytes, as an old configuration would send.
  can::CanSocket injector(bus(), {});
  can::Frame shorter;
  shorter.id = 0x301;
  shorter.length = 2;
  ASSERT_EQ(injector.send(shorter), can::SendStatus::kSent);
  (void)bus_frames.run(1s);
  // 0x8250: abcd frozen for longer than the deadline; it reads the EMCY when it thaws.
  ASSERT_EQ(kill(abcd.pid(), SIGSTOP), 0);
  (void)bus_frames.run(1500ms);
  ASSERT_EQ(kill(abcd.pid(), SIGCONT), 0);
  (void)bus_frames.run(3s);  // brought back: operational, and the error reset (EMCY 0000)
  // 0x8220: RPDO2 remapped by another tool to one output, so abcd's 8 bytes are too many.
  EXPECT_TRUE(sdo_download(bus(), {0x23, 0x01, 0x14, 0x01, 0x01, 0x03, 0x00, 0x80}));
  EXPECT_TRUE(sdo_download(bus(), {0x2F, 0x01, 0x16, 0x00, 0x00, 0x00, 0x00, 0x00}));
  EXPECT_TRUE(sdo_download(bus(), {0x23, 0x01, 0x16, 0x01, 0x10, 0x01, 0x11, 0x64}));
  EXPECT_TRUE(sdo_download(bus(), {0x2F, 0x01, 0x16, 0x00, 0x01, 0x00, 0x00, 0x00}));
  EXPECT_TRUE(sdo_download(bus(), {0x23, 0x01, 0x14, 0x01, 0x01, 0x03, 0x00, 0x00}));
  (void)bus_frames.run(1s);
  EXPECT_EQ(abcd.stop(SIGTERM), 0);
  const std::string journal = slurp(log);
  for (const char* code : {"EMCY 0x8210", "EMCY 0x8250", "EMCY 0x8220", "EMCY 0x0000"}) {
    EXPECT_NE(journal.find(code), std::string::npos) << code << " not in\n" << journal;
  }
  EXPECT_NE(journal.find("later than its RPDO deadline"), std::string::npos) << journal;
  (void)expect_valid_canopen(bus_frames, 1, 1);
}

TEST_F(DaemonCanopenOnVcan, ObjectsTheModuleRefusesAreReportedAndTheLoopGoesOn) {
  const auto config = write(
      "abcd.yaml", "interface: " + bus() +
                       "\nstate: {enabled: false}\nloops:\n  - name: tank\n    node_id: 1\n"
                       "    canopen:\n      writes:\n"
                       "        - {index: 0x1000, subindex: 0, type: u32, value: 1, name: ro}\n"
                       "        - {index: 0x2000, subindex: 1, type: u8, value: 1, name: none}\n");
  const std::string log = path("abcd.log");
  Recorder bus_frames(bus(), path("refused.pcap"));
  Child plant({ABCD_PLANT, kSteadyTank, "-i", bus()}, "/dev/null");
  Child abcd(daemon(config, log));
  const bool learning = bus_frames.run(20s, [&](const Seen&) {
    const auto p = bus_frames.phase(0);
    return p && *p != 10;
  });
  EXPECT_EQ(abcd.stop(SIGTERM), 0);
  EXPECT_TRUE(learning) << "the loop did not go on: " << slurp(log);
  const std::string journal = slurp(log);
  EXPECT_NE(journal.find("0x06010002"), std::string::npos) << journal;
  EXPECT_NE(journal.find("0x06020000"), std::string::npos) << journal;
  EXPECT_NE(journal.find("configured (2 objects refused), started"), std::string::npos) << journal;
  (void)expect_valid_canopen(bus_frames, 1);
}

TEST_F(DaemonCanopenOnVcan, TwoLoopsOnOneModuleShareOneEightByteRpdo) {
  const auto config =
      write("abcd.yaml", "interface: " + bus() +
                             "\nstate: {enabled: false}\nloops:\n"
                             "  - {name: a, node_id: 1}\n"
                             "  - name: b\n    signals:\n"
                             "      lower: {id: 0x181, start_bit: 4}\n"
                             "      upper: {id: 0x181, start_bit: 5}\n"
                             "      pump: {id: 0x301, start_bit: 16, length: 16, factor: 0.001}\n"
                             "    canopen: {node: 1, analog_output: 2}\n");
  const std::string log = path("abcd.log");
  Recorder bus_frames(bus(), path("two.pcap"));
  Child plant({ABCD_PLANT, kSteadyTank, "-i", bus(), "--second-scenario", kFastTank}, "/dev/null");
  Child abcd(daemon(config, log));
  (void)bus_frames.run(25s);
  EXPECT_EQ(abcd.stop(SIGTERM), 0);
  // Each AbcdStatus says what its loop's output is; the pump frame next to it (the one
  // before, or one right after when the output just changed) carries it in its channel.
  const auto& frames = bus_frames.frames();
  const auto channel = [](const can::Frame& f, std::size_t c) {
    return (f.data[2 * c] | (f.data[2 * c + 1] << 8U)) / 1000.0;
  };
  int pump_frames = 0;
  int statuses = 0;
  int matching = 0;
  std::optional<std::size_t> last_pump;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const can::Frame& f = frames[i].frame;
    if (f.id == 0x301 && !f.extended) {
      ++pump_frames;
      EXPECT_EQ(f.length, 8);
      last_pump = i;
      continue;
    }
    for (const unsigned loop : {0U, 1U}) {
      const auto output = daemon::frames::status_output(loop);
      if (!output.matches(f) || !last_pump) continue;
      const double said = *can::decode(output, f.payload());
      bool match = std::abs(channel(frames[*last_pump].frame, loop) - said) < 1e-3;
      for (std::size_t j = i + 1; j < frames.size() && frames[j].t - frames[i].t < 0.05; ++j) {
        const can::Frame& next = frames[j].frame;
        if (next.id == 0x301 && !next.extended)
          match = match || std::abs(channel(next, loop) - said) < 1e-3;
      }
      ++statuses;
      matching += match ? 1 : 0;
    }
  }
  std::printf("two loops on node 1: %d pump frames; %d of %d statuses match their channel\n",
              pump_frames, matching, statuses);
  EXPECT_GT(pump_frames, 150);
  EXPECT_LT(pump_frames, 2 * 25 * 10);  // one frame per period for both loops, not one each
  EXPECT_GT(statuses, 40);
  EXPECT_GE(matching, statuses * 9 / 10);
  const std::string journal = slurp(log);
  EXPECT_EQ(journal.find("EMCY 0x82"), std::string::npos) << journal;  // no PDO length error
  (void)expect_valid_canopen(bus_frames, 1);
}

// A station's failover as the bus shows it: when P1's fault contact (input 4) closed, when
// RPDO2 first had P1's output 1 at 0 and P2's output 2 running, the pump frames with either
// pump running before, P1 running after, and AbcdStatus phases `initializing` after.
struct Failover {
  double tripped_at = 0.0;
  std::optional<double> handed_over_at;
  int p1_before = 0;
  int p2_before = 0;
  int p1_after = 0;
  int initializing_after = 0;
};

std::optional<Failover> failover_on_the_bus(const std::vector<Seen>& frames) {
  const auto channel = [](const can::Frame& f, std::size_t c) {
    return (f.data[2 * c] | (f.data[2 * c + 1] << 8U)) / 1000.0;
  };
  const auto trip = std::find_if(frames.begin(), frames.end(), [](const Seen& s) {
    return s.frame.id == 0x181 && !s.frame.extended && (s.frame.data[0] & 0x10U) != 0;
  });
  if (trip == frames.end()) return std::nullopt;
  Failover r;
  r.tripped_at = trip->t;
  const auto phase = daemon::frames::status_phase(0);
  for (const Seen& s : frames) {
    const can::Frame& f = s.frame;
    const bool after = r.handed_over_at && s.t > *r.handed_over_at;
    if (after && phase.matches(f) && *can::decode(phase, f.payload()) == 0) ++r.initializing_after;
    if (f.id != 0x301 || f.extended) continue;
    if (s.t < r.tripped_at) {
      r.p1_before += channel(f, 0) > 0.0 ? 1 : 0;
      r.p2_before += channel(f, 1) > 0.0 ? 1 : 0;
    } else if (!r.handed_over_at && channel(f, 0) == 0.0 && channel(f, 1) > 0.0) {
      r.handed_over_at = s.t;
    }
    if (after) r.p1_after += channel(f, 0) > 0.0 ? 1 : 0;
  }
  return r;
}

// A lift-station pit with two pumps on one module's analog outputs 1 and 2, their fault
// contacts on inputs 4 and 5; the duty pump trips 40 s in.
TEST_F(DaemonCanopenOnVcan, AStationsDutyPumpThatTripsHandsOverToTheOtherWithinASecond) {
  const auto scenario =
      write("pit.yaml",
            "name: two-pump pit\nduration: 600\nduty: empty\nactuator: {min: 0, max: 10}\n"
            "switches: {lower: {w: 217.5, h: 2.5}, upper: {w: 247.5, h: 2.5}}\n"
            "plant: {model: first-order, T: 2.7, k: 8.09, z: 265, y0: 240}\n"
            "station: {pumps: [{name: P1}, {name: P2, capacity: 0.8}]}\n"
            "events: [{t: 40, pump_fault: P1}]\n");
  const auto config = write(
      "abcd.yaml", "interface: " + bus() +
                       "\nstate: {enabled: false}\nloops:\n  - name: pit\n    node_id: 1\n"
                       "    duty: empty\n    safe_output: 5\n    station:\n"
                       "      alternation: none\n      pumps:\n"
                       "        - {name: P1, fault: {bit: 4}}\n        - {name: P2, fault: {bit: "
                       "5}}\n");
  const std::string log = path("abcd.log");
  Recorder bus_frames(bus(), path("station.pcap"));
  Child plant({ABCD_PLANT, scenario, "-i", bus()}, "/dev/null");
  Child abcd(daemon(config, log));
  (void)bus_frames.run(65s);
  EXPECT_EQ(abcd.stop(SIGTERM), 0);
  const std::optional<Failover> seen = failover_on_the_bus(bus_frames.frames());
  ASSERT_TRUE(seen.has_value()) << "P1's fault contact never closed\n" << slurp(log);
  ASSERT_TRUE(seen->handed_over_at.has_value()) << slurp(log);
  std::printf(
      "two-pump pit: P1 ran in %d pump frames before its trip, P2 in %d; P2 had the "
      "duty %.3f s after P1's fault contact closed; phase %d at the end\n",
      seen->p1_before, seen->p2_before, *seen->handed_over_at - seen->tripped_at,
      bus_frames.phase(0).value_or(-1));
  EXPECT_GT(seen->p1_before, 100);
  EXPECT_EQ(seen->p2_before, 0) << "the standby pump stood by";
  EXPECT_LT(*seen->handed_over_at - seen->tripped_at, 1.0);
  EXPECT_EQ(seen->p1_after, 0) << "latched until clear-fault";
  EXPECT_EQ(seen->initializing_after, 0) << "no learning from nothing after the change of pump";
  EXPECT_EQ(bus_frames.phase(0), kConstant);
  const std::string journal = slurp(log);
  EXPECT_NE(journal.find("pump P1 faulted"), std::string::npos) << journal;
  EXPECT_NE(journal.find("pump P2 takes the duty from P1 (failover)"), std::string::npos)
      << journal;
  (void)expect_valid_canopen(bus_frames, 1);
}

// What the bus says of a two-module station: P1 on node 1 (with the switches), P2 on
// node 2's output 1.
struct TwoModules {
  std::optional<double> rebooted_at;  // node 2's boot-up after the start
  std::optional<double> back_at;      // node 2 operational again (its heartbeat)
  int sdo_after_reboot = 0;           // abcd configuring it again
  double longest_p1_gap = 0.0;        // between P1's frames, around the reboot
  std::optional<double> tripped_at;   // P1's contact closing
  std::optional<double> handed_over_at;
  int p2_before_trip = 0;
};

double channel0(const can::Frame& f) {
  return (f.data[0] | (f.data[1] << 8U)) / 1000.0;
}

// Node 2's reboot, its return and its configuration again.
void note_pump_module(TwoModules& r, const Seen& s, double started) {
  const can::Frame& f = s.frame;
  const bool state = f.id == 0x702 && f.length == 1;
  if (state && f.data[0] == 0x00 && !r.rebooted_at && s.t > started + 5.0) r.rebooted_at = s.t;
  if (!r.rebooted_at || r.back_at) return;
  if (state && f.data[0] == 0x05) r.back_at = s.t;
  if (f.id == 0x602) ++r.sdo_after_reboot;
}

TwoModules two_modules_on_the_bus(const std::vector<Seen>& frames) {
  TwoModules r;
  std::optional<double> last_p1;
  bool p1_stopped = false;
  for (const Seen& s : frames) {
    const can::Frame& f = s.frame;
    if (f.extended) continue;
    note_pump_module(r, s, frames.front().t);
    if (f.id == 0x181 && (f.data[0] & 0x10U) != 0 && !r.tripped_at) r.tripped_at = s.t;
    if (f.id == 0x301) {
      const bool around_reboot = r.rebooted_at && s.t < *r.rebooted_at + 5.0;
      if (last_p1 && around_reboot) r.longest_p1_gap = std::max(r.longest_p1_gap, s.t - *last_p1);
      last_p1 = s.t;
      p1_stopped = channel0(f) == 0.0;
    }
    if (f.id != 0x302 || channel0(f) <= 0.0) continue;
    if (!r.tripped_at) ++r.p2_before_trip;
    if (r.tripped_at && !r.handed_over_at && p1_stopped) r.handed_over_at = s.t;
  }
  return r;
}

// The pit's second pump on a module of its own: that module reboots while P1 runs (abcd
// brings it back, P1 runs on), and when P1 trips the pump on the other module has the duty
// within a second.
TEST_F(DaemonCanopenOnVcan, AStationOnTwoModulesRidesOutOneModulesRebootAndFailsOverAcrossThem) {
  const auto scenario =
      write("pit.yaml",
            "name: two-module pit\nduration: 600\nduty: empty\nactuator: {min: 0, max: 10}\n"
            "switches: {lower: {w: 217.5, h: 2.5}, upper: {w: 247.5, h: 2.5}}\n"
            "plant: {model: first-order, T: 2.7, k: 8.09, z: 265, y0: 240}\n"
            "station: {pumps: [{name: P1}, {name: P2, capacity: 0.8}]}\n"
            "events: [{t: 30, pump_fault: P1}]\n");
  const auto config =
      write("abcd.yaml", "interface: " + bus() +
                             "\nstate: {enabled: false}\nloops:\n  - name: pit\n    node_id: 1\n"
                             "    duty: empty\n    safe_output: 5\n    station:\n"
                             "      alternation: none\n      pumps:\n"
                             "        - {name: P1, fault: {bit: 4}}\n"
                             "        - {name: P2, node: 2, fault: {bit: 5}}\n");
  const std::string log = path("abcd.log");
  Recorder bus_frames(bus(), path("two-modules.pcap"));
  Child plant({ABCD_PLANT, scenario, "-i", bus(), "--pump-node", "2"}, "/dev/null");
  Child abcd(daemon(config, log));
  (void)bus_frames.run(12s);
  can::CanSocket injector(bus(), {});
  const auto sent = [&injector](const can::Signal& signal, double value) {
    can::Frame f;
    f.id = signal.id;
    f.extended = signal.extended;
    f.length = 3;
    can::encode(signal, value, f.payload());
    return injector.send(f) == can::SendStatus::kSent;
  };
  ASSERT_TRUE(
      sent(can::layout::plant_fault(2), static_cast<double>(can::layout::PlantFault::kReboot)));
  (void)bus_frames.run(4s);
  // P2's module is back; its pump is latched out until the clear-fault.
  ASSERT_TRUE(
      sent(daemon::frames::command(0), static_cast<double>(protocol::Command::kClearFault)));
  (void)bus_frames.run(24s);
  EXPECT_EQ(abcd.stop(SIGTERM), 0);
  const TwoModules seen = two_modules_on_the_bus(bus_frames.frames());
  const std::string journal = slurp(log);
  ASSERT_TRUE(seen.rebooted_at.has_value()) << "node 2 never rebooted\n" << journal;
  ASSERT_TRUE(seen.back_at.has_value()) << "node 2 never came back\n" << journal;
  ASSERT_TRUE(seen.tripped_at.has_value()) << journal;
  ASSERT_TRUE(seen.handed_over_at.has_value()) << journal;
  std::printf(
      "two-module pit: node 2 operational %.3f s after its boot-up (%d SDO requests), P1's "
      "frames at most %.3f s apart meanwhile; P2 had the duty %.3f s after P1's contact closed\n",
      *seen.back_at - *seen.rebooted_at, seen.sdo_after_reboot, seen.longest_p1_gap,
      *seen.handed_over_at - *seen.tripped_at);
  EXPECT_LT(*seen.back_at - *seen.rebooted_at, 2.0);
  EXPECT_GE(seen.sdo_after_reboot, 8) << "configured again";
  EXPECT_LT(seen.longest_p1_gap, 0.25) << "P1's frames went on through the other's reboot";
  EXPECT_EQ(seen.p2_before_trip, 0) << "the standby pump stood by";
  EXPECT_LT(*seen.handed_over_at - *seen.tripped_at, 1.0);
  EXPECT_NE(journal.find("pump P2 faulted (its module: node 2"), std::string::npos) << journal;
  EXPECT_NE(journal.find("cleared: pump P2 back in the station"), std::string::npos) << journal;
  EXPECT_NE(journal.find("pump P2 takes the duty from P1 (failover)"), std::string::npos)
      << journal;
  (void)expect_valid_canopen(bus_frames, 1);
  (void)expect_valid_canopen(bus_frames, 2);
}

}  // namespace
}  // namespace abcd

namespace abcd {
namespace {

// An expedited SDO upload from node 1 by another client (abcd is gone): the answer's data.
std::optional<std::int32_t> sdo_upload(const std::string& interface, std::uint16_t index,
                                       std::uint8_t sub) {
  can::SocketOptions options;
  options.filters = {{0x581, false}};
  can::CanSocket socket(interface, options);
  can::Frame f;
  f.id = 0x601;
  f.length = 8;
  f.data = {0x40,
            static_cast<std::uint8_t>(index & 0xFFU),
            static_cast<std::uint8_t>(index >> 8U),
            sub,
            0,
            0,
            0,
            0};
  if (socket.send(f) != can::SendStatus::kSent) return std::nullopt;
  const auto r = receive_within(socket, 1s);
  if (r.status != can::ReceiveStatus::kReceived) return std::nullopt;
  const can::Frame& answer = r.received.frame;
  if ((answer.data[0] & 0xE3U) != 0x43U || answer.data[1] != f.data[1] ||
      answer.data[2] != f.data[2] || answer.data[3] != sub) {
    return std::nullopt;
  }
  return static_cast<std::int32_t>(answer.data[4] | (answer.data[5] << 8U) |
                                   (answer.data[6] << 16U) | (answer.data[7] << 24U));
}

// What the module did after abcd was SIGKILLed, from its own frames: its EMCY 0x8130
// (heartbeat or life guard lost) and when, against the kill and against abcd's last
// heartbeat or guarding request, and the output it then holds, read back from it by SDO.
struct AfterAbcdDied {
  double kill_at = 0.0;
  std::optional<double> last_supervision;  // abcd's last 0x77F heartbeat or 0x701 request
  std::optional<double> emcy_at;
  std::optional<std::int32_t> output;
  std::optional<int> last_setpoint;
};

// From the bus: abcd's last sign of life the module watches (a guarded module abcd's guarding
// requests only: its heartbeat between two requests would pass for one), the last setpoint
// and the EMCY.
void read_the_bus(const std::vector<Seen>& frames, bool guarded, AfterAbcdDied& result) {
  for (const Seen& s : frames) {
    const can::Frame& f = s.frame;
    if (f.extended) continue;
    const bool watched = guarded ? (f.id == 0x701 && f.remote) : (f.id == 0x77F && !f.remote);
    if (watched) {
      if (s.t <= result.kill_at + 0.05) result.last_supervision = s.t;
    } else if (f.id == 0x301 && f.length >= 2 && !result.emcy_at) {
      result.last_setpoint = f.data[0] | (f.data[1] << 8U);
    } else if (f.id == 0x081 && f.data[0] == 0x30 && f.data[1] == 0x81 && !result.emcy_at) {
      result.emcy_at = s.t;
    }
  }
}

TEST_F(DaemonCanopenOnVcan, AKilledAbcdPutsAModuleWithoutRpdoDeadlineAtItsFaultValue) {
  const std::string log = path("abcd.log");
  const auto kill_abcd = [&](const std::string& profile) {
    AfterAbcdDied result;
    const bool guarded = profile == "guarding-only";
    // Nothing but the node-ID, the profile's EDS and a fault value of 3 V.
    const auto config =
        write(profile + ".yaml",
              "interface: " + bus() +
                  "\nstate: {enabled: false}\nloops:\n  - {name: tank, node_id: 1, "
                  "safe_output: 3, canopen: {eds: " ABCD_SOURCE_DIR "/tests/eds/abcd-plant-" +
                  profile + ".eds}}\n");
    Recorder frames(bus(), path(profile + ".pcap"));
    Child plant({ABCD_PLANT, kSteadyTank, "-i", bus(), "--profile", profile}, "/dev/null");
    Child abcd(daemon(config, log));
    const bool started = frames.run(20s, [](const Seen& s) { return is(s.frame, 0x000, {1, 1}); });
    EXPECT_TRUE(started) << slurp(log);
    if (!started) return result;
    (void)frames.run(2s);  // the module's watch armed, the pump driven
    result.kill_at =
        std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
    (void)abcd.stop(SIGKILL);
    (void)frames.run(3s, [&](const Seen& s) {
      return s.frame.id == 0x081 && !s.frame.extended && s.frame.data[0] == 0x30 &&
             s.frame.data[1] == 0x81;
    });
    read_the_bus(frames.frames(), guarded, result);
    result.output = sdo_upload(bus(), 0x6411, 1);
    (void)expect_valid_canopen(frames, 1);
    return result;
  };

  // A module whose heartbeat consumer watches abcd's heartbeat (1 s), and one that is
  // node-guarded (100 ms, life time factor 3): the defaults.
  for (const auto& [profile, watch_s] :
       {std::pair{"no-deadline", 1.0}, std::pair{"guarding-only", 0.3}}) {
    const AfterAbcdDied after = kill_abcd(profile);
    ASSERT_TRUE(after.emcy_at.has_value()) << profile << ": no EMCY 0x8130\n" << slurp(log);
    ASSERT_TRUE(after.last_supervision.has_value()) << profile;
    const double since_last = *after.emcy_at - *after.last_supervision;
    const double since_kill = *after.emcy_at - after.kill_at;
    EXPECT_GE(since_last, watch_s - 0.01) << profile;
    EXPECT_LE(since_last, watch_s + 0.1) << profile;
    EXPECT_LE(since_kill, watch_s + 0.1) << profile;
    EXPECT_EQ(after.output, 3000) << profile << ": the fault value, in mV";
    std::printf(
        "%s: EMCY 0x8130 %.3f s after the SIGKILL, %.3f s after abcd's last %s (watch %.1f s); "
        "pump %d mV before, %d mV after\n",
        profile, since_kill, since_last,
        std::string(profile) == "guarding-only" ? "guarding request" : "heartbeat", watch_s,
        after.last_setpoint.value_or(-1), after.output.value_or(-1));
  }
}

}  // namespace
}  // namespace abcd
