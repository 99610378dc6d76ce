// c and d of the virtual spring-damper: the value in use, a stepper and a slider that cannot
// leave the daemon's limits, the limits themselves, and the daemon's answer when it refuses.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>

#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

namespace {

struct Drag {
  bool active = false;
  double value_k = 0;  // kN/m or kN*s/m while the slider is held
};

// One parameter row. Values in k-units (kN/m, kN*s/m) on screen; the model speaks SI.
void ParamRow(AppModel& m, ViewContext& ctx, const char* id, const char* name, const char* unit,
              double value_SI, double lo_SI, double hi_SI, double step_SI, const char* purpose,
              void (AppModel::*request)(double, double), ImVec2 pos, float width, float height) {
  const Palette& p = *ctx.pal;
  static std::map<std::string, Drag> drags;  // UI-only state: a slider being dragged
  Drag& drag = drags[id];
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const bool limits_known = std::isfinite(lo_SI) && std::isfinite(hi_SI);
  // c and d are the daemon's state, not sensor data: they need a live link, not fresh sensors.
  const bool enabled = ctx.link_live && limits_known && std::isfinite(value_SI);
  const ImU32 col = ctx.link_live ? p.text : p.stale;

  const float bh = std::max(ctx.touch_px, kMinTouch_px);
  const float bw = std::max(ctx.Px(76), kMinTouch_px);
  const std::string v = Fmt(drag.active ? drag.value_k * 1e3 : value_SI, 0, 1e3);
  const float unit_w = TextSize(ctx.fonts.body, unit).x;
  const ImVec2 vs = TextSize(ctx.fonts.value, v.c_str());
  const double lo = limits_known ? lo_SI : 0, hi = limits_known ? hi_SI : 1;
  char target[48];
  // Small screens: no room for a slider row; the stepper alone, beside the value.
  const bool roomy =
      height >= ctx.fonts.value->FontSize + bh + ctx.fonts.small->FontSize + ctx.Px(14);
  float y = pos.y;
  if (!roomy) {
    const float ty = y + (bh - ctx.fonts.value->FontSize) * 0.5f;
    // Only the symbol ("c", "d") fits beside the value here.
    TextAt(dl, ctx.fonts.value, ImVec2(pos.x, ty), p.text, id);
    const float vx = pos.x + TextSize(ctx.fonts.value, id).x + ctx.Px(14);
    TextAt(dl, ctx.fonts.value, ImVec2(vx, ty), col, v.c_str());
    TextAt(dl, ctx.fonts.small,
           ImVec2(vx + vs.x + ctx.Px(6), y + (bh - ctx.fonts.small->FontSize) * 0.5f + ctx.Px(4)),
           p.text_dim, unit);
    ImGui::SetCursorScreenPos(ImVec2(pos.x + width - 2 * bw - ctx.Px(8), y));
    std::snprintf(target, sizeof target, "%s_minus", id);
    if (TouchButton(ctx, target, "\xE2\x88\x92", ImVec2(bw, bh), DefaultButton(ctx),
                    enabled && value_SI > lo, ctx.fonts.value)) {
      (m.*request)(std::max(lo, value_SI - step_SI), ctx.now_s);
    }
    ImGui::SetCursorScreenPos(ImVec2(pos.x + width - bw, y));
    std::snprintf(target, sizeof target, "%s_plus", id);
    if (TouchButton(ctx, target, "+", ImVec2(bw, bh), DefaultButton(ctx), enabled && value_SI < hi,
                    ctx.fonts.value)) {
      (m.*request)(std::min(hi, value_SI + step_SI), ctx.now_s);
    }
    y += bh + ctx.Px(2);
  } else {
    // Line 1: name, value in use, unit.
    TextAt(dl, ctx.fonts.bold, ImVec2(pos.x, pos.y + ctx.Px(10)), p.text, name);
    TextAt(dl, ctx.fonts.value, ImVec2(pos.x + width - unit_w - ctx.Px(8) - vs.x, pos.y), col,
           v.c_str());
    TextAt(dl, ctx.fonts.body, ImVec2(pos.x + width - unit_w, pos.y + ctx.Px(12)), p.text_dim,
           unit);
    y = pos.y + ctx.fonts.value->FontSize + ctx.Px(6);

    // Line 2: [-] slider [+]
    ImGui::SetCursorScreenPos(ImVec2(pos.x, y));
    std::snprintf(target, sizeof target, "%s_minus", id);
    if (TouchButton(ctx, target, "\xE2\x88\x92", ImVec2(bw, bh), DefaultButton(ctx),
                    enabled && value_SI > lo, ctx.fonts.value)) {
      (m.*request)(std::max(lo, value_SI - step_SI), ctx.now_s);
    }
    ImGui::SetCursorScreenPos(ImVec2(pos.x + bw + ctx.Px(10), y));
    const float slider_w = width - 2 * bw - 2 * ctx.Px(10);
    double k = drag.active ? drag.value_k : (std::isfinite(value_SI) ? value_SI * 1e-3 : lo * 1e-3);
    const double klo = lo * 1e-3, khi = hi * 1e-3;
    ImGui::PushStyleVar(ImGuiStyleVar_FramePadding,
                        ImVec2(ctx.Px(8), (bh - ImGui::GetFontSize()) * 0.5f));
    ImGui::PushStyleVar(ImGuiStyleVar_GrabMinSize, std::max(ctx.Px(44), 36.0f));
    ImGui::PushItemWidth(slider_w);
    if (!enabled) ImGui::BeginDisabled();
    ImGui::PushID(id);
    ImGui::SliderScalar("##slider", ImGuiDataType_Double, &k, &klo, &khi, "",
                        ImGuiSliderFlags_AlwaysClamp | ImGuiSliderFlags_NoInput);
    std::snprintf(target, sizeof target, "%s_slider", id);
    if (ctx.drawn) {
      const ImVec2 a = ImGui::GetItemRectMin(), b = ImGui::GetItemRectMax();
      ctx.drawn->targets.push_back({target, a.x, a.y, b.x, b.y, enabled});
    }
    if (ImGui::IsItemActive()) {
      drag.active = true;
      drag.value_k = k;
    }
    // Sent once, on release: dragging must not flood the daemon with half-way values.
    if (ImGui::IsItemDeactivated() && drag.active) {
      drag.active = false;
      (m.*request)(std::clamp(k, klo, khi) * 1e3, ctx.now_s);
    }
    ImGui::PopID();
    if (!enabled) ImGui::EndDisabled();
    ImGui::PopItemWidth();
    ImGui::PopStyleVar(2);
    ImGui::SetCursorScreenPos(ImVec2(pos.x + width - bw, y));
    std::snprintf(target, sizeof target, "%s_plus", id);
    if (TouchButton(ctx, target, "+", ImVec2(bw, bh), DefaultButton(ctx), enabled && value_SI < hi,
                    ctx.fonts.value)) {
      (m.*request)(std::min(hi, value_SI + step_SI), ctx.now_s);
    }
    y += bh + ctx.Px(4);
  }

  // Last line: limits, and what the daemon said.
  char buf[160];
  if (limits_known) {
    std::snprintf(buf, sizeof buf, "limits %s \xE2\x80\x93 %s", Fmt(lo_SI, 0, 1e3).c_str(),
                  Fmt(hi_SI, 0, 1e3).c_str());
  } else {
    std::snprintf(buf, sizeof buf, "limits unknown");
  }
  const Feedback* fb = m.FeedbackFor(purpose, ctx.now_s);
  if (fb != nullptr && !fb->pending && !fb->ok) {
    // A refusal takes the limits' place, wrapped over the width: its words matter more than a
    // range the stepper already keeps to, and cut in half it would say nothing.
    const std::string t = "refused: " + fb->text;
    dl->PushClipRect(ImVec2(pos.x, y), ImVec2(pos.x + width, pos.y + height), true);
    dl->AddText(ctx.fonts.small, ctx.fonts.small->FontSize, ImVec2(pos.x, y), p.fault, t.c_str(),
                nullptr, width);
    dl->PopClipRect();
    if (ctx.drawn) ctx.drawn->texts[std::string("feedback_") + purpose] = t;
    return;
  }
  TextAt(dl, ctx.fonts.small, ImVec2(pos.x, y), p.text_dim, buf);
  if (fb != nullptr) {
    const std::string t = fb->pending ? "sending\xE2\x80\xA6" : "accepted";
    const float x = pos.x + TextSize(ctx.fonts.small, buf).x + ctx.Px(16);
    dl->PushClipRect(ImVec2(x, y), ImVec2(pos.x + width, pos.y + height), true);
    TextAt(dl, ctx.fonts.small, ImVec2(x, y), fb->pending ? p.text_dim : p.damping, t.c_str());
    dl->PopClipRect();
    if (ctx.drawn) ctx.drawn->texts[std::string("feedback_") + purpose] = t;
  }
}

}  // namespace

void DrawSpringDamperPanel(AppModel& m, ViewContext& ctx, Rect r) {
  const ImVec2 c = BeginPanel(ctx, "spring_damper", "VIRTUAL SPRING-DAMPER", r.pos, r.size);
  const Limits l = m.limits();
  const float width = r.size.x - 2 * ctx.Px(12);
  const float row_h = (r.pos.y + r.size.y - c.y) * 0.5f;
  ParamRow(m, ctx, "c", "c  stiffness", "kN/m", m.c_N_per_m(), l.c_min_N_per_m, l.c_max_N_per_m,
           m.config().c_step_N_per_m, "c", &AppModel::RequestC, c, width, row_h);
  ParamRow(m, ctx, "d", "d  damping", "kN\xC2\xB7s/m", m.d_Ns_per_m(), l.d_min_Ns_per_m,
           l.d_max_Ns_per_m, m.config().d_step_Ns_per_m, "d", &AppModel::RequestD,
           ImVec2(c.x, c.y + row_h), width, row_h);
  EndPanel();
}

}  // namespace boomdamp::hmi
