#include "abcd/daemon/state_file.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <boost/crc.hpp>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string_view>
#include <system_error>
#include <utility>

#include "abcd/config/yaml_reader.hpp"
#include "abcd/util/posix.hpp"

namespace abcd::daemon {

namespace {

constexpr const char* kChecksumKey = "checksum: crc32:";

std::uint32_t crc32(const std::string& text) {
  boost::crc_32_type crc;
  crc.process_bytes(text.data(), text.size());
  return crc.checksum();
}

std::string hex(std::uint64_t value, int digits) {
  char buffer[17];
  (void)std::snprintf(buffer, sizeof buffer, "%0*llx", digits,
                      static_cast<unsigned long long>(value));
  return buffer;
}

std::string utc(std::int64_t unix_seconds, const char* format) {
  const auto time = static_cast<std::time_t>(unix_seconds);
  std::tm parts{};
  (void)gmtime_r(&time, &parts);
  char buffer[32];
  return std::strftime(buffer, sizeof buffer, format, &parts) > 0 ? buffer : "?";
}

void describe_signal(std::ostringstream& out, const can::Signal& s) {
  out << s.id << ',' << s.extended << ',' << s.start_bit << ',' << s.length << ','
      << static_cast<int>(s.order) << ',' << s.is_signed << ',' << s.factor << ',' << s.offset
      << ';';
}

// ".NAME.SUFFIX" for the file NAME. Appended, not `"." + name`: GCC 12 at -O3 reports a
// false -Wrestrict inside libstdc++ for a literal prepended to a temporary string (GCC PR 105329).
std::string hidden_name(const std::filesystem::path& file, std::string_view suffix) {
  std::string name = ".";
  name += file.filename().string();
  name += suffix;
  return name;
}

constexpr double kMaxCount = 0x1p50;  // far beyond any pump's life, far inside a double

void write_counters(YAML::Emitter& out, const RunCounters& c) {
  out << YAML::Key << "pump_starts" << YAML::Value << c.pump_starts;
  out << YAML::Key << "starts_refused" << YAML::Value << c.starts_refused;
  out << YAML::Key << "pump_run_s" << YAML::Value << c.pump_run;
  out << YAML::Key << "full_speed_equivalent_s" << YAML::Value << c.full_speed_equivalent;
  out << YAML::Key << "pumped_band_volumes" << YAML::Value << c.pumped_bands;
  if (c.commissioned_gain) {
    out << YAML::Key << "commissioned_gain" << YAML::Value << *c.commissioned_gain;
  }
  if (c.commissioned_gain && c.commissioned_time_constant) {
    out << YAML::Key << "commissioned_time_constant_s" << YAML::Value
        << *c.commissioned_time_constant;
  }
  out << YAML::Key << "time_in_phase_s" << YAML::Value << YAML::BeginMap;
  for (std::size_t i = 0; i < c.in_phase.size(); ++i) {
    if (c.in_phase[i] <= 0.0) continue;
    out << YAML::Key << std::string(to_string(static_cast<StatusPhase>(i))) << YAML::Value
        << c.in_phase[i];
  }
  out << YAML::EndMap;
}

void write_pumps(YAML::Emitter& out, const std::vector<PumpState>& pumps) {
  if (pumps.empty()) return;
  out << YAML::Key << "pumps" << YAML::Value << YAML::BeginSeq;
  for (const PumpState& p : pumps) {
    const control::PumpRecord& r = p.record;
    out << YAML::BeginMap;
    out << YAML::Key << "name" << YAML::Value << p.name;
    if (p.duty) out << YAML::Key << "duty" << YAML::Value << true;
    if (r.scale) {
      out << YAML::Key << (r.integrating ? "crossing_effort" : "delta_star") << YAML::Value
          << *r.scale;
    }
    if (r.dead_input > 0.0) out << YAML::Key << "dead_input" << YAML::Value << r.dead_input;
    if (r.dead_input_assumed) out << YAML::Key << "dead_input_assumed" << YAML::Value << true;
    if (r.faulted) out << YAML::Key << "faulted" << YAML::Value << true;
    out << YAML::Key << "starts" << YAML::Value << r.starts;
    out << YAML::Key << "run_s" << YAML::Value << r.run_time;
    out << YAML::Key << "full_speed_equivalent_s" << YAML::Value << r.full_speed_equivalent;
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
}

std::vector<PumpState> read_pumps(config::YamlMap& m) {
  std::vector<PumpState> pumps;
  if (!m.has("pumps")) return pumps;
  const config::Range count{0.0, kMaxCount};
  for (config::YamlMap p : m.sequence_of_maps("pumps")) {
    PumpState s;
    s.name = p.string("name");
    s.duty = p.boolean_or("duty", false);
    control::PumpRecord& r = s.record;
    if (p.has("delta_star") && p.has("crossing_effort")) {
      throw p.error("crossing_effort", "a pump's scale is delta_star or crossing_effort");
    }
    r.integrating = p.has("crossing_effort");
    r.scale = p.optional_number(r.integrating ? "crossing_effort" : "delta_star",
                                config::Range::positive());
    r.dead_input = p.number_or("dead_input", 0.0, config::Range::non_negative());
    r.dead_input_assumed = p.boolean_or("dead_input_assumed", false);
    r.faulted = p.boolean_or("faulted", false);
    r.starts = static_cast<std::uint64_t>(p.integer_or("starts", 0, 0, 1L << 50));
    r.run_time = p.number_or("run_s", 0.0, count);
    r.full_speed_equivalent = p.number_or("full_speed_equivalent_s", 0.0, count);
    p.finish();
    pumps.push_back(std::move(s));
  }
  return pumps;
}

RunCounters read_counters(config::YamlMap& m) {
  RunCounters c;
  const config::Range count{0.0, kMaxCount};
  c.pump_starts = static_cast<std::uint64_t>(m.integer_or("pump_starts", 0, 0, 1L << 50));
  c.starts_refused = static_cast<std::uint64_t>(m.integer_or("starts_refused", 0, 0, 1L << 50));
  c.pump_run = m.number_or("pump_run_s", 0.0, count);
  c.full_speed_equivalent = m.number_or("full_speed_equivalent_s", 0.0, count);
  c.pumped_bands = m.number_or("pumped_band_volumes", 0.0, count);
  c.commissioned_gain = m.optional_number("commissioned_gain", config::Range::positive());
  c.commissioned_time_constant =
      m.optional_number("commissioned_time_constant_s", config::Range::positive());
  config::YamlMap phases = m.map_or_empty("time_in_phase_s");
  for (std::size_t i = 0; i < c.in_phase.size(); ++i) {
    const std::string name(to_string(static_cast<StatusPhase>(i)));
    c.in_phase[i] = phases.number_or(name, 0.0, count);
  }
  phases.finish();
  return c;
}

StateRead bad(std::string problem) {
  StateRead r;
  r.problem = std::move(problem);
  return r;
}

}  // namespace

std::string plant_fingerprint(const LoopConfig& loop) {
  std::ostringstream out;
  out.precision(17);
  out << loop.params.name << ';';
  describe_signal(out, loop.lower.signal);
  describe_signal(out, loop.upper.signal);
  describe_signal(out, loop.pump);
  out << loop.lower.invert << loop.upper.invert << ';' << loop.params.actuator.min << ','
      << loop.params.actuator.max;
  // Only an emptying loop adds its duty: the fingerprints of filling loops stay what they
  // were before duties existed, and so do their state files.
  if (loop.params.duty == Duty::kEmpty) out << ";empty";
  const std::string text = out.str();
  boost::crc_optimal<64, 0x42F0E1EBA9EA3693ULL, ~0ULL, ~0ULL, true, true> crc;  // CRC-64/XZ
  crc.process_bytes(text.data(), text.size());
  return hex(crc.checksum(), 16);
}

std::string serialize_state(const StateFile& state) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  out << YAML::Key << "schema" << YAML::Value << kStateSchema;
  out << YAML::Key << "written_at" << YAML::Value << state.written_at;
  out << YAML::Key << "written_utc" << YAML::Value << utc(state.written_at, "%Y-%m-%dT%H:%M:%SZ");
  out << YAML::Key << "loops" << YAML::Value << YAML::BeginMap;
  for (const auto& [name, entry] : state.loops) {
    out << YAML::Key << name << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "fingerprint" << YAML::Value << entry.fingerprint;
    out << YAML::Key << "mu_star" << YAML::Value << entry.model.mu_star;
    out << YAML::Key << "delta_star" << YAML::Value << entry.model.delta_star;
    if (entry.model.integrating()) {
      out << YAML::Key << "integrating" << YAML::Value << true;
      out << YAML::Key << "crossing_effort" << YAML::Value << entry.model.crossing_effort;
    } else {
      out << YAML::Key << "time_constant_s" << YAML::Value << entry.model.time_constant;
    }
    if (entry.model.dead_input > 0.0) {
      out << YAML::Key << "dead_input" << YAML::Value << entry.model.dead_input;
    }
    out << YAML::Key << "gain_ratio" << YAML::Value << entry.model.gain_ratio();
    out << YAML::Key << "learned_from_cycles" << YAML::Value << entry.learned_from_cycles;
    out << YAML::Key << "learned_at" << YAML::Value << entry.learned_at;
    out << YAML::Key << "phase" << YAML::Value << entry.phase;
    out << YAML::Key << "faults" << YAML::Value << static_cast<unsigned>(entry.faults);
    write_counters(out, entry.counters);
    write_pumps(out, entry.pumps);
    out << YAML::EndMap;
  }
  out << YAML::EndMap << YAML::EndMap;
  std::string body =
      "# abcd state file: what each loop learned (abcd --show-state reads it).\n"
      "# Written by abcd; an edited file fails its checksum and is set aside.\n";
  body += out.c_str();
  body += '\n';
  return seal_state(body);
}

std::string seal_state(const std::string& body) {
  return body + kChecksumKey + hex(crc32(body), 8) + '\n';
}

StateRead parse_state(const std::string& text) {
  if (text.empty()) return bad("the file is empty");
  const std::size_t at = text.rfind(kChecksumKey);
  if (at == std::string::npos || (at != 0 && text[at - 1] != '\n')) {
    return bad("no checksum line: the file is truncated or not a state file");
  }
  const std::string body = text.substr(0, at);
  std::string stated = text.substr(at + std::char_traits<char>::length(kChecksumKey));
  if (!stated.empty() && stated.back() == '\n') stated.pop_back();
  if (stated.size() != 8 || stated != hex(crc32(body), 8)) {
    return bad("checksum mismatch: the file is damaged or was edited");
  }
  try {
    const std::string source = "state file";
    const YAML::Node root_node = config::parse_yaml(body, source);
    config::YamlMap root(root_node, source, "");
    const long schema = root.integer_or("schema", 0, 0, 1L << 30);
    if (schema < 1 || schema > kStateSchema) {
      return bad("schema " + std::to_string(schema) + ", this abcd reads schemas 1 to " +
                 std::to_string(kStateSchema));
    }
    StateFile state;
    state.written_at = root.integer_or("written_at", 0, 0, 1L << 40);
    (void)root.string_or("written_utc", "");
    config::YamlMap loops_map = root.map_or_empty("loops");
    const YAML::Node loops = root_node["loops"];
    if (loops) {
      for (const auto& item : loops) {
        const auto name = item.first.as<std::string>();
        config::YamlMap m = loops_map.map(name);
        LoopState e;
        e.fingerprint = m.string("fingerprint");
        e.model.mu_star = m.number("mu_star", {});
        e.model.delta_star = m.number("delta_star", config::Range::non_negative());
        if (m.boolean_or("integrating", false)) {
          e.model.crossing_effort = m.number("crossing_effort", config::Range::positive());
        } else {
          e.model.time_constant = m.number("time_constant_s", config::Range::positive());
        }
        e.model.dead_input = m.number_or("dead_input", 0.0, config::Range::non_negative());
        (void)m.number_or("gain_ratio", 0.0, {});  // derived, kept for people reading it
        e.learned_from_cycles =
            static_cast<std::uint64_t>(m.integer_or("learned_from_cycles", 0, 0, 1L << 40));
        e.learned_at = m.integer_or("learned_at", 0, 0, 1L << 40);
        e.phase = m.string_or("phase", "");
        e.faults = static_cast<std::uint8_t>(m.integer_or("faults", 0, 0, 255));
        e.counters = read_counters(m);
        e.pumps = read_pumps(m);
        m.finish();
        state.loops.emplace(name, e);
      }
    }
    loops_map.finish();
    root.finish();
    StateRead r;
    r.state = std::move(state);
    return r;
  } catch (const config::ConfigError& e) {
    return bad(e.what());
  } catch (const YAML::Exception& e) {
    return bad(std::string("not a state file: ") + e.what());
  }
}

StateRead read_state_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) {
      StateRead r;
      r.missing = true;
      return r;
    }
    return bad("cannot be read");
  }
  std::ostringstream text;
  text << in.rdbuf();
  return parse_state(text.str());
}

