// Executes a Script (app/script.hpp) against a running HMI, one frame at a time: it decides the
// pointer for the next frame from the previous frame's drawn targets, and tells the frame loop
// when to snapshot and when to stop.
#pragma once

#include <string>
#include <vector>

#include "app/model.hpp"
#include "app/script.hpp"
#include "ui.hpp"

namespace boomdamp::hmi {

class ScriptRunner {
 public:
  explicit ScriptRunner(std::vector<ScriptStep> steps) : steps_(std::move(steps)) {}

  struct Action {
    PointerInput pointer;
    std::string snapshot;  // non-empty: save the frame about to be drawn here
    bool quit = false;
    bool failed = false;
    std::string message;  // why it failed
  };
  // Before each frame. `drawn` is what the previous frame drew.
  Action Step(const AppModel& model, const DrawnFrame& drawn, double now_s);
  // After the frame was drawn: checks that need this frame's texts.
  Action AfterFrame(const AppModel& model, const DrawnFrame& drawn, double now_s);
  bool done() const { return index_ >= steps_.size(); }

 private:
  Action Fail(const ScriptStep& s, const std::string& why);
  void Next(double now_s);

  std::vector<ScriptStep> steps_;
  std::size_t index_ = 0;
  double step_started_s_ = -1;
  int phase_ = 0;  // within a click: 0 move, 1 down, 2 up
  PointerInput pointer_;
  bool check_pending_ = false;
};

}  // namespace boomdamp::hmi
