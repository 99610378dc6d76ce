#include "script_runner.hpp"

#include <sys/stat.h>

namespace boomdamp::hmi {

ScriptRunner::Action ScriptRunner::Fail(const ScriptStep& s, const std::string& why) {
  Action a;
  a.quit = a.failed = true;
  a.message = "script line " + std::to_string(s.line) + ": " + why;
  return a;
}

void ScriptRunner::Next(double now_s) {
  ++index_;
  step_started_s_ = now_s;
  phase_ = 0;
}

ScriptRunner::Action ScriptRunner::Step(const AppModel& model, const DrawnFrame& drawn,
                                        double now_s) {
  using K = ScriptStep::Kind;
  Action a;
  // Several instantaneous steps may run before one frame; waits and clicks span frames.
  for (int guard = 0; guard < 64 && index_ < steps_.size(); ++guard) {
    const ScriptStep& s = steps_[index_];
    if (step_started_s_ < 0) step_started_s_ = now_s;
    const double elapsed = now_s - step_started_s_;
    switch (s.kind) {
      case K::kWaitLive:
      case K::kWaitNotLive:
      case K::kWaitState:
      case K::kWaitFile: {
        bool met = false;
        if (s.kind == K::kWaitLive) met = model.Live(now_s);
        if (s.kind == K::kWaitNotLive) met = !model.Live(now_s);
        if (s.kind == K::kWaitState)
          met = model.LinkLive(now_s) && ParseDampingState(s.arg) == model.state();
        if (s.kind == K::kWaitFile) {
          struct stat st {};
          met = ::stat(s.arg.c_str(), &st) == 0;
        }
        if (met) {
          Next(now_s);
          continue;
        }
        if (elapsed > s.seconds) {
          return Fail(s, "timed out after " + std::to_string(s.seconds) + " s (" +
                             (model.Live(now_s)
                                  ? std::string("live, state ") + DampingStateName(model.state()) +
                                        " " + model.first_fault()
                                  : model.NotLiveReason(now_s)) +
                             ")");
        }
        a.pointer = pointer_;
        return a;
      }
      case K::kSleep:
        if (elapsed >= s.seconds) {
          Next(now_s);
          continue;
        }
        a.pointer = pointer_;
        return a;
      case K::kClick:
      case K::kPress: {
        const DrawnFrame::Target* t = drawn.Find(s.arg);
        if (t == nullptr) return Fail(s, "no control named '" + s.arg + "' on screen");
        pointer_.x = 0.5f * (t->x0 + t->x1);
        pointer_.y = 0.5f * (t->y0 + t->y1);
        if (phase_ == 0) {  // hover first, as a finger would arrive
          if (!t->enabled) return Fail(s, "control '" + s.arg + "' is disabled");
          pointer_.down = false;
          phase_ = 1;
        } else if (phase_ == 1) {
          pointer_.down = true;
          phase_ = 2;
          if (s.kind == K::kPress) Next(now_s);
        } else {
          pointer_.down = false;
          Next(now_s);
        }
        a.pointer = pointer_;
        return a;
      }
      case K::kRelease:
        pointer_.down = false;
        Next(now_s);
        a.pointer = pointer_;
        return a;
      case K::kSnapshot:
        a.snapshot = s.arg;
        Next(now_s);
        a.pointer = pointer_;
        return a;
      case K::kExpectText:
      case K::kExpectLive:
      case K::kExpectNotLive:
        // Checked against the frame drawn next (AfterFrame).
        check_pending_ = true;
        a.pointer = pointer_;
        return a;
      case K::kQuit:
        a.quit = true;
        index_ = steps_.size();
        return a;
    }
  }
  a.pointer = pointer_;
  if (index_ >= steps_.size()) a.quit = true;
  return a;
}

ScriptRunner::Action ScriptRunner::AfterFrame(const AppModel& model, const DrawnFrame& drawn,
                                              double now_s) {
  using K = ScriptStep::Kind;
  Action a;
  a.pointer = pointer_;
  if (!check_pending_ || index_ >= steps_.size()) return a;
  check_pending_ = false;
  const ScriptStep& s = steps_[index_];
  if (s.kind == K::kExpectText) {
    const auto it = drawn.texts.find(s.arg);
    const std::string got = it == drawn.texts.end() ? "(nothing)" : it->second;
    if (got != s.arg2) return Fail(s, s.arg + " shows '" + got + "', expected '" + s.arg2 + "'");
  } else if (s.kind == K::kExpectLive && !model.Live(now_s)) {
    return Fail(s, "not live: " + model.NotLiveReason(now_s));
  } else if (s.kind == K::kExpectNotLive && model.Live(now_s)) {
    return Fail(s, "still live");
  }
  Next(now_s);
  return a;
}

}  // namespace boomdamp::hmi