void write_state_file(const std::string& path, const std::string& text) {
  const std::filesystem::path target(path);
  const std::filesystem::path directory =
      target.has_parent_path() ? target.parent_path() : std::filesystem::path(".");
  const std::string temporary = (directory / hidden_name(target, ".tmp")).string();
  {
    const util::Fd file(open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644),
                        "state file: open temporary file");
    std::size_t written = 0;
    while (written < text.size()) {
      const ssize_t n = write(file.get(), text.data() + written, text.size() - written);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        const int error = n < 0 ? errno : ENOSPC;
        (void)unlink(temporary.c_str());
        util::throw_system_error("state file: write", error);
      }
      written += static_cast<std::size_t>(n);
    }
    if (fsync(file.get()) != 0) {
      const int error = errno;
      (void)unlink(temporary.c_str());
      util::throw_system_error("state file: fsync", error);
    }
  }
  if (rename(temporary.c_str(), path.c_str()) != 0) {
    const int error = errno;
    (void)unlink(temporary.c_str());
    util::throw_system_error("state file: rename", error);
  }
  // The rename itself reaches the disk only with the directory.
  const util::Fd dir(open(directory.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC),
                     "state file: open directory");
  if (fsync(dir.get()) != 0) util::throw_system_error("state file: fsync directory");
}

