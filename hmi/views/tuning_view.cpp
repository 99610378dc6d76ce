// Technician: what the tuning analysis suggests for c and d (slowest decay rate maximised over
// the boom's low modes with an ideal spring-damper at C), next to the values in use, and a button
// that applies the suggestion within the operator limits.
#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <string>

#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {
namespace {

// The valve adaptation's estimate, below what the panel shows of the analysis, whatever its
// state: where the valve on this truck has its dead band against the config's bench curve
// (issue 16 SS3). `boomdampctl status` prints the [valve_curve] it proposes.
void DrawValveAdaptation(const AppModel& m, ViewContext& ctx, ImVec2 at, float width) {
  const auto& v = m.valve_adaptation();
  if (!v) return;
  const Palette& p = *ctx.pal;
  char buf[200];
  if (!v->enabled) {
    std::snprintf(buf, sizeof buf, "valve adaptation off");
  } else if (v->excited_s < 1.0) {
    std::snprintf(buf, sizeof buf, "valve: nothing learned yet (damping a motion teaches it)");
  } else {
    std::snprintf(
        buf, sizeof buf, "valve: null %+.4f, dead band %+.4f per side (learned over %.0f s; %s)",
        v->null_shift, v->dead_band_shift, v->excited_s, v->applied ? "applied" : "proposed only");
  }
  TextAtWrapped(ImGui::GetWindowDrawList(), ctx.fonts.small, at,
                ctx.link_live ? p.text_dim : p.stale, buf, width);
  if (ctx.drawn) ctx.drawn->texts["valve_adaptation"] = buf;
}

// Commissioning (issue 17), when no plant file was given: the daemon measures the valve and the
// boom itself. Two hold-to-run buttons (the test runs while one is held, the valve is held the
// moment it is let go), what the last tests found, and the suggestion with APPLY. The daemon
// refuses a test unless damping is off.
// Wrapped text at `at`; returns its height.
float WrappedAt(ImDrawList* dl, ImFont* font, ImVec2 at, ImU32 col, const char* text, float width) {
  TextAtWrapped(dl, font, at, col, text, width);
  return font->CalcTextSizeA(font->FontSize, FLT_MAX, width, text).y;
}

void DrawCommissioning(AppModel& m, ViewContext& ctx, Rect r, ImVec2 c, float right) {
  const Palette& p = *ctx.pal;
  const CommissioningInfo& ci = *m.commissioning();
  ImDrawList* dl = ImGui::GetWindowDrawList();
  float y = c.y;
  char buf[200];
  const float width = right - c.x, gap = ctx.Px(10);
  // The three buttons in a row: as wide as the panel allows, at most the wide screen's.
  const float hw = std::min(ctx.Px(170), (width - 2 * gap) / 3);
  const float bw = std::min(ctx.Px(190), (width - 2 * gap) / 3);
  const float bh = std::max(ctx.touch_px, kMinTouch_px);
  // Three lines above the buttons: the suggestion (or what to do for one), what the last tests
  // found, and the test of now.
  std::string found;
  if (ci.suggested_c_N_per_m && ci.suggested_d_Ns_per_m) {
    std::snprintf(buf, sizeof buf, "c %s kN/m  \xC2\xB7  d %s kN\xC2\xB7s/m  (in use %s, %s)",
                  Fmt(*ci.suggested_c_N_per_m, 0, 1e3).c_str(),
                  Fmt(*ci.suggested_d_Ns_per_m, 0, 1e3).c_str(), Fmt(m.c_N_per_m(), 0, 1e3).c_str(),
                  Fmt(m.d_Ns_per_m(), 0, 1e3).c_str());
    y += WrappedAt(dl, ctx.fonts.bold, ImVec2(c.x, y), p.text, buf, width) + ctx.Px(2);
    if (ctx.drawn) ctx.drawn->texts["commission_suggestion"] = buf;
    found = "settle \xE2\x89\x88 " + Fmt(ci.predicted_settle_s.value_or(kNaN), 2) + " s";
  } else {
    y += WrappedAt(dl, ctx.fonts.body, ImVec2(c.x, y), p.text_dim,
                   "Damping off, boom at rest: hold VALVE TEST, then BOOM TEST.", width) +
         ctx.Px(2);
  }
  if (ci.dead_band) {
    std::snprintf(buf, sizeof buf, "valve: dead band %.4f, null %+.4f, hysteresis %.4f",
                  *ci.dead_band, ci.offset.value_or(0.0), ci.hysteresis.value_or(0.0));
    found += (found.empty() ? "" : "  \xC2\xB7  ") + std::string(buf);
  }
  if (!found.empty()) {
    y += WrappedAt(dl, ctx.fonts.small, ImVec2(c.x, y), p.text_dim, found.c_str(), width) +
         ctx.Px(2);
  }
  std::string now;
  if (!ci.modes_hz.empty()) {
    now = "boom modes ";
    for (std::size_t i = 0; i < ci.modes_hz.size() && i < 3; ++i) {
      now += (i ? ", " : "") + Fmt(ci.modes_hz[i], 3);
    }
    now += " Hz  \xC2\xB7  ";
  }
  if (ci.running != "none") {
    std::snprintf(buf, sizeof buf, "%s test %s %.0f %%%s", ci.running.c_str(), ci.state.c_str(),
                  100 * ci.progress, m.CommissionHolding() ? ": release stops it" : "");
  } else {
    std::snprintf(buf, sizeof buf, "%s",
                  ci.last.empty() ? "no test run yet" : ("last: " + ci.last).c_str());
  }
  now += buf;
  const bool aborted = ci.running == "none" && ci.last.find("aborted") != std::string::npos;
  WrappedAt(dl, ctx.fonts.small, ImVec2(c.x, y), aborted ? p.warning : p.text_dim, now.c_str(),
            width);
  if (ctx.drawn) ctx.drawn->texts["commission_state"] = now;

  const float by = r.pos.y + r.size.y - ctx.Px(10) - bh;
  const bool can_start = ctx.link_live && m.state() == DampingState::kStandby;
  ImGui::SetCursorScreenPos(ImVec2(c.x, by));
  const bool valve = HoldButton(ctx, "commission_valve", "VALVE TEST", ImVec2(hw, bh),
                                DefaultButton(ctx), can_start || m.CommissionHolding());
  ImGui::SetCursorScreenPos(ImVec2(c.x + hw + gap, by));
  const bool boom = HoldButton(ctx, "commission_boom", "BOOM TEST", ImVec2(hw, bh),
                               DefaultButton(ctx), can_start || m.CommissionHolding());
  if (valve != boom) {
    m.CommissionHeld(valve ? "valve" : "boom", ctx.now_s);
  } else {
    m.CommissionRelease(ctx.now_s);
  }
  ImGui::SetCursorScreenPos(ImVec2(right - bw, by));
  if (TouchButton(
          ctx, "commission_apply", "APPLY", ImVec2(bw, bh), StateButton(ctx, p.standby),
          ctx.link_live && ci.suggested_c_N_per_m.has_value() && !m.Pending("commission_apply"))) {
    m.CommissionApply(ctx.now_s);
  }
}

}  // namespace

