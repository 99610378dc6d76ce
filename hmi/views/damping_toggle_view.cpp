// The damping on/off toggle: one big button that says what the damping is and what a tap does.
// Locked when nothing live says what the boom is doing, and in FAULT until acknowledged.
#include <algorithm>
#include <string>

#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

void DrawDampingToggle(AppModel& m, ViewContext& ctx, Rect r) {
  const Palette& p = *ctx.pal;
  BeginPanel(ctx, "toggle", nullptr, r.pos, r.size);
  const float pad = ctx.Px(10);
  // HOLD is damping asked for and paused: the button says ON (amber) and a tap switches it off.
  const bool paused = m.state() == DampingState::kHold;
  const bool degraded = m.state() == DampingState::kDegraded;  // on, amber: one sensor lost
  const bool on = DampingActs(m.state()) || paused;
  const bool fault = m.state() == DampingState::kFault;
  const bool pending = m.Pending("damping");
  // Switching off needs only a live link; switching on also needs live sensor data and no fault
  // (the daemon would refuse anyway, but a button that cannot work must not look as if it could).
  const bool enabled = ctx.link_live && !pending && m.state() != DampingState::kUnknown &&
                       (on || (ctx.live && !fault));

  const Feedback* fb = m.FeedbackFor("damping", ctx.now_s);
  std::string hint;
  ImU32 hint_col = p.text_dim;
  if (!ctx.link_live) {
    hint = "locked: no link to the daemon";
  } else if (fault) {
    hint = "locked: acknowledge the fault first";
  } else if (!ctx.live && !on) {
    hint = "locked: sensor data not live";
  } else if (pending) {
    hint = on ? "switching off\xE2\x80\xA6" : "switching on\xE2\x80\xA6";
  } else if (fb != nullptr && !fb->ok) {
    hint = fb->text.find("refused") != std::string::npos ? fb->text : "refused: " + fb->text;
    hint_col = p.fault;
  } else if (paused) {
    hint = "paused; tap to switch off";
    hint_col = p.text;
  } else if (degraded) {
    hint = "degraded; tap to switch off";
    hint_col = p.text;
  } else {
    hint = on ? "tap to switch damping off" : "tap to switch damping on";
  }
  // The hint in one line, in the body font or else the small one. A refusal too long for it is
  // written whole on the banner (header_view), and the hint points there.
  const float width = r.size.x - 2 * pad;
  ImFont* hint_font = ctx.fonts.body;
  if (TextSize(hint_font, hint.c_str()).x > width) hint_font = ctx.fonts.small;
  if (TextSize(hint_font, hint.c_str()).x > width && fb != nullptr && !fb->ok) {
    hint = "refused: the reason is on the banner";
    hint_font =
        TextSize(ctx.fonts.body, hint.c_str()).x <= width ? ctx.fonts.body : ctx.fonts.small;
  }
  const float hint_h = ctx.fonts.body->FontSize + ctx.Px(6);
  const ImVec2 size(r.size.x - 2 * pad, r.size.y - 2 * pad - hint_h);
  ImGui::SetCursorScreenPos(ImVec2(r.pos.x + pad, r.pos.y + pad));
  // Without a live link the daemon's state is unknown: the button must not claim one.
  const char* label =
      !ctx.link_live ? "DAMPING  \xE2\x80\x94" : (on ? "DAMPING  ON" : "DAMPING  OFF");
  const ButtonColours colours = !(on && ctx.link_live) ? DefaultButton(ctx)
                                : paused || degraded
                                    ? ButtonColours{p.warning, p.text, p.panel_border}
                                    : StateButton(ctx, p.damping);
  if (TouchButton(ctx, "damping_toggle", label, size, colours, enabled, ctx.fonts.value)) {
    m.RequestDamping(!on, ctx.now_s);
  }
  if (ctx.drawn) ctx.drawn->texts["damping_toggle"] = label;
  ImGui::GetWindowDrawList()->PushClipRect(r.pos, ImVec2(r.pos.x + r.size.x, r.pos.y + r.size.y));
  TextAt(ImGui::GetWindowDrawList(), hint_font,
         ImVec2(r.pos.x + pad, r.pos.y + r.size.y - pad - hint_h + ctx.Px(4)), hint_col,
         hint.c_str());
  if (ctx.drawn) ctx.drawn->texts["damping_hint"] = hint;
  ImGui::GetWindowDrawList()->PopClipRect();
  EndPanel();
}

}  // namespace boomdamp::hmi
