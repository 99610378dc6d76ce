// Technician: the daemon's recorded sessions (from its SQLite store, through the `sessions`
// command). Tapping one loads its force trace into the plot below.
#include <algorithm>
#include <cstdio>
#include <string>

#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

void DrawSessionsPanel(AppModel& m, ViewContext& ctx, Rect r) {
  const Palette& p = *ctx.pal;
  const ImVec2 c = BeginPanel(ctx, "sessions", "SESSIONS", r.pos, r.size);
  const float right = r.pos.x + r.size.x - ctx.Px(12);
  const float bw = ctx.Px(170), bh = std::max(ctx.touch_px * 0.8f, kMinTouch_px);
  ImGui::SetCursorScreenPos(ImVec2(right - bw, r.pos.y + ctx.Px(6)));
  const bool connected = m.link().phase == LinkPhase::kConnected;
  if (TouchButton(ctx, "sessions_refresh", m.Pending("sessions") ? "LOADING" : "REFRESH",
                  ImVec2(bw, bh), DefaultButton(ctx), connected && !m.Pending("sessions"),
                  ctx.fonts.small)) {
    m.RequestSessions(ctx.now_s);
  }
  // A daemon with a pose schedule: it is shown in the sessions' place.
  if (!m.schedule().empty()) {
    ImGui::SetCursorScreenPos(ImVec2(right - 2 * bw - ctx.Px(8), r.pos.y + ctx.Px(6)));
    if (TouchButton(ctx, "schedule_open", "SCHEDULE", ImVec2(bw, bh), DefaultButton(ctx), true,
                    ctx.fonts.small)) {
      m.tech_page = TechPage::kSchedule;
    }
  }
  // First view of the screen: ask once without a tap.
  if (connected && !m.sessions_requested()) m.RequestSessions(ctx.now_s);

  const float top = std::max(c.y, r.pos.y + ctx.Px(6) + bh + ctx.Px(6));
  ImGui::SetCursorScreenPos(ImVec2(c.x, top));
  const float h = r.pos.y + r.size.y - ctx.Px(8) - top;
  ImGui::BeginChild("list", ImVec2(right - c.x, h), false);
  if (const Feedback* fb = m.FeedbackFor("sessions", ctx.now_s); fb && !fb->pending && !fb->ok) {
    TextColoured(ctx.fonts.body, p.fault, ("refused: " + fb->text).c_str());
  }
  if (m.sessions().empty()) TextColoured(ctx.fonts.body, p.text_dim, "no sessions recorded");
  for (const SessionSummary& s : m.sessions()) {
    char label[160];
    const int minutes = static_cast<int>(s.duration_s / 60);
    char duration[48];
    // A running session has no length yet ("0 min 00 s" read as an empty one).
    if (s.note == "running") {
      std::snprintf(duration, sizeof duration, "recording now");
    } else {
      std::snprintf(duration, sizeof duration, "%d min %02d s", minutes,
                    static_cast<int>(s.duration_s) - 60 * minutes);
    }
    std::snprintf(label, sizeof label, "#%lld   %s   %s   %s", static_cast<long long>(s.id),
                  s.started.c_str(), duration, s.note == "running" ? "" : s.note.c_str());
    const bool sel = m.selected_session() == s.id;
    ImGui::PushID(static_cast<int>(s.id));
    ImGui::PushFont(ctx.fonts.body);
    ImGui::PushStyleVar(ImGuiStyleVar_SelectableTextAlign, ImVec2(0, 0.5f));
    if (ImGui::Selectable(label, sel, 0, ImVec2(0, kMinTouch_px)) && connected) {
      m.SelectSession(s.id, ctx.now_s);
    }
    ImGui::PopStyleVar();
    ImGui::PopFont();
    RegisterVisibleItem(ctx, "session:" + std::to_string(s.id), true);
    ImGui::PopID();
  }
  ImGui::EndChild();
  EndPanel();
}

}  // namespace boomdamp::hmi
