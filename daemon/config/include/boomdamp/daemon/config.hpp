// The daemon's config file (assets/config/boomdampd.toml): every key validated; an unknown key, a
// wrong type or a value out of range is one clear line naming the key, and nothing starts. The
// lockstep simulator reads the very same file, so a run in simulation uses the parameters the
// machine would.
#pragma once

#include <cstdint>
#include <string>

#include "boomdamp/control/params.hpp"
#include "boomdamp/safety/supervisor.hpp"
#include "boomdamp/safety/watchdog.hpp"

namespace boomdamp::daemon {

struct LoopConfig {
  double rate_hz = 500;     // control loop; every sensor and command message runs at this rate
  int rt_priority = 80;     // SCHED_FIFO priority when permitted (1..99)
  int cpu = -1;             // pin the RT thread to this CPU, -1 = no pinning
  bool lock_memory = true;  // mlockall + prefaulted stack when permitted
};

struct BusConfig {
  std::string url = "udp:239.255.42.1:42000";  // socketcan:can0 on a machine
};

struct TelemetryConfig {
  double rate_hz = 100;  // samples handed from the RT thread to the writers
};

struct DaemonConfig {
  std::string file;
  LoopConfig loop;
  BusConfig bus;
  TelemetryConfig telemetry;
  control::ControllerParams controller;
  safety::WatchdogConfig watchdog;
  safety::SupervisorConfig supervisor;
};

// Throws boomdamp::ConfigError.
DaemonConfig load_daemon_config(const std::string& path);
// The default config: the repository's assets/config/boomdampd.toml in a build tree,
// /etc/boomdamp/boomdampd.toml once installed.
std::string default_config_path();

}  // namespace boomdamp::daemon
