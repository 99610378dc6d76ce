// Technician: the operator's limits for c and d (the daemon's table rows limits.*), each with a
// stepper that stays inside what the daemon takes now (the row's min/max, and not past the value
// in use: c_max may not fall below c). Under each value its allowed range, or the daemon's refusal.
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
  const Row rows[] = {{ipc::param::kCMin, "c min", "kN/m"},
                      {ipc::param::kCMax, "c max", "kN/m"},
                      {ipc::param::kDMin, "d min", "kN\xC2\xB7s/m"},
                      {ipc::param::kDMax, "d max", "kN\xC2\xB7s/m"}};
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
    const AppModel::Range allowed = e != nullptr ? m.AllowedRange(*e) : AppModel::Range{};
    // Two lines beside the buttons: label and value; the range or the daemon's answer.
    const float text_h = ctx.fonts.bold->FontSize + ctx.Px(2) + ctx.fonts.small->FontSize;
    const float ty = y + (bh - text_h) * 0.5f;
    TextAt(dl, ctx.fonts.bold, ImVec2(c.x, ty), p.text, rows[i].label);
    const std::string vs = Fmt(v, 0, 1e3) + " " + rows[i].unit;
    TextAt(dl, ctx.fonts.bold, ImVec2(c.x + ctx.Px(90), ty), ctx.link_live ? p.text : p.stale,
           vs.c_str());
    const float line2 = ty + ctx.fonts.bold->FontSize + ctx.Px(2);
    const float text_right = right - 2 * bw - ctx.Px(16);
    const std::string purpose = std::string("param:") + rows[i].name;
    if (const Feedback* fb = m.FeedbackFor(purpose, ctx.now_s); fb && !fb->pending && !fb->ok) {
      const std::string t = "refused: " + fb->text;
      TextAtWrapped(dl, ctx.fonts.small, ImVec2(c.x, line2), p.fault, t.c_str(), text_right - c.x);
    } else if (e != nullptr) {
      char range[96];
      std::snprintf(range, sizeof range, "allowed %s \xE2\x80\x93 %s %s",
                    Fmt(allowed.lo, 0, 1e3).c_str(), Fmt(allowed.hi, 0, 1e3).c_str(), rows[i].unit);
      TextAt(dl, ctx.fonts.small, ImVec2(c.x, line2), p.text_dim, range);
    }
    ImGui::SetCursorScreenPos(ImVec2(right - 2 * bw - ctx.Px(8), y));
    std::string t = std::string(rows[i].name) + "_minus";
    if (TouchButton(ctx, t.c_str(), "\xE2\x88\x92", ImVec2(bw, bh), DefaultButton(ctx),
                    enabled && v > allowed.lo, ctx.fonts.value)) {
      m.RequestParam(rows[i].name, std::max(v - step, allowed.lo), ctx.now_s);
    }
    ImGui::SetCursorScreenPos(ImVec2(right - bw, y));
    t = std::string(rows[i].name) + "_plus";
    if (TouchButton(ctx, t.c_str(), "+", ImVec2(bw, bh), DefaultButton(ctx),
                    enabled && v < allowed.hi, ctx.fonts.value)) {
      m.RequestParam(rows[i].name, std::min(v + step, allowed.hi), ctx.now_s);
    }
  }
  EndPanel();
}

}  // namespace boomdamp::hmi
