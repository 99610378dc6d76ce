// The header: the damping state as the dominant element (what the boom is doing, or that we do
// not know), the fault and what to do about it, the link, and the screen and theme switches.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

namespace {

struct Banner {
  ImU32 fill;
  std::string word;    // the huge word
  std::string title;   // bold line next to it
  std::string detail;  // wrapped text
  ImU32 ink = 0;       // text colour; 0: the palette's text on a state colour
};

Banner BannerFor(const AppModel& m, const ViewContext& ctx) {
  const Palette& p = *ctx.pal;
  if (!ctx.link_live) {
    // Never a state colour on data we cannot vouch for: the last state is only mentioned.
    Banner b{p.stale, m.link().phase == LinkPhase::kConnected ? "STALE" : "NO LINK", "", ""};
    b.title = m.NotLiveReason(ctx.now_s);
    if (m.state() != DampingState::kUnknown && std::isfinite(m.last_telemetry_s())) {
      char buf[96];
      std::snprintf(buf, sizeof buf, "Last known: %s, %.1f s ago. ", DampingStateName(m.state()),
                    ctx.now_s - m.last_telemetry_s());
      b.detail = buf;
    }
    b.detail += "Controls are locked until live data returns.";
    return b;
  }
  switch (m.state()) {
    case DampingState::kDamping:
      if (!ctx.live) {
        return {p.damping, "DAMPING", "Vibration damping active",
                "Sensor data not live here: " + m.NotLiveReason(ctx.now_s) + "."};
      }
      return {p.damping, "DAMPING", "Vibration damping active",
              "The boom is held through the virtual spring-damper."};
    case DampingState::kStandby:
      if (!ctx.live) {
        return {p.standby, "STANDBY", "Damping off",
                "Waiting for live sensor data: " + m.NotLiveReason(ctx.now_s) + "."};
      }
      return {p.standby, "STANDBY", "Damping off", "Valve closed. Tap DAMPING ON to engage."};
    case DampingState::kFault: {
      // What blocks re-engaging now: the most important active latching fault, which need not be
      // the first fault of the episode (that one may be long cleared while another is active).
      if (const FaultDetail* f = m.BlockingFault()) {
        Banner b{p.fault, "FAULT", f->name, f->action};
        if (m.active_faults().size() > 1) {
          b.title += "  (+" + std::to_string(m.active_faults().size() - 1) + " more)";
        }
        if (b.detail.empty()) b.detail = "Valve to neutral. See the alarm list, then acknowledge.";
        return b;
      }
      if (!m.active_faults().empty()) {  // only warnings or motion stops are left
        return {p.fault, "FAULT",
                (m.first_fault().empty() ? std::string("fault") : m.first_fault()) + " cleared",
                "Still active: " + m.active_faults().front() +
                    (m.active_faults().size() > 1 ? " and more" : "") +
                    ", which does not block. Acknowledge to return to STANDBY."};
      }
      return {p.fault, "FAULT",
              (m.first_fault().empty() ? std::string("fault") : m.first_fault()) + " cleared",
              "The cause is gone. Acknowledge to return to STANDBY, then engage again."};
    }
    case DampingState::kDegraded: {
      // Amber: damping works, on one force source; a sensor needs service.
      Banner b{p.warning, "DEGRADED",
               m.sensor_lost() == "pressures" ? "Damping on, without the pressure sensors"
                                              : "Damping on, force from the pressures",
               ""};
      const std::string cause =
          m.first_fault().empty() ? std::string("a sensor fault") : m.first_fault();
      const bool still = std::find(m.active_faults().begin(), m.active_faults().end(), cause) !=
                         m.active_faults().end();
      b.detail = still ? "Because of " + cause + ". Have the sensor checked; damping goes on."
                       : cause + " cleared. Acknowledge to damp on both sensors again.";
      b.ink = p.text;
      return b;
    }
    case DampingState::kHold: {
      // Amber, not red: nothing is broken that the operator must deal with; the valve is held and
      // damping comes back by itself.
      const std::string& cause = m.hold_cause();
      const bool still =
          !cause.empty() && std::find(m.active_faults().begin(), m.active_faults().end(), cause) !=
                                m.active_faults().end();
      Banner b{p.warning, "PAUSED",
               "Damping paused: " + (cause.empty() ? std::string("transient") : cause), ""};
      if (still) {
        b.detail = "Valve held. Damping resumes by itself, no acknowledgement needed.";
      } else {
        b.title += " cleared";
        b.detail = "Back to normal: damping resumes in a moment.";
      }
      b.ink = p.text;  // dark on amber: white on it is too faint in daylight
      return b;
    }
    case DampingState::kUnknown:
      break;
  }
  return {p.stale, "UNKNOWN", "The daemon reports no state", ""};
}

}  // namespace

