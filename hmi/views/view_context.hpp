// What every Draw function gets besides the model: theme, fonts, scale, the frame's time, and a
// record of what it drew (touch targets and key texts) that scripts and tests read back.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "theme.hpp"

namespace boomdamp::hmi {

// Written by the widgets during a frame: where each named control is and which texts the key
// elements show. A script clicks a control by its name; a test checks that every target is big
// enough and that the banner said what the model holds.
struct DrawnFrame {
  struct Target {
    std::string name;
    float x0, y0, x1, y1;  // screen pixels
    bool enabled;
  };
  std::vector<Target> targets;
  std::map<std::string, std::string> texts;  // e.g. "state_banner" -> "DAMPING"
  // Every text the widgets drew, with the box it had to fit: the clip rectangle it was drawn
  // under, or a button's face for its label. The golden test fails a scene whose text is cut,
  // broken mid-word or drawn over another control (DrawnText rules in tests/hmi/golden_check).
  struct Text {
    std::string text;
    float x0, y0, x1, y1;      // where the glyphs went
    float bx0, by0, bx1, by1;  // the box
    bool split_word = false;   // wrapped inside a word ("OPERAT" / "OR")
    bool scrolls = false;      // in a region that scrolls up and down: a row may be half shown
    std::string label_of;      // a button's target name for its label, else ""
  };
  std::vector<Text> drawn_texts;

  void Clear() {
    targets.clear();
    texts.clear();
    drawn_texts.clear();
  }
  const Target* Find(const std::string& name) const {
    for (const Target& t : targets) {
      if (t.name == name) return &t;
    }
    return nullptr;
  }
};

struct ViewContext {
  Theme theme = Theme::kDay;
  const Palette* pal = nullptr;
  Fonts fonts;
  float scale = 1;      // 1 at 1280x800
  float touch_px = 64;  // height of a standard touch control, >= kMinTouch_px
  float gap_px = 8;     // between panels
  double now_s = 0;     // the HMI clock for this frame
  // Computed once per frame. link_live: the daemon's telemetry is fresh, so its state, faults and
  // answers are current. live: that, and its sensor data is fresh too, so values and plots are.
  bool link_live = false;
  bool live = false;
  DrawnFrame* drawn = nullptr;
  // Set by a view, acted on by the frame loop (they are the HMI's, not the daemon's).
  bool request_theme_toggle = false;

  float Px(float design_px) const { return design_px * scale; }
};

}  // namespace boomdamp::hmi
