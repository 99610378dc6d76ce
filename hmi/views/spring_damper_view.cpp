// c and d of the virtual spring-damper: the value in use, a stepper that cannot leave the daemon's
// limits and a bar showing where in them it is, the limits themselves, and the daemon's answer
// when it refuses. Changes are small steps, never a jump (issue 20: one tap on a slider's track
// took c from 930 to 6000 kN/m): - and + step once per press and repeat while held, a tap on the
// bar steps once towards the tap.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>

#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

namespace {

// UI-only state of one row's stepper.
struct Stepper {
  double held_since_s = -1;  // when the held - or + went down (-1: neither held)
  double last_step_s = 0;
  double asked_SI = NAN;  // the value last asked for: held steps follow it, not the slewing one
  double asked_s = -1e9;
};
constexpr double kRepeatDelay_s = 0.6;      // held this long, a step repeats ...
constexpr double kRepeatInterval_s = 0.25;  // ... this often
constexpr double kAskedValid_s = 2.0;       // a step follows the last ask for this long

// One step per press of a held button, then one every kRepeatInterval_s after kRepeatDelay_s.
bool StepDue(Stepper& s, bool held, double now_s) {
  if (!held) return false;
  if (s.held_since_s < 0) {
    s.held_since_s = s.last_step_s = now_s;
    return true;
  }
  if (now_s - s.held_since_s >= kRepeatDelay_s && now_s - s.last_step_s >= kRepeatInterval_s) {
    s.last_step_s = now_s;
    return true;
  }
  return false;
}

// One parameter row. Values in k-units (kN/m, kN*s/m) on screen; the model speaks SI.
void ParamRow(AppModel& m, ViewContext& ctx, const char* id, const char* name, const char* unit,
              const char* effect, double value_SI, double lo_SI, double hi_SI, double step_SI,
              const char* purpose, void (AppModel::*request)(double, double), ImVec2 pos,
              float width, float height) {
  const Palette& p = *ctx.pal;
  static std::map<std::string, Stepper> steppers;  // UI-only state
  Stepper& st = steppers[id];
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const bool limits_known = std::isfinite(lo_SI) && std::isfinite(hi_SI);
  // c and d are the daemon's state, not sensor data: they need a live link, not fresh sensors.
  const bool enabled = ctx.link_live && limits_known && std::isfinite(value_SI);
  const ImU32 col = ctx.link_live ? p.text : p.stale;

  const float bh = std::max(ctx.touch_px, kMinTouch_px);
  const float bw = std::max(ctx.Px(76), kMinTouch_px);
  const std::string v = Fmt(value_SI, 0, 1e3);
  const float unit_w = TextSize(ctx.fonts.body, unit).x;
  const ImVec2 vs = TextSize(ctx.fonts.value, v.c_str());
  const double lo = limits_known ? lo_SI : 0, hi = limits_known ? hi_SI : 1;
  char target[48];
  // A step from the value last asked for while that is recent (the value in use slews towards it
  // over parameter_slew_s), else from the value in use.
  const auto step = [&](double sign) {
    const double base = ctx.now_s - st.asked_s < kAskedValid_s && std::isfinite(st.asked_SI)
                            ? st.asked_SI
                            : value_SI;
    const double next = std::clamp(base + sign * step_SI, lo, hi);
    st.asked_SI = next;
    st.asked_s = ctx.now_s;
    (m.*request)(next, ctx.now_s);
  };
  bool any_held = false;
  const auto stepper = [&](const char* suffix, const char* label, double sign, ImVec2 at) {
    ImGui::SetCursorScreenPos(at);
    std::snprintf(target, sizeof target, "%s_%s", id, suffix);
    const double base = ctx.now_s - st.asked_s < kAskedValid_s && std::isfinite(st.asked_SI)
                            ? st.asked_SI
                            : value_SI;
    const bool can = enabled && (sign < 0 ? base > lo : base < hi);
    const bool held =
        HoldButton(ctx, target, label, ImVec2(bw, bh), DefaultButton(ctx), can, ctx.fonts.value);
    any_held = any_held || held;
    if (StepDue(st, held, ctx.now_s)) step(sign);
  };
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
    stepper("minus", "\xE2\x88\x92", -1, ImVec2(pos.x + width - 2 * bw - ctx.Px(8), y));
    stepper("plus", "+", +1, ImVec2(pos.x + width - bw, y));
    y += bh + ctx.Px(2);
  } else {
    // Line 1: name, value in use, unit.
    TextAt(dl, ctx.fonts.bold, ImVec2(pos.x, pos.y + ctx.Px(10)), p.text, name);
    TextAt(dl, ctx.fonts.value, ImVec2(pos.x + width - unit_w - ctx.Px(8) - vs.x, pos.y), col,
           v.c_str());
    TextAt(dl, ctx.fonts.body, ImVec2(pos.x + width - unit_w, pos.y + ctx.Px(12)), p.text_dim,
           unit);
    y = pos.y + ctx.fonts.value->FontSize + ctx.Px(6);

    // Line 2: [-] bar [+]
    stepper("minus", "\xE2\x88\x92", -1, ImVec2(pos.x, y));
    const float bar_x = pos.x + bw + ctx.Px(10);
    const float slider_w = width - 2 * bw - 2 * ctx.Px(10);
    ImGui::SetCursorScreenPos(ImVec2(bar_x, y));
    ImGui::PushID(id);
    if (!enabled) ImGui::BeginDisabled();
    const bool tapped = ImGui::InvisibleButton("##bar", ImVec2(slider_w, bh));
    if (!enabled) ImGui::EndDisabled();
    ImGui::PopID();
    std::snprintf(target, sizeof target, "%s_slider", id);
    if (ctx.drawn) {
      const ImVec2 a = ImGui::GetItemRectMin(), b = ImGui::GetItemRectMax();
      ctx.drawn->targets.push_back({target, a.x, a.y, b.x, b.y, enabled});
    }
    // Where the value stands in the limits: a grab on a track, as a slider draws it.
    const float grab_w = std::max(ctx.Px(44), 36.0f), pad = ctx.Px(4);
    const double shown = std::isfinite(value_SI) ? value_SI : lo;
    const float frac =
        hi > lo ? static_cast<float>(std::clamp((shown - lo) / (hi - lo), 0.0, 1.0)) : 0.0f;
    const float gx = bar_x + pad + frac * (slider_w - 2 * pad - grab_w);
    dl->AddRectFilled(ImVec2(bar_x, y), ImVec2(bar_x + slider_w, y + bh),
                      ImGui::GetColorU32(ImGuiCol_FrameBg));
    dl->AddRectFilled(ImVec2(gx, y + pad), ImVec2(gx + grab_w, y + bh - pad),
                      enabled ? ImGui::GetColorU32(ImGuiCol_SliderGrab)
                              : ImGui::GetColorU32(ImGuiCol_SliderGrab, 0.4f));
    // A tap on the bar: one step towards it.
    if (tapped && enabled) {
      const float tap_x = ImGui::GetIO().MouseClickedPos[0].x;
      const float centre = gx + grab_w * 0.5f;
      if (tap_x > centre + grab_w * 0.5f && shown < hi) step(+1);
      if (tap_x < centre - grab_w * 0.5f && shown > lo) step(-1);
    }
    stepper("plus", "+", +1, ImVec2(pos.x + width - bw, y));
    y += bh + ctx.Px(4);
  }

