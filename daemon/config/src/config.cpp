#include "boomdamp/daemon/config.hpp"

#include <arpa/inet.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "boomdamp/ipc/protocol.hpp"
#include "boomdamp/toml_reader.hpp"

// The repository's config, for binaries run from the build tree (see default_config_path()).
#ifndef BOOMDAMP_DEFAULT_CONFIG
#define BOOMDAMP_DEFAULT_CONFIG "/etc/boomdamp/boomdampd.toml"
#endif
// The build tree's bin/ directory; empty: every binary counts as installed.
#ifndef BOOMDAMP_BUILD_BIN_DIR
#define BOOMDAMP_BUILD_BIN_DIR ""
#endif

namespace boomdamp::daemon {

namespace {
constexpr const char* kInstalledConfig = "/etc/boomdamp/boomdampd.toml";
}

std::string default_config_path() {
  const std::string build_bin = BOOMDAMP_BUILD_BIN_DIR;
  if (build_bin.empty()) return kInstalledConfig;
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return kInstalledConfig;
  const auto bin = std::filesystem::weakly_canonical(build_bin, ec);
  if (!ec && exe.parent_path() == bin) return BOOMDAMP_DEFAULT_CONFIG;
  return kInstalledConfig;
}

std::string default_store_path() {
  auto env = [](const char* n) -> std::string {
    const char* v = std::getenv(n);
    return v == nullptr ? std::string() : std::string(v);
  };
  if (const std::string sd = env("STATE_DIRECTORY"); !sd.empty()) {
    return sd.substr(0, sd.find(':')) + "/sessions.db";
  }
  if (const std::string x = env("XDG_STATE_HOME"); !x.empty()) return x + "/boomdamp/sessions.db";
  if (const std::string home = env("HOME"); !home.empty() && ::geteuid() != 0) {
    return home + "/.local/state/boomdamp/sessions.db";
  }
  return "/var/lib/boomdamp/sessions.db";
}

std::uint64_t fnv1a64(std::string_view bytes) noexcept {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (const char c : bytes) {
    h ^= static_cast<unsigned char>(c);
    h *= 0x100000001b3ULL;
  }
  return h;
}

namespace {

// "127.0.0.1:7420", "[::1]:7420". Returns the host part; fails through `t` on anything else.
std::string check_tcp_listen(TableReader& t, const std::string& v, bool allow_remote) {
  const auto colon = v.rfind(':');
  if (colon == std::string::npos || colon == 0) t.fail("tcp_listen", "must be HOST:PORT");
  std::string host = v.substr(0, colon);
  const std::string port = v.substr(colon + 1);
  if (host.size() > 2 && host.front() == '[' && host.back() == ']') {
    host = host.substr(1, host.size() - 2);
  }
  char* end = nullptr;
  const long p = std::strtol(port.c_str(), &end, 10);
  if (port.empty() || *end != '\0' || p < 1 || p > 65535) {
    t.fail("tcp_listen", "port must be 1..65535, got '" + port + "'");
  }
  in_addr a4{};
  in6_addr a6{};
  bool loopback = false;
  if (::inet_pton(AF_INET, host.c_str(), &a4) == 1) {
    loopback = (ntohl(a4.s_addr) >> 24) == 127;
  } else if (::inet_pton(AF_INET6, host.c_str(), &a6) == 1) {
    loopback = IN6_IS_ADDR_LOOPBACK(&a6);
  } else {
    t.fail("tcp_listen", "host must be a numeric IPv4 or [IPv6] address, got '" + host + "'");
  }
  if (!loopback && !allow_remote) {
    t.fail("tcp_listen", "'" + host +
                             "' is not a loopback address; set tcp_allow_remote = true to "
                             "listen beyond this machine");
  }
  return host;
}

void read_ipc(TableReader& t, IpcConfig& c) {
  c.socket_path = t.get_string("socket_path", c.socket_path);
  if (!c.socket_path.empty() && c.socket_path.front() != '/') {
    t.fail("socket_path", "must be an absolute path (the abstract namespace is not used)");
  }
  if (c.socket_path.size() >= 108) t.fail("socket_path", "longer than a Unix socket path may be");
  c.socket_group = t.get_string("socket_group", c.socket_group);
  c.operator_groups = t.get_string_array("operator_groups", c.operator_groups);
  c.technician_groups = t.get_string_array("technician_groups", c.technician_groups);
  c.operator_uids = t.get_int_array("operator_uids", c.operator_uids, 0, 4294967294LL);
  c.technician_uids = t.get_int_array("technician_uids", c.technician_uids, 0, 4294967294LL);
  c.max_clients = static_cast<int>(t.get_int("max_clients", c.max_clients, 1, 256));
  c.client_queue_bytes = static_cast<std::size_t>(
      t.get_int("client_queue_bytes", static_cast<std::int64_t>(c.client_queue_bytes),
                std::int64_t{16} * 1024, std::int64_t{64} << 20));
  c.client_stuck_timeout_ms = static_cast<std::uint32_t>(
      t.get_int("client_stuck_timeout_ms", c.client_stuck_timeout_ms, 100, 60000));
  c.tcp_allow_remote = t.get_bool("tcp_allow_remote", c.tcp_allow_remote);
  c.tcp_listen = t.get_string("tcp_listen", c.tcp_listen);
  c.tcp_token = t.get_string("tcp_token", c.tcp_token);
  c.tcp_role = t.get_string("tcp_role", c.tcp_role);
  if (!ipc::role_from_name(c.tcp_role)) {
    t.fail("tcp_role", "must be \"operator\" or \"technician\"");
  }
  if (!c.tcp_listen.empty()) {
    check_tcp_listen(t, c.tcp_listen, c.tcp_allow_remote);
    if (c.tcp_token.size() < 16) {
      t.fail("tcp_token", "a TCP listener needs a token of at least 16 characters");
    }
  }
}

void read_store(TableReader& t, StoreConfig& c) {
  c.enabled = t.get_bool("enabled", c.enabled);
  c.path = t.get_string("path", c.path);
  if (!c.path.empty() && c.path.front() != '/') t.fail("path", "must be an absolute path");
  c.machine_id = t.get_string("machine_id", c.machine_id);
  c.telemetry_rate_hz = t.get_double("telemetry_rate_hz", c.telemetry_rate_hz, 0, 1000);
  c.batch_interval_ms =
      static_cast<std::uint32_t>(t.get_int("batch_interval_ms", c.batch_interval_ms, 10, 5000));
  c.busy_timeout_ms =
      static_cast<std::uint32_t>(t.get_int("busy_timeout_ms", c.busy_timeout_ms, 0, 5000));
  c.max_backlog_rows = static_cast<std::size_t>(t.get_int(
      "max_backlog_rows", static_cast<std::int64_t>(c.max_backlog_rows), 1000, 10'000'000));
}

using safety::kNsPerMs;
using safety::WatchdogConfig;
using safety::WatchdogThreshold;

// "[0.05, 5] m/s", "0 (off) or [10, 100000]": a threshold's range as the config error and the
// docs say it.
std::string range_text(const WatchdogThreshold& t) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "%s[%g, %g]%s%s", t.zero_is_off ? "0 (off) or " : "", t.min, t.max,
                t.unit[0] ? " " : "", t.unit);
  return buf;
}

