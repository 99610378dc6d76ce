// The building blocks the panels share: panels with a title, touch buttons drawn large and
// unambiguous, hold-to-move buttons, and time plots. Each control registers its rectangle under a
// stable name in the frame's DrawnFrame.
#pragma once

#include <imgui.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include "app/time_series.hpp"
#include "view_context.hpp"

namespace boomdamp::hmi {

// A stroke's width in whole pixels, at least 1: what every line and outline of the HMI is drawn
// with. ImGui 1.86 anti-aliases a line of integer width with its baked line texture, two
// triangles a segment; any other width takes its geometry path, six triangles, each as long as
// the segment. On llvmpipe a frame costs about a microsecond per triangle plus its partly
// covered 4x4 pixel blocks: a 1.5 px grid line across a plot touched ~1100 blocks, a 2 px one
// ~370 (boomdamp-hmi-bench).
inline float StrokePx(float px) { return std::max(1.0f, std::round(px)); }

// A bordered child region at an absolute screen position with a title line. Draw inside between
// BeginPanel and EndPanel; returns the content's top-left.
ImVec2 BeginPanel(const ViewContext& ctx, const char* id, const char* title, ImVec2 pos,
                  ImVec2 size);
void EndPanel();

struct ButtonColours {
  ImU32 fill;
  ImU32 text;
  ImU32 border;
};
ButtonColours DefaultButton(const ViewContext& ctx);
ButtonColours StateButton(const ViewContext& ctx, ImU32 fill);

// At the cursor. Returns true when tapped (pressed and released on it). Disabled: drawn flat
// and grey, never returns true.
bool TouchButton(const ViewContext& ctx, const char* target, const char* label, ImVec2 size,
                 const ButtonColours& colours, bool enabled = true, ImFont* font = nullptr);
// At the cursor. Returns true while it is held down (pressed on it; it stays held when the glove
// slides off, until released).
bool HoldButton(const ViewContext& ctx, const char* target, const char* label, ImVec2 size,
                const ButtonColours& colours, bool enabled = true, ImFont* font = nullptr);

// Registers the last item (a list row, a table row) as a touch target under `name`, cut to what
// its scrolling region shows; a row scrolled out of sight is no target at all.
void RegisterVisibleItem(const ViewContext& ctx, const std::string& name, bool enabled);

// Text helpers. Each records what it drew into the frame's DrawnFrame (RecordTextsInto).
void RecordTextsInto(DrawnFrame* drawn);  // nullptr: stop recording
void TextColoured(ImFont* font, ImU32 colour, const char* text);
void TextAt(ImDrawList* dl, ImFont* font, ImVec2 pos, ImU32 colour, const char* text);
// Wrapped at wrap_px (<= 0: not wrapped), at pos.
void TextAtWrapped(ImDrawList* dl, ImFont* font, ImVec2 pos, ImU32 colour, const char* text,
                   float wrap_px);
ImVec2 TextSize(ImFont* font, const char* text, float wrap_px = -1);
// Wrapped at wrap_px, at the cursor.
void TextWrapped(ImFont* font, ImU32 colour, const char* text, float wrap_px);

// A time plot: a frame mapping [t0, t1] x [y_lo, y_hi] onto a screen rectangle, with grid and
// labelled axes. y values are in display units (the caller converts N to kN).
class TimePlot {
 public:
  TimePlot(const ViewContext& ctx, ImVec2 p0, ImVec2 p1, double t0_s, double t1_s, double y_lo,
           double y_hi);
  // Grid and tick labels; t labels relative to t_ref_s ("-30 s" ... "0 s" when t_ref = t1).
  void Axes(const char* y_unit, double t_ref_s, bool relative_time = true);
  // The same frame for a plot whose x is not time (a valve's command): plain x tick labels,
  // x_unit (may be "") after them, no "now" and no minutes.
  void XyAxes(const char* y_unit, const char* x_unit);
  // A gap of more than max_gap_s between two samples (a link outage) is drawn as a gap, not as a
  // straight line across it.
  void Series(const TimeSeries& s, double scale, ImU32 colour, float thickness_px,
              double max_gap_s = 1e300);
  void Line(const double* t, const double* y, std::size_t n, std::size_t stride_bytes, ImU32 colour,
            float thickness_px);
  void HLine(double y, ImU32 colour, float thickness_px, bool dashed);
  void HBand(double y_lo, double y_hi, ImU32 colour);
  void VSpan(double t_a_s, double t_b_s, ImU32 colour);
  ImVec2 Map(double t_s, double y) const;
  ImVec2 p0() const { return p0_; }
  ImVec2 p1() const { return p1_; }

 private:
  void YTicks();                   // y grid and labels
  void Frame(const char* y_unit);  // the unit and the border
  const ViewContext& ctx_;
  ImDrawList* dl_;
  ImVec2 p0_, p1_;
  double t0_, t1_, y_lo_, y_hi_;
};

// The boom as its inclinometers report it (issue 18): four arms from the turret, each at its
// angle to the horizontal (A-D, degrees), in the proportions of a 35 m four-arm boom (the HMI
// knows no plant). Fitted into the box, the turret at its left; C's joint marked. line_px: the
// arms' width (C's one more).
void DrawBoomSilhouette(ImDrawList* dl, const ViewContext& ctx,
                        const std::array<double, 4>& inclination_deg, ImVec2 box_min,
                        ImVec2 box_max, ImU32 col, float line_px = 3.0f);

// Rounds the range outwards to "nice" ticks; returns the tick step.
double NiceRange(double* lo, double* hi, int max_ticks);

// The unit a parameter is shown in, for a unit of the daemon's table (SI): kN/m and kN·s/m as
// the operator's screen shows c and d, kN, bar. Unknown units are shown as they are.
struct DisplayUnit {
  double per_si = 1;  // shown value = SI value * per_si
  std::string label;
};
DisplayUnit DisplayUnitFor(const std::string& si_unit);

// Formats v/unit_div with the given decimals, "—" when not finite.
std::string Fmt(double v, int decimals, double unit_div = 1.0);

}  // namespace boomdamp::hmi
