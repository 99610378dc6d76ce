// The piston: where it is in its stroke, how far the virtual spring is stretched (what a jog
// changes: the piston follows the spring base), and how fast it moves against the velocity the
// controller asks for (v vs v_set over the last 10 s).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>

#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

void DrawPistonPanel(AppModel& m, ViewContext& ctx, Rect r) {
  const Palette& p = *ctx.pal;
  const ImVec2 c = BeginPanel(ctx, "piston", "PISTON", r.pos, r.size);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const ImU32 col = ctx.live ? p.text : p.stale;
  const float right = r.pos.x + r.size.x - ctx.Px(12);
  const float w = right - c.x;

  // Stroke bar: 0 .. stroke, piston as a filled bar. No marker for y0: at rest it sits the load's
  // stretch (F/c, ~0.2 m) beyond the piston, which read as the boom being somewhere else.
  const float bar_h = ctx.Px(22);
  const float bar_y = c.y + ctx.Px(14);
  const double stroke = m.stroke_m();
  dl->AddRectFilled(ImVec2(c.x, bar_y), ImVec2(right, bar_y + bar_h), p.bar_bg);
  const double pos = m.piston_position_m();
  if (std::isfinite(pos)) {
    const float x = c.x + w * static_cast<float>(std::clamp(pos / stroke, 0.0, 1.0));
    dl->AddRectFilled(ImVec2(c.x, bar_y), ImVec2(x, bar_y + bar_h),
                      ctx.live ? p.bar_fill : p.stale);
  }
  float y = bar_y + bar_h + ctx.Px(6);
  char buf[96];
  std::snprintf(buf, sizeof buf, "piston %s m", Fmt(pos, 3).c_str());
  TextAt(dl, ctx.fonts.body, ImVec2(c.x, y), col, buf);
  y += ctx.fonts.body->FontSize + ctx.Px(2);
  const double stretch = m.SpringStretch_m();
  if (std::isfinite(stretch)) {
    // The stretch and the force it carries: jogging changes the stretch, the piston follows.
    std::snprintf(buf, sizeof buf, "spring stretch %s mm \xC2\xB7 %s kN",
                  Fmt(stretch * 1e3, 0).c_str(), Fmt(stretch * m.c_N_per_m(), 0, 1e3).c_str());
  } else {
    std::snprintf(buf, sizeof buf, "spring: set on engage");
  }
  TextAt(dl, ctx.fonts.small, ImVec2(c.x, y), col, buf);
  y += ctx.fonts.small->FontSize + ctx.Px(6);
  std::snprintf(buf, sizeof buf, "v %s", Fmt(m.piston_velocity_m_s() * 1e3, 0).c_str());
  TextAt(dl, ctx.fonts.bold, ImVec2(c.x, y), ctx.live ? p.velocity : p.stale, buf);
  float x = c.x + TextSize(ctx.fonts.bold, buf).x + ctx.Px(14);
  std::snprintf(buf, sizeof buf, "v_set %s", Fmt(m.v_set_m_s() * 1e3, 0).c_str());
  TextAt(dl, ctx.fonts.bold, ImVec2(x, y), ctx.live ? p.v_set : p.stale, buf);
  x += TextSize(ctx.fonts.bold, buf).x + ctx.Px(8);
  TextAt(dl, ctx.fonts.small, ImVec2(x, y + ctx.Px(3)), p.text_dim, "mm/s");
  y += ctx.fonts.bold->FontSize + ctx.Px(8);

  // Issue 18: the pump and the pose, on a machine that reports them (nothing drawn otherwise).
  const MachineInfo& mi = m.machine();
  if (mi.pump_state != "absent" || mi.pose_state != "absent") {
    // Short enough for the narrowest panel (266 px at 1280x800): the pump and the line. Whether
    // the schedule sets c and d is the technician's (telemetry's `schedule`).
    std::string line;
    if (mi.pump_state == "ok") {
      if (mi.pumping) {
        std::snprintf(buf, sizeof buf, "PUMPING %s m\xC2\xB3/h",
                      Fmt(mi.delivery_rate_m3_h, 0).c_str());
        line = buf;
      } else {
        line = "pump idle";
      }
      line += mi.line_filled ? " \xC2\xB7 full" : " \xC2\xB7 empty";
    } else if (mi.pump_state == "lost") {
      line = "pump: no signal";
    }
    TextAt(dl, ctx.fonts.small, ImVec2(c.x, y), ctx.live ? p.text : p.stale, line.c_str());
    y += ctx.fonts.small->FontSize + ctx.Px(6);
    if (mi.pose_state == "lost") {
      // The last pose, greyed below, and why.
      TextAt(dl, ctx.fonts.small, ImVec2(c.x, y), p.warning, "pose: no signal (last shown)");
      y += ctx.fonts.small->FontSize + ctx.Px(4);
    }
    if (mi.pose_state != "absent") {
      // Under the text, before the plot: a band as wide as the panel, at most 70 px high.
      const float bottom = r.pos.y + r.size.y - ctx.Px(10);
      const float h = std::min(ctx.Px(70), bottom - y);
      if (h > ctx.Px(30)) {
        DrawBoomSilhouette(dl, ctx, mi.inclination_deg, ImVec2(c.x + ctx.Px(8), y),
                           ImVec2(right, y + h),
                           ctx.live && mi.pose_state == "ok" ? p.text_dim : p.stale);
        y += h + ctx.Px(6);
      }
    }
  }

  // v and v_set over the last seconds, if there is room for a readable plot.
  const float plot_bottom = r.pos.y + r.size.y - ctx.fonts.small->FontSize - ctx.Px(10);
  if (plot_bottom - y > ctx.Px(60)) {
    const double t1 = ctx.now_s, t0 = t1 - m.config().motion_history_s;
    double lo = 0, hi = 0, lo2 = 0, hi2 = 0;
    const bool a = m.velocity().RangeSince(t0, &lo, &hi);
    const bool b = m.v_set().RangeSince(t0, &lo2, &hi2);
    if (b) lo = a ? std::min(lo, lo2) : lo2, hi = a ? std::max(hi, hi2) : hi2;
    lo *= 1e3, hi *= 1e3;
    const double span = std::max({std::abs(lo), std::abs(hi), 5.0});
    lo = -span, hi = span;  // symmetric: the sign of v is its direction
    NiceRange(&lo, &hi, 2);
    TimePlot plot(ctx, ImVec2(c.x + ctx.Px(40), y), ImVec2(right, plot_bottom), t0, t1, lo, hi);
    plot.Axes(nullptr, t1);
    plot.Series(m.v_set(), 1e3, ctx.live ? p.v_set : p.stale, ctx.Px(2.5f));
    plot.Series(m.velocity(), 1e3, ctx.live ? p.velocity : p.stale, ctx.Px(2));
  }
  EndPanel();
}

}  // namespace boomdamp::hmi
