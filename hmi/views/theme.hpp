// Look and feel: day and night palettes, the fonts, and the sizes that make the screen usable on a
// vibrating machine with gloves (targets of at least 48 px, big type, thick lines).
#pragma once

#include <imgui.h>

#include <string>

namespace boomdamp::hmi {

enum class Theme { kDay, kNight };
const char* ThemeName(Theme t);

struct Palette {
  ImU32 background, panel, panel_border, text, text_dim, text_on_colour;
  ImU32 standby, damping, fault, warning, stale;  // state colours (banner, toggle)
  ImU32 button, button_active, button_text, button_disabled, button_disabled_text;
  ImU32 plot_bg, grid, force, static_line, band, v_set, velocity, episode_on, episode_off;
  ImU32 bar_bg, bar_fill;
  float clear_rgba[4];
};
const Palette& PaletteFor(Theme t);

struct Fonts {
  ImFont* small = nullptr;  // axis labels, units
  ImFont* body = nullptr;
  ImFont* bold = nullptr;   // panel titles, button labels
  ImFont* value = nullptr;  // big numbers
  ImFont* huge = nullptr;   // the damping state
};

// Smallest edge of anything the operator touches, whatever the screen size.
inline constexpr float kMinTouch_px = 48.0f;

// Size class of a screen: 1 at 1280x800, smaller for smaller screens, never below 0.75 (a body
// text of 18 px is the least that reads on a shaking cab display).
float ScaleFor(int width_px, int height_px);

// Loads DejaVu Sans and Sans Bold from font_dir (Debian's fonts-dejavu-core) at `scale` into the
// current context's atlas, replacing what was there. False with *error if a file is missing.
bool LoadFonts(const std::string& font_dir, float scale, Fonts* fonts, std::string* error);

// ImGui's own style (scrollbars, frames) in the palette's colours and at the scale.
void ApplyStyle(Theme t, float scale);

}  // namespace boomdamp::hmi
