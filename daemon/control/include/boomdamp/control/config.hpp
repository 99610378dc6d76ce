// The daemon's config file (assets/config/boomdampd.toml): every key validated, unknown keys and
// out-of-range values are one clear line naming the key. The lockstep simulator reads the very
// same file, so a run in simulation uses the parameters the machine would.
#pragma once

#include <string>

#include "boomdamp/control/params.hpp"

namespace boomdamp::control {

struct LoopConfig {
  double rate_hz = 500;  // control loop; every sensor and command message runs at this rate
};

struct DaemonConfig {
  std::string file;
  LoopConfig loop;
  ControllerParams controller;
};

// Throws boomdamp::ConfigError.
DaemonConfig load_daemon_config(const std::string& path);
// The repository's default config (assets/config/boomdampd.toml) path, for tools run from the
// build tree.
std::string default_config_path();

}  // namespace boomdamp::control
