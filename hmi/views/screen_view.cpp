// The frame's layout: one root window, the header, and the selected screen's panels placed in
// fixed rectangles (nothing moves under a finger between frames). Two layouts: wide (1280x800
// class) and compact (800x480 class), chosen from the display size.
#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

namespace {

bool Compact(ImVec2 d) { return d.x < 1100 || d.y < 700; }

void OperatorScreen(AppModel& m, ViewContext& ctx, ImVec2 top, ImVec2 d) {
  const float g = ctx.gap_px;
  const bool compact = Compact(d);
  const float right_w = compact ? ctx.Px(400) : ctx.Px(430);
  const float left_w = d.x - 2 * g - g - right_w;
  const float avail_h = d.y - top.y - g;
  const float rx = g + left_w + g;

  // Left: force on top, then piston / KPIs / (wide only) alarms.
  const float force_h = compact ? avail_h * 0.58f : avail_h * 0.56f;
  DrawForcePanel(m, ctx, {top, ImVec2(left_w, force_h)});
  const float row_y = top.y + force_h + g;
  const float row_h = d.y - g - row_y;
  if (compact) {
    const float w = (left_w - g) * 0.5f;
    DrawKpiPanel(m, ctx, {ImVec2(g, row_y), ImVec2(w, row_h)});
    DrawAlarmsPanel(m, ctx, {ImVec2(g + w + g, row_y), ImVec2(w, row_h)});
  } else {
    const float w = (left_w - 2 * g) / 3.0f;
    DrawPistonPanel(m, ctx, {ImVec2(g, row_y), ImVec2(w, row_h)});
    DrawKpiPanel(m, ctx, {ImVec2(g + w + g, row_y), ImVec2(w, row_h)});
    DrawAlarmsPanel(m, ctx, {ImVec2(g + 2 * (w + g), row_y), ImVec2(w, row_h)});
  }

  // Right: the toggle, c and d, the jog.
  const float toggle_h = compact ? ctx.Px(106) : ctx.Px(124);
  const float jog_h = compact ? ctx.Px(140) : ctx.Px(172);
  const float sd_h = avail_h - toggle_h - jog_h - 2 * g;
  DrawDampingToggle(m, ctx, {ImVec2(rx, top.y), ImVec2(right_w, toggle_h)});
  DrawSpringDamperPanel(m, ctx, {ImVec2(rx, top.y + toggle_h + g), ImVec2(right_w, sd_h)});
  DrawJogPanel(m, ctx, {ImVec2(rx, top.y + toggle_h + g + sd_h + g), ImVec2(right_w, jog_h)});
}

void TechnicianScreen(AppModel& m, ViewContext& ctx, ImVec2 top, ImVec2 d) {
  const float g = ctx.gap_px;
  const float avail_h = d.y - top.y - g;
  if (Compact(d)) {
    // A small display cannot show six panels legibly: tabs for three pages (four with a pose
    // schedule), each at full width.
    const float tab_h = kMinTouch_px;
    struct Tab {
      TechPage page;
      const char* target;
      const char* label;
    };
    const Tab tabs[] = {{TechPage::kLimits, "tech_page_limits", "LIMITS \xC2\xB7 TUNING"},
                        {TechPage::kSettings, "tech_page_settings", "SETTINGS"},
                        {TechPage::kSessions, "tech_page_sessions", "SESSIONS"},
                        {TechPage::kSchedule, "tech_page_schedule", "SCHEDULE"}};
    // The schedule's tab only on a daemon that has one.
    const int n_tabs = m.schedule().empty() ? 3 : 4;
    const float tab_w = (d.x - 2 * g - static_cast<float>(n_tabs - 1) * g) / n_tabs;
    const Palette& p = *ctx.pal;
    for (int i = 0; i < n_tabs; ++i) {
      ImGui::SetCursorScreenPos(ImVec2(g + i * (tab_w + g), top.y));
      const bool sel = m.tech_page == tabs[i].page;
      if (TouchButton(ctx, tabs[i].target, tabs[i].label, ImVec2(tab_w, tab_h),
                      sel ? ButtonColours{p.standby, p.text_on_colour, p.text} : DefaultButton(ctx),
                      true, ctx.fonts.small)) {
        m.tech_page = tabs[i].page;
      }
    }
    const ImVec2 pt(g, top.y + tab_h + g);
    const float ph = avail_h - tab_h - g;
    const float w = d.x - 2 * g;
    switch (m.tech_page) {
      case TechPage::kLimits: {
        const float lw = (w - g) * 0.5f;
        DrawLimitsPanel(m, ctx, {pt, ImVec2(lw, ph)});
        DrawTuningPanel(m, ctx, {ImVec2(pt.x + lw + g, pt.y), ImVec2(w - lw - g, ph)});
        break;
      }
      case TechPage::kSettings:
        DrawSettingsPanel(m, ctx, {pt, ImVec2(w, ph)});
        break;
      case TechPage::kSessions: {
        const float sw = (w - g) * 0.45f;
        DrawSessionsPanel(m, ctx, {pt, ImVec2(sw, ph)});
        DrawSessionPlotPanel(m, ctx, {ImVec2(pt.x + sw + g, pt.y), ImVec2(w - sw - g, ph)});
        break;
      }
      case TechPage::kSchedule:
        DrawSchedulePanel(m, ctx, {pt, ImVec2(w, ph)}, false);
        break;
    }
    return;
  }
  const float left_w = (d.x - 3 * g) * 0.47f;
  const float right_w = d.x - 3 * g - left_w;
  const float limits_h = ctx.Px(250);
  DrawLimitsPanel(m, ctx, {top, ImVec2(left_w, limits_h)});
  DrawSettingsPanel(m, ctx,
                    {ImVec2(g, top.y + limits_h + g), ImVec2(left_w, avail_h - limits_h - g)});
  const float rx = g + left_w + g;
  // The commissioning wizard says what each step will do before it moves the boom: more lines.
  const bool wizard = m.tune().state == TuneState::kNone && m.commissioning().has_value();
  const float tune_h = ctx.Px(wizard ? 300 : 210);
  const float sessions_h = (avail_h - tune_h - 2 * g) * 0.42f;
  DrawTuningPanel(m, ctx, {ImVec2(rx, top.y), ImVec2(right_w, tune_h)});
  if (m.tech_page == TechPage::kSchedule && !m.schedule().empty()) {
    // The schedule in the sessions' place: the list of points wants the height.
    const float sy = top.y + tune_h + g;
    DrawSchedulePanel(m, ctx, {ImVec2(rx, sy), ImVec2(right_w, d.y - g - sy)}, true);
    return;
  }
  DrawSessionsPanel(m, ctx, {ImVec2(rx, top.y + tune_h + g), ImVec2(right_w, sessions_h)});
  const float plot_y = top.y + tune_h + g + sessions_h + g;
  DrawSessionPlotPanel(m, ctx, {ImVec2(rx, plot_y), ImVec2(right_w, d.y - g - plot_y)});
}

}  // namespace

void DrawScreen(AppModel& m, ViewContext& ctx, ImVec2 d) {
  ImGui::SetNextWindowPos(ImVec2(0, 0));
  ImGui::SetNextWindowSize(d);
  ImGui::Begin("##root", nullptr,
               ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoResize |
                   ImGuiWindowFlags_NoSavedSettings | ImGuiWindowFlags_NoBringToFrontOnFocus |
                   ImGuiWindowFlags_NoScrollWithMouse |
                   // The clear colour is the background: one full-screen fill less per frame.
                   ImGuiWindowFlags_NoBackground);
  const float g = ctx.gap_px;
  const float header_h = Compact(d) ? ctx.Px(136) : ctx.Px(132);
  DrawHeader(m, ctx, {ImVec2(g, g), ImVec2(d.x - 2 * g, header_h)});
  const ImVec2 top(g, g + header_h + g);
  if (m.screen == Screen::kTechnician && m.role() == Role::kTechnician) {
    TechnicianScreen(m, ctx, top, d);
  } else {
    OperatorScreen(m, ctx, top, d);
  }
  ImGui::End();
}

}  // namespace boomdamp::hmi