// [watchdog] keys: one per entry of safety::kWatchdogThresholds, which also gives the range and
// the reason an error names. The cross checks (the frozen encoder's travel, the stroke-end margin
// against the stroke) are validate()'s, named the same way.
void read_watchdog(TableReader& t, WatchdogConfig& w) {
  for (const WatchdogThreshold& th : safety::kWatchdogThresholds) {
    if (!t.has(th.key)) continue;
    const double v =
        th.kind == WatchdogThreshold::Kind::kCount
            ? static_cast<double>(t.get_int(th.key, 0, std::numeric_limits<std::int32_t>::min(),
                                            std::numeric_limits<std::int32_t>::max()))
            : t.get_double(th.key, th.get(w));
    if (!th.in_range(v)) {
      char got[32];
      std::snprintf(got, sizeof got, "%g", v);
      t.fail(th.key, "must be " + range_text(th) + " (" + th.why + "), got " + got);
    }
    th.set(w, v);
  }
  if (const char* bad = safety::validate(w)) {
    const WatchdogThreshold* th = safety::find_watchdog_threshold(bad);
    t.fail(th != nullptr ? th->key : bad,
           th != nullptr ? std::string("together with the other keys: ") + th->why
                         : std::string("out of its allowed range"));
  }
}

}  // namespace

