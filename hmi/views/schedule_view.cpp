// Technician: the pose schedule (issue 18 §2) and where the boom is in it. The points are the
// config's, as the welcome lists them; the shares and the (c, d) at this pose are the daemon's
// (telemetry's `schedule`), computed as the loop computes them, so the screen never interpolates
// on its own. Shown whether the schedule is on or off: before a technician switches it on, the
// screen says what it would set here.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

void DrawSchedulePanel(AppModel& m, ViewContext& ctx, Rect r, bool with_close) {
  const Palette& p = *ctx.pal;
  const ImVec2 c = BeginPanel(ctx, "schedule", "POSE SCHEDULE", r.pos, r.size);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const float right = r.pos.x + r.size.x - ctx.Px(12);
  const float bh = std::max(ctx.touch_px * 0.8f, kMinTouch_px);
  float top = c.y;
  if (with_close) {
    const float bw = ctx.Px(170);
    ImGui::SetCursorScreenPos(ImVec2(right - bw, r.pos.y + ctx.Px(6)));
    if (TouchButton(ctx, "schedule_close", "SESSIONS", ImVec2(bw, bh), DefaultButton(ctx), true,
                    ctx.fonts.small)) {
      m.tech_page = TechPage::kSessions;
    }
    top = std::max(top, r.pos.y + ctx.Px(6) + bh + ctx.Px(4));
  }
  const MachineInfo& mi = m.machine();
  const bool pose_ok = mi.pose_state == "ok";
  const DisplayUnit c_unit = DisplayUnitFor("N/m"), d_unit = DisplayUnitFor("N*s/m");

  // What the schedule does now, and the boom's pose drawn beside it.
  const float pose_w = ctx.Px(90), pose_h = ctx.Px(40);
  const char* state = nullptr;
  ImU32 state_col = p.text_dim;
  if (!mi.schedule_enabled) {
    state = "OFF: the fixed c, d are in use";
  } else if (mi.schedule_active) {
    state = "ON: c and d follow the pose";
    state_col = p.damping;
  } else {
    state = "ON, no pose heard: the fixed c, d are in use";
    state_col = p.warning;
  }
  if (!ctx.live) state_col = p.stale;
  float y = top;
  TextAt(dl, ctx.fonts.bold, ImVec2(c.x, y), state_col, state);
  y += ctx.fonts.bold->FontSize + ctx.Px(4);
  char buf[200];
  if (pose_ok && mi.schedule_c_N_per_m && mi.schedule_d_Ns_per_m) {
    std::snprintf(buf, sizeof buf, "at this pose: c %s %s  \xC2\xB7  d %s %s   (in use: %s, %s)",
                  Fmt(*mi.schedule_c_N_per_m * c_unit.per_si, 0).c_str(), c_unit.label.c_str(),
                  Fmt(*mi.schedule_d_Ns_per_m * d_unit.per_si, 0).c_str(), d_unit.label.c_str(),
                  Fmt(m.c_N_per_m() * c_unit.per_si, 0).c_str(),
                  Fmt(m.d_Ns_per_m() * d_unit.per_si, 0).c_str());
  } else {
    std::snprintf(buf, sizeof buf, "pose %s: the boom has no place in the schedule",
                  mi.pose_state == "lost" ? "lost" : "not reported");
  }
  TextAt(dl, ctx.fonts.small, ImVec2(c.x, y), ctx.live ? p.text : p.stale, buf);
  y += ctx.fonts.small->FontSize + ctx.Px(6);
  if (mi.pose_state != "absent") {
    const float px = (with_close ? right - ctx.Px(170) - ctx.Px(16) : right - ctx.Px(4)) - pose_w;
    DrawBoomSilhouette(dl, ctx, mi.inclination_deg, ImVec2(px, r.pos.y + ctx.Px(6)),
                       ImVec2(px + pose_w, r.pos.y + ctx.Px(6) + pose_h),
                       ctx.live && pose_ok ? p.text : p.stale, 2.0f);
  }

  // The points: each one's pose, line, (c, d) and share of the values at this pose.
  const float w = right - c.x;
  const float col_name = ctx.Px(56), col_line = w * 0.43f, col_c = w * 0.53f, col_d = w * 0.63f,
              col_share = w * 0.74f;
  const auto header = [&](float x, const char* s) {
    TextAt(dl, ctx.fonts.small, ImVec2(c.x + x, y), p.text_dim, s);
  };
  header(0, "pose");
  header(col_name, "point");
  header(col_line, "line");
  header(col_c, c_unit.label.c_str());
  header(col_d, d_unit.label.c_str());
  header(col_share, "share here");
  y += ctx.fonts.small->FontSize + ctx.Px(2);
  dl->AddLine(ImVec2(c.x, y), ImVec2(right, y), p.grid, StrokePx(ctx.Px(1)));
  y += ctx.Px(2);

  const std::vector<SchedulePointInfo>& pts = m.schedule();
  const std::vector<double>& wts = mi.schedule_weights;
  const bool have_w = pose_ok && wts.size() == pts.size();
  double w_max = 0;
  if (have_w) w_max = *std::max_element(wts.begin(), wts.end());
  ImGui::SetCursorScreenPos(ImVec2(c.x, y));
  const float list_h = r.pos.y + r.size.y - ctx.Px(8) - y;
  ImGui::BeginChild("points", ImVec2(w, list_h), false);
  ImGui::PushStyleVar(ImGuiStyleVar_ItemSpacing, ImVec2(0, 0));  // rows edge to edge
  ImDrawList* ldl = ImGui::GetWindowDrawList();
  const float row_h = std::max(ctx.Px(23), ctx.fonts.small->FontSize + ctx.Px(4));
  // The nearest point kept in view (the list scrolls when it does not fit).
  std::size_t nearest = pts.size();
  for (std::size_t i = 0; have_w && i < pts.size(); ++i) {
    if (wts[i] == w_max && w_max > 0) {
      nearest = i;
      break;
    }
  }
  if (nearest < pts.size()) {
    const float row_top = static_cast<float>(nearest) * row_h;
    const float scroll = ImGui::GetScrollY();
    if (row_top < scroll || row_top + row_h > scroll + list_h) {
      ImGui::SetScrollY(std::max(0.0f, row_top - (list_h - row_h) * 0.5f));
    }
  }
  if (pts.empty()) TextColoured(ctx.fonts.body, p.text_dim, "the config has no schedule points");
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const SchedulePointInfo& q = pts[i];
    const ImVec2 o = ImGui::GetCursorScreenPos();
    const double share = have_w ? wts[i] : 0.0;
    // The nearest point (the largest share) on a band: where the boom is.
    if (have_w && w_max > 0 && share == w_max) {
      ldl->AddRectFilled(o, ImVec2(o.x + w, o.y + row_h), p.bar_bg);
    }
    const ImU32 tc = ctx.live ? p.text : p.stale;
    DrawBoomSilhouette(ldl, ctx, q.inclination_deg, ImVec2(o.x + ctx.Px(2), o.y + ctx.Px(3)),
                       ImVec2(o.x + ctx.Px(46), o.y + row_h - ctx.Px(3)), p.text_dim, 1.0f);
    const float ty = o.y + (row_h - ctx.fonts.small->FontSize) * 0.5f;
    std::string name = q.name;
    if (name.empty()) {
      char inc[64];
      std::snprintf(inc, sizeof inc, "%.0f/%.0f/%.0f/%.0f deg", q.inclination_deg[0],
                    q.inclination_deg[1], q.inclination_deg[2], q.inclination_deg[3]);
      name = inc;
    }
    // The name cut to its column, so that it never runs into the line's.
    const float name_w = col_line - col_name - ctx.Px(8);
    while (name.size() > 3 && TextSize(ctx.fonts.small, name.c_str()).x > name_w) {
      name.resize(name.size() - 4);
      name += "\xE2\x80\xA6";  // the ellipsis is 3 bytes: one byte shorter per round
    }
    TextAt(ldl, ctx.fonts.small, ImVec2(o.x + col_name, ty), tc, name.c_str());
    TextAt(ldl, ctx.fonts.small, ImVec2(o.x + col_line, ty), tc, q.line.c_str());
    TextAt(ldl, ctx.fonts.small, ImVec2(o.x + col_c, ty), tc,
           Fmt(q.c_N_per_m * c_unit.per_si, 0).c_str());
    TextAt(ldl, ctx.fonts.small, ImVec2(o.x + col_d, ty), tc,
           Fmt(q.d_Ns_per_m * d_unit.per_si, 0).c_str());
    if (have_w) {
      const float bx = o.x + col_share, bw = w - col_share - ctx.Px(80);
      const float by = o.y + row_h * 0.3f, bh2 = row_h * 0.4f;
      ldl->AddRectFilled(ImVec2(bx, by), ImVec2(bx + bw, by + bh2), p.plot_bg);
      ldl->AddRectFilled(
          ImVec2(bx, by),
          ImVec2(bx + bw * static_cast<float>(std::clamp(share, 0.0, 1.0)), by + bh2),
          ctx.live ? p.bar_fill : p.stale);
      if (share > 0 && share < 0.005) {
        std::snprintf(buf, sizeof buf, "<1 %%");
      } else {
        std::snprintf(buf, sizeof buf, "%.0f %%", share * 100);
      }
      TextAt(ldl, ctx.fonts.small, ImVec2(bx + bw + ctx.Px(6), ty), tc, buf);
    }
    ImGui::Dummy(ImVec2(w, row_h));
  }
  ImGui::PopStyleVar();
  ImGui::EndChild();
  EndPanel();
}

}  // namespace boomdamp::hmi
