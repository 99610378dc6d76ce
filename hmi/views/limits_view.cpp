// Technician: the operator's limits for c and d (the daemon's table rows limits.*), each with a
// stepper that stays inside the row's own min/max.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

void DrawLimitsPanel(AppModel& m, ViewContext& ctx, Rect r) {
  const Palette& p = *ctx.pal;
  const ImVec2 c = BeginPanel(ctx, "limits", "OPERATOR LIMITS FOR c AND d", r.pos, r.size);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  struct Row {
    const char* name;
    const char* label;
    const char* unit;
  };
  const Row rows[] = {{"limits.c_min_N_per_m", "c min", "kN/m"},
                      {"limits.c_max_N_per_m", "c max", "kN/m"},
                      {"limits.d_min_Ns_per_m", "d min", "kN\xC2\xB7s/m"},
                      {"limits.d_max_Ns_per_m", "d max", "kN\xC2\xB7s/m"}};
  const float right = r.pos.x + r.size.x - ctx.Px(12);
  const float avail = r.pos.y + r.size.y - ctx.Px(8) - c.y;
  const float row_h = std::max(avail / 4.0f, kMinTouch_px + ctx.Px(4));
  const float bw = std::max(ctx.Px(64), kMinTouch_px);
  const float bh = std::max(row_h - ctx.Px(6), kMinTouch_px);
  const double step = 50e3;
  for (int i = 0; i < 4; ++i) {
    const float y = c.y + i * row_h;
    const ParamEntry* e = m.FindParam(rows[i].name);
    const bool enabled = ctx.link_live && e != nullptr && std::isfinite(e->value);
    const double v = e ? e->value : kNaN;
    const float ty = y + (bh - ctx.fonts.bold->FontSize) * 0.5f;
    TextAt(dl, ctx.fonts.bold, ImVec2(c.x, ty), p.text, rows[i].label);
    const std::string vs = Fmt(v, 0, 1e3) + " " + rows[i].unit;
    TextAt(dl, ctx.fonts.bold, ImVec2(c.x + ctx.Px(90), ty), ctx.link_live ? p.text : p.stale,
           vs.c_str());
    if (e != nullptr) {
      char range[96];
      std::snprintf(range, sizeof range, "allowed %s \xE2\x80\x93 %s", Fmt(e->min, 0, 1e3).c_str(),
                    Fmt(e->max, 0, 1e3).c_str());
      TextAt(dl, ctx.fonts.small, ImVec2(c.x + ctx.Px(290), ty + ctx.Px(3)), p.text_dim, range);
    }
    const std::string purpose = std::string("param:") + rows[i].name;
    if (const Feedback* fb = m.FeedbackFor(purpose, ctx.now_s); fb && !fb->pending && !fb->ok) {
      TextAt(dl, ctx.fonts.small, ImVec2(c.x + ctx.Px(90), ty + ctx.fonts.bold->FontSize), p.fault,
             ("refused: " + fb->text).c_str());
    }
    ImGui::SetCursorScreenPos(ImVec2(right - 2 * bw - ctx.Px(8), y));
    std::string t = std::string(rows[i].name) + "_minus";
    if (TouchButton(ctx, t.c_str(), "\xE2\x88\x92", ImVec2(bw, bh), DefaultButton(ctx),
                    enabled && v - step >= e->min, ctx.fonts.value)) {
      m.RequestParam(rows[i].name, v - step, ctx.now_s);
    }
    ImGui::SetCursorScreenPos(ImVec2(right - bw, y));
    t = std::string(rows[i].name) + "_plus";
    if (TouchButton(ctx, t.c_str(), "+", ImVec2(bw, bh), DefaultButton(ctx),
                    enabled && v + step <= e->max, ctx.fonts.value)) {
      m.RequestParam(rows[i].name, v + step, ctx.now_s);
    }
  }
  EndPanel();
}

}  // namespace boomdamp::hmi
