// The [ipc] and [store] sections of the daemon config: defaults, strict keys, clear errors.
#include "boomdamp/daemon/config.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "boomdamp/safety/watchdog.hpp"
#include "boomdamp/toml_reader.hpp"

using boomdamp::ConfigError;
using boomdamp::daemon::load_daemon_config;

namespace {

const std::string kAssets = BOOMDAMP_ASSETS;

std::string base_config() {
  std::ifstream in(kAssets + "/config/boomdampd.toml");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The repository's config with `extra` appended, in a temp file.
class ConfigFile {
 public:
  explicit ConfigFile(const std::string& extra) {
    char tmpl[] = "/tmp/boomdamp-config-test-XXXXXX.toml";
    const int fd = ::mkstemps(tmpl, 5);
    path_ = tmpl;
    const std::string text = base_config() + "\n" + extra;
    EXPECT_EQ(::write(fd, text.data(), text.size()), static_cast<ssize_t>(text.size()));
    ::close(fd);
  }
  ~ConfigFile() { std::filesystem::remove(path_); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

std::string error_of(const std::string& extra) {
  ConfigFile f(extra);
  try {
    load_daemon_config(f.path());
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(IpcConfig, DefaultsWhenTheSectionsAreAbsent) {
  ::unsetenv("RUNTIME_DIRECTORY");
  ::setenv("XDG_RUNTIME_DIR", "/run/user/1234", 1);
  ::unsetenv("STATE_DIRECTORY");
  ::setenv("XDG_STATE_HOME", "/home/op/.local/state", 1);
  ConfigFile f("");
  const auto c = load_daemon_config(f.path());
  EXPECT_EQ(c.ipc.socket_path, "/run/user/1234/boomdamp/boomdampd.sock");
  EXPECT_EQ(c.ipc.operator_groups, std::vector<std::string>{"boomdamp"});
  EXPECT_EQ(c.ipc.technician_groups, std::vector<std::string>{"boomdamp-tech"});
  EXPECT_EQ(c.ipc.technician_uids, std::vector<std::int64_t>{0});
  EXPECT_TRUE(c.ipc.tcp_listen.empty());
  EXPECT_TRUE(c.store.enabled);
  EXPECT_EQ(c.store.path, "/home/op/.local/state/boomdamp/sessions.db");
  EXPECT_EQ(c.store.telemetry_rate_hz, 100);
  EXPECT_EQ(c.file_hash.rfind("fnv1a64:", 0), 0u);
  EXPECT_EQ(c.file_hash.size(), 8u + 16u);
  ::unsetenv("XDG_RUNTIME_DIR");
  ::unsetenv("XDG_STATE_HOME");
  ::setenv("STATE_DIRECTORY", "/var/lib/boomdamp", 1);
  EXPECT_EQ(load_daemon_config(f.path()).store.path, "/var/lib/boomdamp/sessions.db");
  EXPECT_EQ(load_daemon_config(f.path()).ipc.socket_path, "/run/boomdamp/boomdampd.sock");
  ::unsetenv("STATE_DIRECTORY");
}

TEST(IpcConfig, EveryKeyIsRead) {
  ConfigFile f(R"(
[ipc]
socket_path = "/tmp/x/boomdampd.sock"
socket_group = "users"
operator_groups = ["users", "boomdamp"]
technician_groups = []
operator_uids = [65534]
technician_uids = []
max_clients = 4
client_queue_bytes = 32768
client_stuck_timeout_ms = 500
tcp_listen = "127.0.0.1:7420"
tcp_allow_remote = false
tcp_token = "0123456789abcdef"
tcp_role = "technician"

[store]
enabled = true
path = "/tmp/x/s.db"
machine_id = "pump-7"
telemetry_rate_hz = 50
batch_interval_ms = 200
busy_timeout_ms = 100
max_backlog_rows = 5000
)");
  const auto c = load_daemon_config(f.path());
  EXPECT_EQ(c.ipc.socket_path, "/tmp/x/boomdampd.sock");
  EXPECT_EQ(c.ipc.socket_group, "users");
  EXPECT_EQ(c.ipc.operator_groups.size(), 2u);
  EXPECT_TRUE(c.ipc.technician_groups.empty());
  EXPECT_EQ(c.ipc.operator_uids, std::vector<std::int64_t>{65534});
  EXPECT_TRUE(c.ipc.technician_uids.empty());
  EXPECT_EQ(c.ipc.max_clients, 4);
  EXPECT_EQ(c.ipc.client_queue_bytes, 32768u);
  EXPECT_EQ(c.ipc.client_stuck_timeout_ms, 500u);
  EXPECT_EQ(c.ipc.tcp_listen, "127.0.0.1:7420");
  EXPECT_EQ(c.ipc.tcp_role, "technician");
  EXPECT_EQ(c.store.machine_id, "pump-7");
  EXPECT_EQ(c.store.telemetry_rate_hz, 50);
  EXPECT_EQ(c.store.batch_interval_ms, 200u);
  EXPECT_EQ(c.store.max_backlog_rows, 5000u);
}

TEST(IpcConfig, ClearErrors) {
  EXPECT_NE(error_of("[ipc]\nsocket_pth = \"/x\"\n").find("key 'ipc.socket_pth': unknown key"),
            std::string::npos);
  EXPECT_NE(error_of("[store]\nmachine = \"x\"\n").find("key 'store.machine': unknown key"),
            std::string::npos);
  EXPECT_NE(error_of("[ipc]\nsocket_path = \"relative.sock\"\n").find("must be an absolute path"),
            std::string::npos);
  EXPECT_NE(error_of("[ipc]\noperator_groups = \"boomdamp\"\n").find("must be an array of strings"),
            std::string::npos);
  EXPECT_NE(error_of("[ipc]\noperator_uids = [-1]\n").find("key 'ipc.operator_uids'"),
            std::string::npos);
  EXPECT_NE(
      error_of("[ipc]\ntcp_role = \"admin\"\n").find("must be \"operator\" or \"technician\""),
      std::string::npos);
  EXPECT_NE(
      error_of("[ipc]\ntcp_listen = \"127.0.0.1:7420\"\n").find("needs a token of at least 16"),
      std::string::npos);
  EXPECT_NE(error_of("[ipc]\ntcp_listen = \"0.0.0.0:7420\"\ntcp_token = \"0123456789abcdef\"\n")
                .find("'0.0.0.0' is not a loopback address; set tcp_allow_remote = true"),
            std::string::npos);
  EXPECT_EQ(error_of("[ipc]\ntcp_listen = \"0.0.0.0:7420\"\ntcp_token = "
                     "\"0123456789abcdef\"\ntcp_allow_remote = true\n"),
            "");
  EXPECT_EQ(error_of("[ipc]\ntcp_listen = \"[::1]:7420\"\ntcp_token = \"0123456789abcdef\"\n"), "");
  EXPECT_NE(error_of("[ipc]\ntcp_listen = \"localhost:7420\"\ntcp_token = \"0123456789abcdef\"\n")
                .find("numeric"),
            std::string::npos);
  EXPECT_NE(error_of("[ipc]\ntcp_listen = \"127.0.0.1:70000\"\ntcp_token = \"0123456789abcdef\"\n")
                .find("port must be 1..65535"),
            std::string::npos);
  EXPECT_NE(error_of("[store]\ntelemetry_rate_hz = 200\n")
                .find("must not exceed telemetry.rate_hz (100)"),
            std::string::npos);
  EXPECT_NE(
      error_of("[store]\npath = \"s.db\"\n").find("key 'store.path': must be an absolute path"),
      std::string::npos);
  EXPECT_NE(error_of("[ipc]\nmax_clients = 0\n").find("key 'ipc.max_clients'"), std::string::npos);
}

TEST(IpcConfig, BuildTreeBinariesUseTheRepositorysConfig) {
  // This test binary runs from the build tree's bin/: installed copies use /etc (install test).
  EXPECT_EQ(boomdamp::daemon::default_config_path(), kAssets + "/config/boomdampd.toml");
}

TEST(IpcConfig, HashDiffersWithContent) {
  EXPECT_NE(boomdamp::daemon::fnv1a64("a = 1"), boomdamp::daemon::fnv1a64("a = 2"));
  EXPECT_EQ(boomdamp::daemon::fnv1a64(""), 0xcbf29ce484222325ULL);
  EXPECT_EQ(boomdamp::daemon::fnv1a64("a"), 0xaf63dc4c8601ec8cULL);  // the published FNV-1a vector
}

// Issue 21, item 4: every watchdog threshold is declared once (safety::kWatchdogThresholds), and
// that declaration is what the config reads and what its errors say.
TEST(WatchdogConfigKeys, EveryThresholdIsAKeyOfTheConfig) {
  using boomdamp::safety::kWatchdogThresholds;
  using boomdamp::safety::WatchdogConfig;
  using boomdamp::safety::WatchdogThreshold;
  const WatchdogConfig defaults;
  std::string table = "[watchdog]\n";
  std::vector<double> want;
  for (const WatchdogThreshold& t : kWatchdogThresholds) {
    // Halfway from the default to an end of its range: read, and not the default.
    const double end = t.get(defaults) < t.max ? t.max : t.min;
    double v = 0.5 * (t.get(defaults) + end);
    if (t.kind == WatchdogThreshold::Kind::kCount) v = std::floor(v);
    want.push_back(v);
    std::ostringstream line;
    line.precision(17);
    line << t.key << " = " << v;
    if (t.kind != WatchdogThreshold::Kind::kCount && v == std::floor(v)) line << ".0";
    table += line.str() + "\n";
  }
  ConfigFile f(table);
  const auto cfg = load_daemon_config(f.path());
  for (std::size_t i = 0; i < kWatchdogThresholds.size(); ++i) {
    const WatchdogThreshold& t = kWatchdogThresholds[i];
    EXPECT_NEAR(t.get(cfg.watchdog), want[i], 1e-6 * std::abs(want[i])) << t.key;
    EXPECT_NE(t.get(cfg.watchdog), t.get(defaults)) << t.key << ": the default, not read";
    EXPECT_TRUE(t.in_range(t.get(defaults))) << t.key;
    EXPECT_EQ(boomdamp::safety::find_watchdog_threshold(t.field), &t);
    EXPECT_STRNE(t.why, "") << t.key;
  }
}

TEST(WatchdogConfigKeys, AnErrorNamesTheRangeAndWhy) {
  EXPECT_NE(error_of("[watchdog]\nforce_step_max_N = 10.0\n")
                .find("key 'watchdog.force_step_max_N': must be [100, 1e+06] N (per frame; above "
                      "the gauges' noise (300 N) and the boom's own steps), got 10"),
            std::string::npos)
      << error_of("[watchdog]\nforce_step_max_N = 10.0\n");
  EXPECT_NE(
      error_of("[watchdog]\nposition_frozen_frames = 5\n").find("must be 0 (off) or [10, 100000]"),
      std::string::npos);
  EXPECT_NE(error_of("[watchdog]\nhmi_heartbeat_timeout_ms = 250.0\n")
                .find("must be [20, 200] ms (a jog needs a heartbeat this fresh"),
            std::string::npos);
  // In range alone, but not with the others: 0.2 mm/s for 100 frames is 4 encoder steps.
  EXPECT_NE(error_of("[watchdog]\nposition_frozen_min_speed_m_s = 2e-4\n")
                .find("key 'watchdog.position_frozen_min_speed_m_s': together with the other keys"),
            std::string::npos);
  EXPECT_NE(error_of("[watchdog]\nforce_frozen_frames = 10.5\n").find("must be an integer"),
            std::string::npos);
  EXPECT_EQ(error_of("[watchdog]\nforce_frozen_frames = 0\n"), "") << "0 switches it off";
}

// Issue 18 §2: the shipped [schedule] (off, every point inside [limits], d not below the fixed
// d), and a point's mistakes named.
TEST(ScheduleConfig, TheShippedTableAndItsErrors) {
  const auto cfg = load_daemon_config(kAssets + "/config/boomdampd.toml");
  const auto& p = cfg.controller;
  EXPECT_EQ(p.schedule_enabled, 0.0);
  ASSERT_EQ(p.schedule.size, 12U);  // six poses of assets/envelope/default.toml, empty and full
  for (std::size_t i = 0; i < p.schedule.size; ++i) {
    const auto& q = p.schedule.points[i];
    EXPECT_GE(q.c_N_per_m, p.c_min_N_per_m);
    EXPECT_LE(q.c_N_per_m, p.c_max_N_per_m);
    EXPECT_GE(q.d_Ns_per_m, p.d_Ns_per_m) << i;
    EXPECT_LE(q.d_Ns_per_m, p.d_max_Ns_per_m);
    EXPECT_NE(q.line_filled, -1) << i;
  }
  const std::string point = "[[schedule.point]]\nname = \"extra\"\n";
  EXPECT_EQ(error_of(point + "inclination_deg = [0, 0, 0, 0]\nc_N_per_m = 1e6\nd_Ns_per_m = "
                             "1.2e6\n"),
            "");
  EXPECT_NE(error_of(point + "inclination_deg = [0, 0, 0]\nc_N_per_m = 1e6\nd_Ns_per_m = 1.2e6\n")
                .find("inclination_deg': needs the 4 arms"),
            std::string::npos);
  EXPECT_NE(error_of(point + "inclination_deg = [0, 0, 0, 0]\nline = \"wet\"\nc_N_per_m = "
                             "1e6\nd_Ns_per_m = 1.2e6\n")
                .find("must be \"full\", \"empty\" or \"any\""),
            std::string::npos);
  EXPECT_NE(error_of(point + "inclination_deg = [0, 0, 0, 0]\nc_N_per_m = 9e6\nd_Ns_per_m = "
                             "1.2e6\n")
                .find("c_N_per_m"),
            std::string::npos);
  EXPECT_NE(
      error_of(point + "inclination_deg = [0, 0, 0, 0]\nd_Ns_per_m = 1.2e6\n").find("c_N_per_m"),
      std::string::npos);
  EXPECT_NE(error_of(point + "inclination_deg = [0, 0, 0, 0]\nc_N_per_m = 1e6\nd_Ns_per_m = "
                             "1.2e6\ngain = 2\n")
                .find("unknown key"),
            std::string::npos);
  EXPECT_NE(error_of(point + "inclination_deg = [0, 0, 0, 270]\nc_N_per_m = 1e6\nd_Ns_per_m = "
                             "1.2e6\n")
                .find("[-180, 180]"),
            std::string::npos);
}