void DrawHeader(AppModel& m, ViewContext& ctx, Rect r) {
  const Palette& p = *ctx.pal;
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const bool narrow = r.size.x < 1100;
  const float right_w = narrow ? ctx.Px(310) : ctx.Px(372);
  const ImVec2 b0 = r.pos;
  const ImVec2 b1(r.pos.x + r.size.x - right_w - ctx.gap_px, r.pos.y + r.size.y);
  Banner banner = BannerFor(m, ctx);
  // A refused acknowledgement is answered where it was asked, in the daemon's words (it says why:
  // the cause is still there, or has only just gone).
  // So is a refused damping request: its reason is too long for the toggle's one line.
  for (const char* purpose : {"damping", "ack"}) {
    if (const Feedback* fb = m.FeedbackFor(purpose, ctx.now_s);
        ctx.link_live && fb != nullptr && !fb->pending && !fb->ok) {
      banner.detail = fb->text;
      if (ctx.drawn) ctx.drawn->texts[std::string("feedback_") + purpose] = fb->text;
    }
  }
  const ImU32 ink = banner.ink != 0 ? banner.ink : p.text_on_colour;
  if (ctx.drawn) {
    ctx.drawn->texts["state_banner"] = banner.word;
    ctx.drawn->texts["state_live"] = ctx.link_live ? "live" : "not live";
  }
  dl->AddRectFilled(b0, b1, banner.fill);

  const float pad = ctx.Px(16);
  const ImVec2 word_size = TextSize(ctx.fonts.huge, banner.word.c_str());

  // An acknowledge button right on the banner while a fault needs one: the fault, what to do and
  // the control to clear it are in one place.
  float text_right = b1.x - pad;
  const bool show_ack = ctx.link_live && m.HasUnacknowledged();
  if (show_ack) {
    const float bw = ctx.Px(200), bh = std::max(ctx.touch_px, kMinTouch_px);
    ImGui::SetCursorScreenPos(ImVec2(b1.x - pad - bw, b0.y + (r.size.y - bh) * 0.5f));
    const bool pending = m.Pending("ack");
    if (TouchButton(ctx, "ack_banner", pending ? "ACK\xE2\x80\xA6" : "ACKNOWLEDGE", ImVec2(bw, bh),
                    {p.text_on_colour, p.fault, p.text}, !pending)) {
      m.Acknowledge(ctx.now_s);
    }
    text_right -= bw + pad;
  }

  const float text_x = b0.x + pad + word_size.x + ctx.Px(28);
  const float wrap = text_right - text_x;
  if (wrap >= ctx.Px(380)) {
    // Wide: the word on the left, title and detail beside it.
    TextAt(dl, ctx.fonts.huge, ImVec2(b0.x + pad, b0.y + (r.size.y - word_size.y) * 0.5f), ink,
           banner.word.c_str());
    const ImVec2 title_size = TextSize(ctx.fonts.bold, banner.title.c_str(), wrap);
    const ImVec2 detail_size = TextSize(ctx.fonts.body, banner.detail.c_str(), wrap);
    float y = b0.y + (r.size.y - title_size.y - detail_size.y - ctx.Px(4)) * 0.5f;
    y = std::max(y, b0.y + ctx.Px(6));
    dl->PushClipRect(ImVec2(text_x, b0.y), ImVec2(text_right, b1.y), true);
    TextAtWrapped(dl, ctx.fonts.bold, ImVec2(text_x, y), ink, banner.title.c_str(), wrap);
    TextAtWrapped(dl, ctx.fonts.body, ImVec2(text_x, y + title_size.y + ctx.Px(4)), ink,
                  banner.detail.c_str(), wrap);
    dl->PopClipRect();
  } else {
    // Narrow: the title beside the word (wrapped to a second line if it must), the detail under
    // both at full width: in the body font where it fits whole, else the small one. A fault's
    // instruction must be read whole rather than be cut.
    const float y0 = b0.y + ctx.Px(4);
    TextAt(dl, ctx.fonts.huge, ImVec2(b0.x + pad, y0), ink, banner.word.c_str());
    const ImVec2 title_size = TextSize(ctx.fonts.bold, banner.title.c_str(), wrap);
    const float title_y = y0 + std::max(0.0f, (word_size.y - title_size.y) * 0.5f);
    TextAtWrapped(dl, ctx.fonts.bold, ImVec2(text_x, title_y), ink, banner.title.c_str(), wrap);
    const float detail_wrap = text_right - b0.x - pad;
    const float detail_y = std::max(y0 + word_size.y - ctx.Px(4), title_y + title_size.y);
    ImFont* detail_font = ctx.fonts.body;
    if (TextSize(detail_font, banner.detail.c_str(), detail_wrap).y > b1.y - detail_y) {
      detail_font = ctx.fonts.small;
    }
    dl->PushClipRect(b0, b1, true);
    TextAtWrapped(dl, detail_font, ImVec2(b0.x + pad, detail_y), ink, banner.detail.c_str(),
                  detail_wrap);
    dl->PopClipRect();
  }
  if (ctx.drawn) {
    const FaultDetail* blocking = m.BlockingFault();
    ctx.drawn->texts["fault"] = m.state() != DampingState::kFault ? ""
                                : blocking != nullptr             ? blocking->name
                                                                  : m.first_fault();
  }

  // Link box: LIVE with the data age, or why not.
  const ImVec2 l0(b1.x + ctx.gap_px, r.pos.y);
  const ImVec2 l1(r.pos.x + r.size.x, r.pos.y + r.size.y);
  dl->AddRectFilled(l0, l1, p.panel);
  dl->AddRect(l0, l1, p.panel_border, 0, 0, StrokePx(ctx.Px(2)));
  char link_word[64], link_detail[128];
  const LinkStatus& link = m.link();
  ImU32 dot = p.stale;
  if (ctx.live) {
    std::snprintf(link_word, sizeof link_word, "LIVE");
    std::snprintf(link_detail, sizeof link_detail, "data %.0f ms", m.DataAge_s(ctx.now_s) * 1e3);
    dot = p.damping;
  } else if (link.phase == LinkPhase::kConnected) {
    std::snprintf(link_word, sizeof link_word, "STALE");
    const double age = m.DataAge_s(ctx.now_s);
    if (std::isfinite(age)) {
      std::snprintf(link_detail, sizeof link_detail, "data %.1f s old", age);
    } else {
      std::snprintf(link_detail, sizeof link_detail, "no data yet");
    }
    dot = ctx.link_live ? p.warning : p.fault;
  } else {
    std::snprintf(link_word, sizeof link_word, "NO LINK");
    if (std::isfinite(link.next_retry_s)) {
      std::snprintf(link_detail, sizeof link_detail, "retry in %.1f s",
                    std::max(0.0, link.next_retry_s - ctx.now_s));
    } else {
      std::snprintf(link_detail, sizeof link_detail, "connecting\xE2\x80\xA6");
    }
    dot = p.fault;
  }
  if (ctx.drawn) ctx.drawn->texts["link"] = link_word;
  const float lp = ctx.Px(12);
  const float dot_r = ctx.Px(11);
  const ImVec2 dot_c(l0.x + lp + dot_r, l0.y + lp + ctx.fonts.bold->FontSize * 0.5f + ctx.Px(2));
  dl->AddCircleFilled(dot_c, dot_r, dot);
  TextAt(dl, ctx.fonts.bold, ImVec2(dot_c.x + dot_r + ctx.Px(8), l0.y + lp), p.text, link_word);
  const float word_w = TextSize(ctx.fonts.bold, link_word).x;
  TextAt(dl, ctx.fonts.body, ImVec2(dot_c.x + dot_r + ctx.Px(20) + word_w, l0.y + lp), p.text_dim,
         link_detail);

  // Row of switches: screens (technicians only, as the daemon's welcome decided) and theme.
  const float bh = std::max(ctx.touch_px * 0.85f, kMinTouch_px);
  const float by = l1.y - lp - bh;
  float bx = l0.x + lp;
  const float avail = l1.x - lp - bx;
  const float theme_w = ctx.Px(110);
  if (m.role() == Role::kTechnician) {
    const float tab_w = (avail - theme_w - 2 * ctx.Px(8)) * 0.5f;
    const bool op = m.screen == Screen::kOperator;
    ImGui::SetCursorScreenPos(ImVec2(bx, by));
    const ButtonColours sel{p.standby, p.text_on_colour, p.text};
    // Whole words or the short ones: a label broken mid-word ("OPERAT/OR") reads as two.
    const float label_w = std::max(tab_w, kMinTouch_px) - ctx.Px(12);
    const bool fits = TextSize(ctx.fonts.small, "TECHNICIAN").x <= label_w;
    if (TouchButton(ctx, "screen_operator", fits ? "OPERATOR" : "OPER", ImVec2(tab_w, bh),
                    op ? sel : DefaultButton(ctx), true, ctx.fonts.small)) {
      m.screen = Screen::kOperator;
    }
    bx += tab_w + ctx.Px(8);
    ImGui::SetCursorScreenPos(ImVec2(bx, by));
    if (TouchButton(ctx, "screen_technician", fits ? "TECHNICIAN" : "TECH", ImVec2(tab_w, bh),
                    !op ? sel : DefaultButton(ctx), true, ctx.fonts.small)) {
      m.screen = Screen::kTechnician;
    }
  } else {
    TextAt(dl, ctx.fonts.body, ImVec2(bx, by + (bh - ctx.fonts.body->FontSize) * 0.5f), p.text_dim,
           "operator");
  }
  ImGui::SetCursorScreenPos(ImVec2(l1.x - lp - theme_w, by));
  if (TouchButton(ctx, "theme", ctx.theme == Theme::kDay ? "NIGHT" : "DAY", ImVec2(theme_w, bh),
                  DefaultButton(ctx), true, ctx.fonts.small)) {
    ctx.request_theme_toggle = true;
  }
}

}  // namespace boomdamp::hmi