StateLock::StateLock(const std::string& state_path) {
  const std::filesystem::path target(state_path);
  path_ = (target.parent_path() / hidden_name(target, ".lock")).string();
  util::Fd file(open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644));
  // Left by another user (root's --forget): flock needs no write access.
  if (!file.valid() && errno == EACCES) file.reset(open(path_.c_str(), O_RDONLY | O_CLOEXEC));
  if (!file.valid()) {
    problem_ = std::error_code(errno, std::generic_category()).message();
    return;
  }
  if (flock(file.get(), LOCK_EX | LOCK_NB) != 0) {
    const int error = errno;
    if (error == EWOULDBLOCK) {
      char text[32] = {};
      const ssize_t n = pread(file.get(), text, sizeof text - 1, 0);
      other_holder_ = n > 0 ? std::strtol(text, nullptr, 10) : 0;
    } else {
      problem_ = std::error_code(error, std::generic_category()).message();
    }
    return;
  }
  fd_ = std::move(file);
  const std::string pid = std::to_string(getpid()) + "\n";
  // Failing to write it loses only the holder's name in other processes' messages.
  if (ftruncate(fd_.get(), 0) == 0) (void)pwrite(fd_.get(), pid.data(), pid.size(), 0);
}

std::string set_aside(const std::string& path, std::int64_t now_unix) {
  const std::string aside = path + ".bad-" + utc(now_unix, "%Y%m%dT%H%M%SZ");
  return rename(path.c_str(), aside.c_str()) == 0 ? aside : std::string();
}

