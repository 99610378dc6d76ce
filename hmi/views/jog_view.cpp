// Spring-base jog: hold to move, release (or a lost link) stops. The model sends the jog
// command on the press, heartbeats while held, and the stop on release.
#include <cmath>
#include <cstdio>
#include <string>

#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

void DrawJogPanel(AppModel& m, ViewContext& ctx, Rect r) {
  const Palette& p = *ctx.pal;
  const ImVec2 c = BeginPanel(ctx, "jog", "SPRING BASE  \xC2\xB7  hold to move", r.pos, r.size);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const float width = r.size.x - 2 * ctx.Px(12);
  // The spring base moves the boom only through the spring: only while damping (the daemon refuses
  // a jog otherwise). A button already held stays pressable, so that the model sees its release;
  // still pressable while blocked for the same reason.
  const bool damping = DampingActs(m.state());
  const bool enabled = ctx.live && (damping || m.jog_direction() != 0);

  char buf[128];
  // The piston and the spring's stretch (y0 - y): a jog changes the stretch, the piston follows.
  const double stretch = m.SpringStretch_m();
  if (std::isfinite(stretch)) {
    std::snprintf(buf, sizeof buf, "piston %s m   spring %s mm",
                  Fmt(m.piston_position_m(), 3).c_str(), Fmt(stretch * 1e3, 0).c_str());
  } else {
    std::snprintf(buf, sizeof buf, "piston %s m", Fmt(m.piston_position_m(), 3).c_str());
  }
  const float status_h = ctx.fonts.small->FontSize + ctx.Px(8);
  // The positions get their own line only if the buttons stay a comfortable size.
  const bool info_line = r.pos.y + r.size.y - c.y - status_h - ctx.fonts.body->FontSize >=
                         std::max(ctx.touch_px, kMinTouch_px) + ctx.Px(14);
  float y = c.y;
  if (info_line) {
    TextAt(dl, ctx.fonts.body, c, ctx.live ? p.text : p.stale, buf);
    y += ctx.fonts.body->FontSize + ctx.Px(8);
  }
  const float bh = std::max(r.pos.y + r.size.y - y - status_h - ctx.Px(6), kMinTouch_px);
  const float bw = (width - ctx.Px(12)) * 0.5f;
  const ButtonColours moving{p.warning, p.text, p.text};
  const int dir = m.jog_direction();
  ImGui::SetCursorScreenPos(ImVec2(c.x, y));
  const bool retract = HoldButton(ctx, "jog_retract", "\xE2\x97\x80  RETRACT", ImVec2(bw, bh),
                                  dir < 0 ? moving : DefaultButton(ctx), enabled);
  ImGui::SetCursorScreenPos(ImVec2(c.x + bw + ctx.Px(12), y));
  const bool extend = HoldButton(ctx, "jog_extend", "EXTEND  \xE2\x96\xB6", ImVec2(bw, bh),
                                 dir > 0 ? moving : DefaultButton(ctx), enabled);
  // Both held means no clear intent: stop.
  m.SetJogInput(retract == extend ? 0 : (extend ? 1 : -1), ctx.now_s);

  std::string status;
  ImU32 col = p.text_dim;
  if (m.jog_blocked()) {
    status = "stopped: release the button";
    col = p.fault;
  } else if (!ctx.live) {
    status = "locked: no live data";
  } else if (const Feedback* fb = m.FeedbackFor("jog", ctx.now_s); fb && !fb->pending && !fb->ok) {
    status = "refused: " + fb->text;
    col = p.fault;
  } else if (!damping) {
    status = m.state() == DampingState::kFault  ? "locked: moves only while damping (fault)"
             : m.state() == DampingState::kHold ? "locked: damping paused, resumes by itself"
                                                : "locked: moves only while damping";
  } else if (m.jog_direction() != 0) {
    status = m.jog_direction() > 0 ? "spring base extending" : "spring base retracting";
    col = p.text;
  } else {
    // Release stops the spring base at once; the boom then settles to it through the spring.
    status = info_line ? "hold to move the spring base; the piston follows it" : std::string(buf);
  }
  dl->PushClipRect(r.pos, ImVec2(r.pos.x + r.size.x, r.pos.y + r.size.y), true);
  TextAt(dl, ctx.fonts.small, ImVec2(c.x, y + bh + ctx.Px(5)), col, status.c_str());
  dl->PopClipRect();
  if (ctx.drawn) ctx.drawn->texts["jog"] = status;
  EndPanel();
}

}  // namespace boomdamp::hmi