void DrawTuningPanel(AppModel& m, ViewContext& ctx, Rect r) {
  const Palette& p = *ctx.pal;
  const ImVec2 c = BeginPanel(ctx, "tuning", "TUNING SUGGESTION", r.pos, r.size);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const float gap = ctx.Px(6);
  const TuneStatus& t = m.tune();
  const float right = r.pos.x + r.size.x - ctx.Px(12);
  float y = c.y;
  switch (t.state) {
    case TuneState::kNone:
      if (m.commissioning()) {
        DrawCommissioning(m, ctx, r, c, right);
        EndPanel();
        return;
      }
      TextWrapped(ctx.fonts.body, p.text_dim,
                  "No analysis: start with --plant FILE (runs boomdamp-sim tune) or --tune FILE.",
                  right - c.x);
      DrawValveAdaptation(m, ctx, ImVec2(c.x, ImGui::GetCursorScreenPos().y + gap), right - c.x);
      EndPanel();
      return;
    case TuneState::kRunning:
      TextAt(dl, ctx.fonts.body, c, p.text_dim, ("analysing " + t.source + "\xE2\x80\xA6").c_str());
      DrawValveAdaptation(m, ctx, ImVec2(c.x, c.y + ctx.fonts.body->FontSize + gap), right - c.x);
      EndPanel();
      return;
    case TuneState::kFailed:
      TextWrapped(ctx.fonts.body, p.fault, ("tuning failed: " + t.error).c_str(), right - c.x);
      DrawValveAdaptation(m, ctx, ImVec2(c.x, ImGui::GetCursorScreenPos().y + gap), right - c.x);
      EndPanel();
      return;
    case TuneState::kDone:
      break;
  }
  const TuneSuggestion& s = t.suggestion;
  const Limits l = m.limits();
  struct Row {
    const char* label;
    std::string suggested, in_use;
    const char* unit;
    bool outside;
  };
  const bool c_out = l.Known() && (s.c_N_per_m < l.c_min_N_per_m || s.c_N_per_m > l.c_max_N_per_m);
  const bool d_out =
      l.Known() && (s.d_Ns_per_m < l.d_min_Ns_per_m || s.d_Ns_per_m > l.d_max_Ns_per_m);
  const Row rows[] = {
      {"c", Fmt(s.c_N_per_m, 0, 1e3), Fmt(m.c_N_per_m(), 0, 1e3), "kN/m", c_out},
      {"d", Fmt(s.d_Ns_per_m, 0, 1e3), Fmt(m.d_Ns_per_m(), 0, 1e3), "kN\xC2\xB7s/m", d_out},
  };
  const float col1 = c.x + ctx.Px(40), col2 = c.x + ctx.Px(200), col3 = c.x + ctx.Px(340);
  TextAt(dl, ctx.fonts.small, ImVec2(col1, y), p.text_dim, "suggested");
  TextAt(dl, ctx.fonts.small, ImVec2(col2, y), p.text_dim, "in use");
  y += ctx.fonts.small->FontSize + ctx.Px(2);
  for (const Row& row : rows) {
    TextAt(dl, ctx.fonts.bold, ImVec2(c.x, y), p.text, row.label);
    TextAt(dl, ctx.fonts.bold, ImVec2(col1, y), row.outside ? p.fault : p.text,
           row.suggested.c_str());
    TextAt(dl, ctx.fonts.body, ImVec2(col2, y), ctx.link_live ? p.text : p.stale,
           row.in_use.c_str());
    TextAt(dl, ctx.fonts.body, ImVec2(col3, y), p.text_dim,
           row.outside ? (std::string(row.unit) + "  outside limits").c_str() : row.unit);
    y += ctx.fonts.bold->FontSize + ctx.Px(4);
  }
  char buf[160];
  std::snprintf(buf, sizeof buf, "slowest decay %s 1/s  \xC2\xB7  settle \xE2\x89\x88 %s s",
                Fmt(s.slowest_decay_rate_1_s, 2).c_str(), Fmt(s.settle_time_estimate_s, 2).c_str());
  TextAt(dl, ctx.fonts.body, ImVec2(c.x, y), p.text, buf);
  y += ctx.fonts.body->FontSize + ctx.Px(2);
  TextAt(dl, ctx.fonts.small, ImVec2(c.x, y), p.text_dim, t.source.c_str());

  const float bw = ctx.Px(190), bh = std::max(ctx.touch_px, kMinTouch_px);
  // Left of the APPLY button.
  DrawValveAdaptation(m, ctx, ImVec2(c.x, y + ctx.fonts.small->FontSize + gap),
                      right - bw - ctx.Px(12) - c.x);
  ImGui::SetCursorScreenPos(ImVec2(right - bw, r.pos.y + r.size.y - ctx.Px(10) - bh));
  const bool pending = m.Pending("c") || m.Pending("d");
  if (TouchButton(ctx, "tune_apply", "APPLY", ImVec2(bw, bh), StateButton(ctx, p.standby),
                  ctx.link_live && !pending)) {
    // RequestC/D clamp to the limits: a suggestion outside them lands on the nearest limit.
    m.RequestC(s.c_N_per_m, ctx.now_s);
    m.RequestD(s.d_Ns_per_m, ctx.now_s);
  }
  EndPanel();
}

}  // namespace boomdamp::hmi