std::int64_t earliest_plausible_unix_time() {
  return ABCD_SOURCE_DATE;
}

EntryAge entry_age(std::int64_t learned_at, std::int64_t now_unix, std::int64_t plausible_from) {
  EntryAge age;
  if (learned_at < plausible_from) {
    age.unknown_because = "learned at " + utc(learned_at, "%Y-%m-%d %H:%M:%S UTC") +
                          ", before this abcd's source date: the clock was not set yet";
  } else if (now_unix < plausible_from) {
    age.unknown_because = "the clock reads " + utc(now_unix, "%Y-%m-%d %H:%M:%S UTC") +
                          ", before this abcd's source date: it is not set yet";
  } else if (learned_at > now_unix) {
    age.unknown_because = "learned at " + utc(learned_at, "%Y-%m-%d %H:%M:%S UTC") +
                          ", after the clock's now: it was stepped back since";
  } else {
    age.seconds = now_unix - learned_at;
  }
  return age;
}

std::string entry_problem(const LoopState& entry, const LoopConfig& loop, std::int64_t now_unix,
                          double max_age_s) {
  if (entry.fingerprint != plant_fingerprint(loop)) {
    return "learned for another plant configuration (signals, inversion or actuator range "
           "changed)";
  }
  const EntryAge age = entry_age(entry.learned_at, now_unix);
  if (max_age_s > 0.0 && age.seconds && static_cast<double>(*age.seconds) > max_age_s) {
    return "stale: learned " + std::to_string(*age.seconds / 86400) +
           " days ago (state.max_age_days)";
  }
  const ActuatorRange& range = loop.params.actuator;
  const control::LearnedModel& m = entry.model;
  // The integrating limit has no δ*; what it has instead is the effort to cross the band.
  const bool amplitude_known = m.integrating()
                                   ? m.crossing_effort > 0.0 && std::isfinite(m.crossing_effort)
                                   : m.delta_star > 0.0 && std::isfinite(m.delta_star);
  const bool dead_input_below_mu = m.dead_input >= 0.0 && m.dead_input <= m.mu_star;
  if (!(m.mu_star >= range.min && m.mu_star <= range.max && std::isfinite(m.mu_star) &&
        amplitude_known && dead_input_below_mu)) {
    return "learned values outside the actuator range";
  }
  return {};
}

