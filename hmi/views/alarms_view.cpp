// Alarms: every fault condition seen since the last acknowledge, active ones first, with the
// acknowledge control.
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

void DrawAlarmsPanel(AppModel& m, ViewContext& ctx, Rect r) {
  const Palette& p = *ctx.pal;
  const std::vector<Alarm>& alarms = m.alarms();
  const int n_active = static_cast<int>(
      std::count_if(alarms.begin(), alarms.end(), [](const Alarm& a) { return a.Active(); }));
  char title[64];
  std::snprintf(title, sizeof title, "ALARMS  %d active", n_active);
  const ImVec2 c = BeginPanel(ctx, "alarms", title, r.pos, r.size);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const float right = r.pos.x + r.size.x - ctx.Px(12);
  const float width = right - c.x;

  // Acknowledge at the bottom, full width.
  const float bh = std::max(ctx.touch_px * 0.85f, kMinTouch_px);
  const float by = r.pos.y + r.size.y - ctx.Px(10) - bh;
  const bool pending = m.Pending("ack");
  const bool can_ack = ctx.link_live && m.HasUnacknowledged() && !pending;
  ImGui::SetCursorScreenPos(ImVec2(c.x, by));
  if (TouchButton(
          ctx, "ack_alarms", pending ? "ACKNOWLEDGING\xE2\x80\xA6" : "ACKNOWLEDGE",
          ImVec2(width, bh),
          m.state() == DampingState::kFault ? StateButton(ctx, p.fault) : DefaultButton(ctx),
          can_ack)) {
    m.Acknowledge(ctx.now_s);
  }
  // Above it: why the last acknowledgement was refused, in the daemon's words.
  float list_bottom = by - ctx.Px(4);
  if (const Feedback* fb = m.FeedbackFor("ack", ctx.now_s);
      ctx.link_live && fb != nullptr && !fb->pending && !fb->ok) {
    const ImVec2 ts = TextSize(ctx.fonts.small, fb->text.c_str(), width);
    list_bottom = by - ctx.Px(6) - ts.y;
    TextAtWrapped(dl, ctx.fonts.small, ImVec2(c.x, list_bottom + ctx.Px(2)), p.fault,
                  fb->text.c_str(), width);
  }

  // The list: active first, in the daemon's ranking (so its top row is what the banner names),
  // newest first within each group and where the daemon gives no ranking.
  const auto rank = [&m](const Alarm* a) {
    const auto& d = m.fault_details();
    for (std::size_t i = 0; i < d.size(); ++i) {
      if (d[i].name == a->name) return i;
    }
    return d.size();
  };
  std::vector<const Alarm*> order;
  for (const Alarm& a : alarms) order.push_back(&a);
  std::stable_sort(order.begin(), order.end(), [&rank](const Alarm* a, const Alarm* b) {
    if (a->Active() != b->Active()) return a->Active();
    if (a->Active() && rank(a) != rank(b)) return rank(a) < rank(b);
    return a->raised_s > b->raised_s;
  });
  float y = c.y;
  const float row_h = ctx.fonts.body->FontSize + ctx.Px(8);
  dl->PushClipRect(ImVec2(c.x, c.y), ImVec2(right, list_bottom), true);
  if (order.empty()) TextAt(dl, ctx.fonts.body, ImVec2(c.x, y), p.text_dim, "no alarms");
  // A transient that only pauses damping is amber; in FAULT it may be what latched: red.
  const auto paused = [&m](const Alarm* a) {
    return a->transient && m.state() != DampingState::kFault;
  };
  for (const Alarm* a : order) {
    if (y + row_h > list_bottom) break;
    const float dot_r = ctx.Px(8);
    dl->AddCircleFilled(ImVec2(c.x + dot_r, y + row_h * 0.5f - ctx.Px(2)), dot_r,
                        a->Active() && !paused(a) ? p.fault : p.warning);
    const char* tag = !a->Active() ? "cleared" : paused(a) ? "paused" : "active";
    const ImVec2 ts = TextSize(ctx.fonts.small, tag);
    const float name_x = c.x + 2 * dot_r + ctx.Px(8);
    // The name whole: in the body font if it fits, else the small one; its tag only where there
    // is room beside it (a coloured dot says active or cleared anyway). Clipping used to keep
    // room for a tag it then did not draw and cut the name ("cyl_state_timec").
    ImFont* name_font = ctx.fonts.body;
    float name_w = TextSize(name_font, a->name.c_str()).x;
    if (name_x + name_w > right) {
      name_font = ctx.fonts.small;
      name_w = TextSize(name_font, a->name.c_str()).x;
    }
    const bool tag_fits = name_x + name_w + ctx.Px(8) + ts.x <= right;
    dl->PushClipRect(ImVec2(name_x, y),
                     ImVec2(tag_fits ? right - ts.x - ctx.Px(6) : right, y + row_h), true);
    TextAt(dl, name_font, ImVec2(name_x, y + (name_font == ctx.fonts.body ? 0.0f : ctx.Px(3))),
           p.text, a->name.c_str());
    dl->PopClipRect();
    if (tag_fits) TextAt(dl, ctx.fonts.small, ImVec2(right - ts.x, y + ctx.Px(3)), p.text_dim, tag);
    y += row_h;
  }
  dl->PopClipRect();
  EndPanel();
}

}  // namespace boomdamp::hmi
