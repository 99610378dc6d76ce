// Named fixture states for snapshots and golden tests: each fills a model through the same calls
// the IPC client makes, with synthetic telemetry at fixed times, so that a scene looks the same on
// every run. No daemon needed.
#pragma once

#include <string>
#include <vector>

#include "model.hpp"

namespace boomdamp::hmi {

struct SceneSpec {
  std::string name;
  std::string description;
  int width_px = 1280;
  int height_px = 800;
  bool night = false;
  Role role = Role::kOperator;
  double now_s = 100.0;  // the frame's time: fixed
};

const std::vector<SceneSpec>& Scenes();
// Fills *model (a fresh one) for the scene; false if there is no such scene.
bool BuildScene(const std::string& name, AppModel* model, SceneSpec* spec);

// The parameter table of the daemon's defaults (assets/config/boomdampd.toml), as a welcome
// message would carry it. A fixture: the live HMI takes the table from the daemon.
std::vector<ParamEntry> FixtureParams();
// A session with an undamped swing, then damping on: for the technician scene and report tests.
SessionData FixtureSession(std::int64_t id);

}  // namespace boomdamp::hmi