namespace {

// A station's pumps, one line each.
void describe_pumps(std::ostringstream& out, const std::vector<PumpState>& pumps) {
  char line[160];
  for (const PumpState& p : pumps) {
    const control::PumpRecord& r = p.record;
    (void)std::snprintf(line, sizeof line, "  pump %s%s: %.2f h run, %llu starts", p.name.c_str(),
                        p.duty ? " (duty)" : "", r.run_time / 3600.0,
                        static_cast<unsigned long long>(r.starts));
    out << line;
    if (r.scale) {
      (void)std::snprintf(line, sizeof line, ", %s %.3f", r.integrating ? "E" : "delta*", *r.scale);
      out << line;
    } else {
      out << ", not run alone yet";
    }
    if (r.dead_input > 0.0) {
      (void)std::snprintf(line, sizeof line, ", dead %.3f", r.dead_input);
      out << line;
      if (r.dead_input_assumed) out << " (not configured: taken over or measured)";
    }
    if (r.full_speed_equivalent > 0.0) {
      (void)std::snprintf(line, sizeof line, ", %.2f h at full speed",
                          r.full_speed_equivalent / 3600.0);
      out << line;
    }
    out << (r.faulted ? ", FAULTED (latched until clear-fault)\n" : "\n");
  }
}

}  // namespace

std::string describe_state(const StateFile& state) {
  std::ostringstream out;
  out << "state written " << utc(state.written_at, "%Y-%m-%d %H:%M:%S UTC") << ", "
      << state.loops.size() << " loop(s)\n";
  char line[256];
  for (const auto& [name, e] : state.loops) {
    out << "\nloop " << name << " (plant fingerprint " << e.fingerprint << ")\n";
    (void)std::snprintf(line, sizeof line, "  mu*    %.3f   (constant output)\n", e.model.mu_star);
    out << line;
    (void)std::snprintf(line, sizeof line, "  delta* %.3f   (gain ratio k/(H/2) = %.4f)\n",
                        e.model.delta_star, e.model.gain_ratio());
    out << line;
    if (e.model.integrating()) {
      (void)std::snprintf(line, sizeof line, "  T      integrating (crossing effort %.3f)\n",
                          e.model.crossing_effort);
    } else {
      (void)std::snprintf(line, sizeof line, "  T      %.3f s\n", e.model.time_constant);
    }
    out << line;
    if (e.model.dead_input > 0.0) {
      (void)std::snprintf(line, sizeof line,
                          "  dead   %.3f   (the pump moves nothing at or below)\n",
                          e.model.dead_input);
      out << line;
    }
    out << "  learned " << utc(e.learned_at, "%Y-%m-%d %H:%M:%S UTC") << " from "
        << e.learned_from_cycles << " switching cycle(s); phase then: " << e.phase << '\n';
    const RunCounters& c = e.counters;
    (void)std::snprintf(line, sizeof line,
                        "  pump   %.2f h run, %llu starts (%llu refused), %.2f h at full speed "
                        "equivalent\n",
                        c.pump_run / 3600.0, static_cast<unsigned long long>(c.pump_starts),
                        static_cast<unsigned long long>(c.starts_refused),
                        c.full_speed_equivalent / 3600.0);
    out << line;
    (void)std::snprintf(line, sizeof line, "  pumped %.2f band volumes", c.pumped_bands);
    out << line;
    if (c.commissioned_gain) {
      (void)std::snprintf(line, sizeof line,
                          "; gain at commissioning %.6g band volumes per second and output unit",
                          *c.commissioned_gain);
      out << line;
    }
    out << "\n  time in phases:";
    for (std::size_t i = 0; i < c.in_phase.size(); ++i) {
      if (c.in_phase[i] <= 0.0) continue;
      (void)std::snprintf(line, sizeof line, " %s %.2f h",
                          std::string(to_string(static_cast<StatusPhase>(i))).c_str(),
                          c.in_phase[i] / 3600.0);
      out << line;
    }
    out << "\n  fault bits then 0x" << hex(e.faults, 2) << '\n';
    describe_pumps(out, e.pumps);
  }
  return out.str();
}

}  // namespace abcd::daemon
