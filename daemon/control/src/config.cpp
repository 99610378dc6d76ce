#include "boomdamp/control/config.hpp"

#include <map>

#include "boomdamp/toml_reader.hpp"

#ifndef BOOMDAMP_DEFAULT_CONFIG
#define BOOMDAMP_DEFAULT_CONFIG "/etc/boomdamp/boomdampd.toml"
#endif

namespace boomdamp::control {

std::string default_config_path() { return BOOMDAMP_DEFAULT_CONFIG; }

DaemonConfig load_daemon_config(const std::string& path) {
  toml::table root = TableReader::parse_file(path);
  TableReader r(root, path);
  DaemonConfig cfg;
  cfg.file = path;
  cfg.controller = default_params();

  if (auto loop = r.get_table("loop")) {
    cfg.loop.rate_hz = loop->get_double("rate_hz", cfg.loop.rate_hz, 50, 2000);
    loop->finish();
  }

  // Parameter sections from the one table in params.cpp.
  std::map<std::string, TableReader, std::less<>> sections;
  for (const ParamSpec& s : kParamSpecs) {
    auto it = sections.find(s.section);
    if (it == sections.end()) {
      auto t = r.get_table(s.section);
      if (!t) continue;
      it = sections.emplace(std::string(s.section), *t).first;
    }
    TableReader& t = it->second;
    cfg.controller.*(s.field) = t.get_double(s.key, s.default_value, s.min, s.max);
  }
  for (auto& [name, t] : sections) t.finish();

  if (auto vc = r.get_table("valve_curve")) {
    const auto cmd = vc->get_double_array("command");
    const auto open = vc->get_double_array("opening");
    if (cmd.size() != open.size()) vc->fail("opening", "needs as many values as command");
    if (cmd.size() < 2 || cmd.size() > kMaxCurvePoints) {
      vc->fail("command", "needs 2 to " + std::to_string(kMaxCurvePoints) + " points");
    }
    ValveCurve& c = cfg.controller.valve_curve;
    c.size = cmd.size();
    for (size_t i = 0; i < cmd.size(); ++i) c.command[i] = cmd[i], c.opening[i] = open[i];
    vc->finish();
  }
  r.finish();
  const std::string err = validate(cfg.controller);
  if (!err.empty()) throw ConfigError(path + ": " + err);
  return cfg;
}

}  // namespace boomdamp::control
