#include "boomdamp/daemon/config.hpp"

#include <map>

#include "boomdamp/toml_reader.hpp"

#ifndef BOOMDAMP_DEFAULT_CONFIG
#define BOOMDAMP_DEFAULT_CONFIG "/etc/boomdamp/boomdampd.toml"
#endif

namespace boomdamp::daemon {

std::string default_config_path() { return BOOMDAMP_DEFAULT_CONFIG; }

namespace {

using safety::kNsPerMs;
using safety::WatchdogConfig;

// [watchdog] keys. Ranges live in safety::validate(WatchdogConfig), which names the field; times
// are written in ms in the file and kept in ns.
struct DoubleKey {
  const char* key;
  double WatchdogConfig::*field;
};
struct CountKey {
  const char* key;
  std::uint32_t WatchdogConfig::*field;
};
struct TimeKey {
  const char* key;
  std::uint64_t WatchdogConfig::*field;
};
constexpr DoubleKey kWatchdogDoubles[] = {
    {"position_margin_m", &WatchdogConfig::position_margin_m},
    {"force_max_abs_N", &WatchdogConfig::force_max_abs_N},
    {"pressure_max_Pa", &WatchdogConfig::pressure_max_Pa},
    {"position_step_max_m", &WatchdogConfig::position_step_max_m},
    {"force_step_max_N", &WatchdogConfig::force_step_max_N},
    {"pressure_step_max_Pa", &WatchdogConfig::pressure_step_max_Pa},
    {"position_frozen_min_speed_m_s", &WatchdogConfig::position_frozen_min_speed_m_s},
    {"force_tolerance_N", &WatchdogConfig::force_tolerance_N},
    {"force_tolerance_fraction", &WatchdogConfig::force_tolerance_fraction},
    {"period_tolerance_fraction", &WatchdogConfig::period_tolerance_fraction},
    {"stroke_end_margin_m", &WatchdogConfig::stroke_end_margin_m},
};
constexpr CountKey kWatchdogCounts[] = {
    {"force_frozen_frames", &WatchdogConfig::force_frozen_frames},
    {"pressure_frozen_frames", &WatchdogConfig::pressure_frozen_frames},
    {"position_frozen_frames", &WatchdogConfig::position_frozen_frames},
    {"rx_errors_max", &WatchdogConfig::rx_errors_max},
    {"jitter_events_max", &WatchdogConfig::jitter_events_max},
    {"overrun_max", &WatchdogConfig::overrun_max},
    {"overrun_window_cycles", &WatchdogConfig::overrun_window_cycles},
};
constexpr TimeKey kWatchdogTimes[] = {
    {"force_implausible_persistence_ms", &WatchdogConfig::force_implausible_persistence_ns},
    {"rx_error_window_ms", &WatchdogConfig::rx_error_window_ns},
    {"jitter_window_ms", &WatchdogConfig::jitter_window_ns},
    {"valve_response_grace_ms", &WatchdogConfig::valve_response_grace_ns},
    {"hmi_heartbeat_timeout_ms", &WatchdogConfig::hmi_heartbeat_timeout_ns},
};

void read_watchdog(TableReader& t, WatchdogConfig& w) {
  for (const DoubleKey& k : kWatchdogDoubles) w.*(k.field) = t.get_double(k.key, w.*(k.field));
  for (const CountKey& k : kWatchdogCounts) {
    w.*(k.field) = static_cast<std::uint32_t>(t.get_int(k.key, w.*(k.field), 0, 1000000));
  }
  for (const TimeKey& k : kWatchdogTimes) {
    const double ms = t.get_double(k.key, static_cast<double>(w.*(k.field)) / kNsPerMs, 0, 600e3);
    w.*(k.field) = static_cast<std::uint64_t>(ms * kNsPerMs);
  }
  if (const char* bad = safety::validate(w)) {
    // Name the key as written in the file (times are in ms there).
    std::string key = bad;
    if (key.size() > 3 && key.ends_with("_ns")) key = key.substr(0, key.size() - 3) + "_ms";
    t.fail(key, "out of its allowed range (see daemon/safety/include/boomdamp/safety/watchdog.hpp)");
  }
}

}  // namespace

DaemonConfig load_daemon_config(const std::string& path) {
  toml::table root = TableReader::parse_file(path);
  TableReader r(root, path);
  DaemonConfig cfg;
  cfg.file = path;
  cfg.controller = control::default_params();

  if (auto loop = r.get_table("loop")) {
    cfg.loop.rate_hz = loop->get_double("rate_hz", cfg.loop.rate_hz, 50, 2000);
    cfg.loop.rt_priority = static_cast<int>(loop->get_int("rt_priority", cfg.loop.rt_priority, 1, 99));
    cfg.loop.cpu = static_cast<int>(loop->get_int("cpu", cfg.loop.cpu, -1, 1023));
    cfg.loop.lock_memory = loop->get_bool("lock_memory", cfg.loop.lock_memory);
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

  cfg.watchdog = safety::with_controller_geometry(cfg.watchdog, cfg.controller);
  if (auto wd = r.get_table("watchdog")) {
    read_watchdog(*wd, cfg.watchdog);
    wd->finish();
  }
  if (auto sv = r.get_table("supervisor")) {
    const double settle_ms = sv->get_double(
        "cause_settle_ms", static_cast<double>(cfg.supervisor.cause_settle_ns) / kNsPerMs, 0, 10e3);
    cfg.supervisor.cause_settle_ns = static_cast<std::uint64_t>(settle_ms * kNsPerMs);
    sv->finish();
  }
  if (const char* bad = safety::validate(cfg.supervisor,
                                         static_cast<std::uint64_t>(1e9 / cfg.loop.rate_hz))) {
    throw ConfigError(path + ": key 'supervisor." + std::string(bad) + "': out of range");
  }
  r.finish();
  return cfg;
}

}  // namespace boomdamp::daemon