namespace {

// `bytes`: the text `root` was parsed from, for file_hash.
DaemonConfig config_from_table(const toml::table& root, const std::string& path,
                               std::string_view bytes) {
  TableReader r(root, path);
  DaemonConfig cfg;
  cfg.file = path;
  cfg.controller = control::default_params();

  if (auto loop = r.get_table("loop")) {
    cfg.loop.rate_hz = loop->get_double("rate_hz", cfg.loop.rate_hz, 50, 2000);
    cfg.loop.rt_priority =
        static_cast<int>(loop->get_int("rt_priority", cfg.loop.rt_priority, 1, 99));
    cfg.loop.cpu = static_cast<int>(loop->get_int("cpu", cfg.loop.cpu, -1, 1023));
    cfg.loop.lock_memory = loop->get_bool("lock_memory", cfg.loop.lock_memory);
    cfg.loop.phase_lock = loop->get_bool("phase_lock", cfg.loop.phase_lock);
    cfg.loop.phase_lock_lag_us =
        loop->get_double("phase_lock_lag_us", cfg.loop.phase_lock_lag_us, 20, 5000);
    cfg.loop.phase_lock_max_step_us =
        loop->get_double("phase_lock_max_step_us", cfg.loop.phase_lock_max_step_us, 1, 200);
    if (cfg.loop.phase_lock_lag_us * 1e-6 >= 0.5 / cfg.loop.rate_hz) {
      loop->fail("phase_lock_lag_us", "must be under half the loop's period (" +
                                          std::to_string(0.5e6 / cfg.loop.rate_hz) + " us)");
    }
    loop->finish();
  }
  if (auto bus = r.get_table("bus")) {
    cfg.bus.url = bus->get_string("url", cfg.bus.url);
    bus->finish();
  }
  if (auto tel = r.get_table("telemetry")) {
    cfg.telemetry.rate_hz = tel->get_double("rate_hz", cfg.telemetry.rate_hz, 1, 1000);
    tel->finish();
  }
  if (cfg.telemetry.rate_hz > cfg.loop.rate_hz) {
    throw ConfigError(path + ": key 'telemetry.rate_hz': must not exceed loop.rate_hz");
  }
  if (auto ipc_t = r.get_table("ipc")) {
    read_ipc(*ipc_t, cfg.ipc);
    ipc_t->finish();
  }
  if (cfg.ipc.socket_path.empty()) cfg.ipc.socket_path = ipc::default_socket_path();
  if (auto st = r.get_table("store")) {
    read_store(*st, cfg.store);
    st->finish();
  }
  if (cfg.store.path.empty()) cfg.store.path = default_store_path();
  if (cfg.store.telemetry_rate_hz > cfg.telemetry.rate_hz) {
    throw ConfigError(path +
                      ": key 'store.telemetry_rate_hz': must not exceed telemetry.rate_hz (" +
                      ipc::format_number(cfg.telemetry.rate_hz) + ")");
  }
  {
    char hex[32];
    std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(fnv1a64(bytes)));
    cfg.file_hash = std::string("fnv1a64:") + hex;
  }

  // Controller parameter sections from the one table in daemon/control/src/params.cpp.
  std::map<std::string, TableReader, std::less<>> sections;
  for (const control::ParamSpec& s : control::kParamSpecs) {
    auto it = sections.find(s.section);
    if (it == sections.end()) {
      auto t = r.get_table(s.section);
      if (!t) continue;
      it = sections.emplace(std::string(s.section), *t).first;
    }
    cfg.controller.*(s.field) = it->second.get_double(s.key, s.default_value, s.min, s.max);
  }
  // [[schedule.point]] (issue 18 §2), in the [schedule] table that also holds schedule.enabled.
  if (auto it = sections.find("schedule"); it != sections.end()) {
    control::Schedule& sc = cfg.controller.schedule;
    std::vector<TableReader> points = it->second.get_table_array("point");
    if (points.size() > control::kMaxSchedulePoints) {
      it->second.fail("point", "at most " + std::to_string(control::kMaxSchedulePoints) +
                                   " points, got " + std::to_string(points.size()));
    }
    sc.size = points.size();
    for (std::size_t i = 0; i < points.size(); ++i) {
      TableReader& pt = points[i];
      control::SchedulePoint& q = sc.points[i];
      cfg.schedule_names.push_back(pt.get_string("name", ""));
      const std::vector<double> inc = pt.get_double_array("inclination_deg");
      if (inc.size() != control::kPoseArms) {
        pt.fail("inclination_deg", "needs the 4 arms' inclinations A, B, C, D (deg)");
      }
      for (std::size_t a = 0; a < control::kPoseArms; ++a) {
        if (inc[a] < -180 || inc[a] > 180) pt.fail("inclination_deg", "must be in [-180, 180]");
        q.inclination_deg[a] = inc[a];
      }
      const std::string line = pt.get_string("line", "any");
      if (line == "full") {
        q.line_filled = 1;
      } else if (line == "empty") {
        q.line_filled = 0;
      } else if (line == "any") {
        q.line_filled = -1;
      } else {
        pt.fail("line", "must be \"full\", \"empty\" or \"any\", got \"" + line + "\"");
      }
      // Against [limits] once those are known to be valid (below): a crossed box is its own error.
      q.c_N_per_m = pt.require_double("c_N_per_m", 1e3, 1e9);
      q.d_Ns_per_m = pt.require_double("d_Ns_per_m", 1e3, 1e9);
      pt.finish();
    }
  }
  for (auto& [name, t] : sections) t.finish();

