// Scripts for a headless HMI run: a list of steps executed one after the other, frame by frame,
// so that a test can wait for the daemon, tap a control by its name, take snapshots and check
// what was drawn. One step per line, '#' starts a comment:
//
//   wait_live T          until the data is live (fail after T s)
//   wait_not_live T      until it is not
//   wait_state STATE T   until the daemon reports STATE (standby|damping|fault)
//   wait_file PATH T     until PATH exists (a test's signal)
//   sleep S
//   click TARGET         press and release on a drawn control (see DrawnFrame)
//   press TARGET         press and hold ...
//   release              ... and let go
//   snapshot FILE.png
//   expect_text KEY VALUE   the frame drew VALUE for KEY (e.g. state_banner DAMPING)
//   expect_live | expect_not_live
//   quit
#pragma once

#include <string>
#include <vector>

namespace boomdamp::hmi {

struct ScriptStep {
  enum class Kind {
    kWaitLive,
    kWaitNotLive,
    kWaitState,
    kWaitFile,
    kSleep,
    kClick,
    kPress,
    kRelease,
    kSnapshot,
    kExpectText,
    kExpectLive,
    kExpectNotLive,
    kQuit,
  };
  Kind kind;
  std::string arg;     // target, state, path, text key
  std::string arg2;    // expected text
  double seconds = 0;  // timeout or sleep
  int line = 0;
};

// False with *error ("script.txt:3: ...") on the first bad line.
bool ParseScript(const std::string& text, const std::string& name, std::vector<ScriptStep>* out,
                 std::string* error);
bool LoadScript(const std::string& path, std::vector<ScriptStep>* out, std::string* error);

}  // namespace boomdamp::hmi