  if (!any_held) st.held_since_s = -1;  // released: the next press steps at once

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
    // Where two lines do not fit, the red colour says "refused" and the daemon's words stay.
    std::string t = "refused: " + fb->text;
    if (TextSize(ctx.fonts.small, t.c_str(), width).y > pos.y + height - y) t = fb->text;
    dl->PushClipRect(ImVec2(pos.x, y), ImVec2(pos.x + width, pos.y + height), true);
    TextAtWrapped(dl, ctx.fonts.small, ImVec2(pos.x, y), p.fault, t.c_str(), width);
    dl->PopClipRect();
    if (ctx.drawn) ctx.drawn->texts[std::string("feedback_") + purpose] = t;
    return;
  }
  // What more or less of it does, in plain words, where the line has room.
  const std::string with_effect = std::string(buf) + "  \xC2\xB7  " + effect;
  if (TextSize(ctx.fonts.small, with_effect.c_str()).x <= width) {
    std::snprintf(buf, sizeof buf, "%s", with_effect.c_str());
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
  // Seed eq. 10: c pulls the piston back to the spring base, d sets how fast it may give way.
  ParamRow(m, ctx, "c", "c  stiffness", "kN/m", "stiffer holds position, softer yields",
           m.c_N_per_m(), l.c_min_N_per_m, l.c_max_N_per_m, m.config().c_step_N_per_m, "c",
           &AppModel::RequestC, c, width, row_h);
  ParamRow(m, ctx, "d", "d  damping", "kN\xC2\xB7s/m", "more: firmer, less: gives way (chatters)",
           m.d_Ns_per_m(), l.d_min_Ns_per_m, l.d_max_Ns_per_m, m.config().d_step_Ns_per_m, "d",
           &AppModel::RequestD, ImVec2(c.x, c.y + row_h), width, row_h);
  EndPanel();
}

}  // namespace boomdamp::hmi