  if (auto vc = r.get_table("valve_curve")) {
    const auto cmd = vc->get_double_array("command");
    const auto open = vc->get_double_array("opening");
    if (cmd.size() != open.size()) vc->fail("opening", "needs as many values as command");
    if (cmd.size() < 2 || cmd.size() > control::kMaxCurvePoints) {
      vc->fail("command", "needs 2 to " + std::to_string(control::kMaxCurvePoints) + " points");
    }
    control::ValveCurve& c = cfg.controller.valve_curve;
    c.size = cmd.size();
    for (size_t i = 0; i < cmd.size(); ++i) c.command[i] = cmd[i], c.opening[i] = open[i];
    vc->finish();
  }
  const std::string err = control::validate(cfg.controller);
  if (!err.empty()) throw ConfigError(path + ": " + err);
  for (std::size_t i = 0; i < cfg.controller.schedule.size; ++i) {
    const control::ControllerParams& cp = cfg.controller;
    const control::SchedulePoint& q = cp.schedule.points[i];
    const auto outside = [&](const char* key, double v, double lo, double hi) {
      if (v >= lo && v <= hi) return;
      char msg[160];
      std::snprintf(msg, sizeof msg,
                    ": key 'schedule.point[%zu].%s': must be within [limits] [%g, %g], got %g", i,
                    key, lo, hi, v);
      throw ConfigError(path + msg);
    };
    outside("c_N_per_m", q.c_N_per_m, cp.c_min_N_per_m, cp.c_max_N_per_m);
    outside("d_Ns_per_m", q.d_Ns_per_m, cp.d_min_Ns_per_m, cp.d_max_Ns_per_m);
  }

  cfg.watchdog = safety::with_controller_geometry(cfg.watchdog, cfg.controller);
  if (auto wd = r.get_table("watchdog")) {
    read_watchdog(*wd, cfg.watchdog);
    wd->finish();
  }
  if (auto sv = r.get_table("supervisor")) {
    const auto ms_key = [&](std::string_view key, std::uint64_t& ns, double lo_ms, double hi_ms) {
      ns = static_cast<std::uint64_t>(
          sv->get_double(key, static_cast<double>(ns) / kNsPerMs, lo_ms, hi_ms) * kNsPerMs);
    };
    ms_key("cause_settle_ms", cfg.supervisor.cause_settle_ns, 0, 10e3);
    ms_key("resume_settle_ms", cfg.supervisor.resume_settle_ns, 2, 5e3);
    ms_key("hold_max_ms", cfg.supervisor.hold_max_ns, 10, 60e3);
    cfg.supervisor.hold_repeat_max = static_cast<std::uint32_t>(sv->get_int(
        "hold_repeat_max", cfg.supervisor.hold_repeat_max, 1, safety::kHoldRepeatCapacity - 1));
    cfg.supervisor.hold_repeat_window_ns = static_cast<std::uint64_t>(
        sv->get_double("hold_repeat_window_s",
                       static_cast<double>(cfg.supervisor.hold_repeat_window_ns) / 1e9, 1, 3600) *
        1e9);
    sv->finish();
  }
  if (const char* bad =
          safety::validate(cfg.supervisor, static_cast<std::uint64_t>(1e9 / cfg.loop.rate_hz))) {
    // The supervisor names its field; the config's key has the unit it is written in.
    std::string key = bad;
    if (key == "cause_settle_ns") key = "cause_settle_ms";
    if (key == "resume_settle_ns") key = "resume_settle_ms";
    if (key == "hold_max_ns") key = "hold_max_ms (must exceed resume_settle_ms)";
    if (key == "hold_repeat_window_ns") key = "hold_repeat_window_s";
    throw ConfigError(path + ": key 'supervisor." + key + "': out of range");
  }
  r.finish();
  return cfg;
}

}  // namespace

DaemonConfig load_daemon_config(const std::string& path) {
  const toml::table root = TableReader::parse_file(path);
  std::ifstream in(path, std::ios::binary);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return config_from_table(root, path, bytes.str());
}

DaemonConfig parse_daemon_config(std::string_view text, const std::string& name) {
  return config_from_table(TableReader::parse_text(text, name), name, text);
}

std::string watchdog_thresholds_markdown() {
  std::string out = "| [watchdog] key | default | range | why |\n|---|---|---|---|\n";
  const safety::WatchdogConfig defaults;
  for (const WatchdogThreshold& t : safety::kWatchdogThresholds) {
    char def[48];
    std::snprintf(def, sizeof def, "%g%s%s", t.get(defaults), t.unit[0] ? " " : "", t.unit);
    out +=
        std::string("| `") + t.key + "` | " + def + " | " + range_text(t) + " | " + t.why + " |\n";
  }
  return out;
}

}  // namespace boomdamp::daemon
