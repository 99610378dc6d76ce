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

// Wrapped text at `at`; returns its height.
float WrappedAt(ImDrawList* dl, ImFont* font, ImVec2 at, ImU32 col, const char* text, float width) {
  TextAtWrapped(dl, font, at, col, text, width);
  return font->CalcTextSizeA(font->FontSize, FLT_MAX, width, text).y;
}

// Commissioning (issue 17), when no plant file was given: the daemon measures the valve and the
// boom itself, in a wizard of three steps - VALVE, BOOM, SUGGEST - each saying what will happen
// and within which bounds before anything moves. A test runs while its hold-to-run button is
// held (the valve is held the moment it is let go); its progress, then its result, show below
// the step's text; NEXT and BACK move between the steps (a test needs no earlier one: the boom
// test pulses with the config's curve when the valve was not measured). The last step shows the
// suggestion beside the c and d in use: APPLY sets them and the valve's play (audited), DISCARD
// forgets the results.
// The daemon refuses a test unless damping is off.
struct StepText {
  const char* name;
  const char* what;  // what will happen, with the bounds
};
constexpr StepText kSteps[3] = {
    {"VALVE",
     "Damping off, boom at rest. The valve steps through its dead band on each side and back "
     "(piston \xE2\x89\xA4 20 mm, \xE2\x89\xA4 20 mm/s, ~25 s): its real curve. Hold VALVE "
     "TEST; let go and the valve is held."},
    {"BOOM",
     "Two short valve pulses (6 mm/s), each followed by 12 s of ringing with the valve held "
     "(~27 s): the boom's modes as the C-joint sees them. Hold BOOM TEST; let go and the valve "
     "is held."},
    {"SUGGEST",
     "The spring-damper that damps the identified boom best (eq. 9) within your limits. APPLY "
     "sets c and d, and the valve's measured hysteresis (logged with your name); DISCARD "
     "forgets the results."},
};

// The test of now, or what the step's last test found.
std::string StepStatus(const AppModel& m, const CommissioningInfo& ci, WizardStep step) {
  char buf[200];
  const char* test = step == WizardStep::kValve ? "valve" : "boom";
  if (step != WizardStep::kSuggest && ci.running == test) {
    std::snprintf(buf, sizeof buf, "%s test %s %.0f %%%s", test, ci.state.c_str(),
                  100 * ci.progress, m.CommissionHolding() ? "  \xC2\xB7  let go to stop" : "");
    return buf;
  }
  if (step == WizardStep::kValve && ci.dead_band) {
    std::snprintf(buf, sizeof buf, "measured: dead band %.4f, null %+.4f, hysteresis %.4f",
                  *ci.dead_band, ci.offset.value_or(0.0), ci.hysteresis.value_or(0.0));
    return buf;
  }
  if (step == WizardStep::kBoom && !ci.modes_hz.empty()) {
    std::string s = "identified: modes ";
    for (std::size_t i = 0; i < ci.modes_hz.size() && i < 3; ++i) {
      s += (i ? ", " : "") + Fmt(ci.modes_hz[i], 3);
    }
    return s + " Hz";
  }
  if (step == WizardStep::kSuggest) {
    if (!ci.suggested_c_N_per_m || !ci.suggested_d_Ns_per_m) {
      return "no suggestion yet: run the boom test (step 2)";
    }
    std::snprintf(buf, sizeof buf,
                  "c %s kN/m  \xC2\xB7  d %s kN\xC2\xB7s/m  (in use %s, %s)  \xC2\xB7  settle "
                  "\xE2\x89\x88 %s s",
                  Fmt(*ci.suggested_c_N_per_m, 0, 1e3).c_str(),
                  Fmt(*ci.suggested_d_Ns_per_m, 0, 1e3).c_str(), Fmt(m.c_N_per_m(), 0, 1e3).c_str(),
                  Fmt(m.d_Ns_per_m(), 0, 1e3).c_str(),
                  Fmt(ci.predicted_settle_s.value_or(kNaN), 2).c_str());
    return buf;
  }
  const bool last_is_this = ci.last.rfind(test, 0) == 0;
  if (last_is_this || ci.last == "discarded") return "last: " + ci.last;
  return "not run yet";
}

void DrawCommissioning(AppModel& m, ViewContext& ctx, Rect r, ImVec2 c, float right) {
  const Palette& p = *ctx.pal;
  const CommissioningInfo& ci = *m.commissioning();
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const WizardStep step = m.wizard_step();
  const int k = static_cast<int>(step);
  const float width = right - c.x, gap = ctx.Px(10);
  float y = c.y;
  // The steps, this one marked.
  float x = c.x;
  for (int i = 0; i < 3; ++i) {
    const std::string label = std::to_string(i + 1) + " " + kSteps[i].name;
    ImFont* f = i == k ? ctx.fonts.bold : ctx.fonts.body;
    TextAt(dl, f, ImVec2(x, y), i == k ? p.text : p.text_dim, label.c_str());
    x += TextSize(f, label.c_str()).x + ctx.Px(10);
    if (i < 2) {
      TextAt(dl, ctx.fonts.body, ImVec2(x, y), p.text_dim, "\xE2\x86\x92");
      x += TextSize(ctx.fonts.body, "\xE2\x86\x92").x + ctx.Px(10);
    }
  }
  y += ctx.fonts.bold->FontSize + ctx.Px(4);
  y +=
      WrappedAt(dl, ctx.fonts.small, ImVec2(c.x, y), p.text_dim, kSteps[k].what, width) + ctx.Px(4);
  const std::string status = StepStatus(m, ci, step);
  const bool aborted = ci.running == "none" && status.find("aborted") != std::string::npos;
  y += WrappedAt(dl, step == WizardStep::kSuggest ? ctx.fonts.bold : ctx.fonts.body, ImVec2(c.x, y),
                 aborted ? p.warning : p.text, status.c_str(), width) +
       ctx.Px(4);
  // What the earlier steps found, so that the step of now is judged with them in view.
  std::string before;
  if (step != WizardStep::kValve && ci.dead_band) {
    before = "valve: dead band " + Fmt(*ci.dead_band, 4) + ", null " +
             (ci.offset.value_or(0.0) >= 0 ? "+" : "") + Fmt(ci.offset.value_or(0.0), 4);
  }
  if (step == WizardStep::kSuggest && !ci.modes_hz.empty()) {
    before += (before.empty() ? "" : "  \xC2\xB7  ") + StepStatus(m, ci, WizardStep::kBoom);
  }
  if (!before.empty())
    WrappedAt(dl, ctx.fonts.small, ImVec2(c.x, y), p.text_dim, before.c_str(), width);
  if (ctx.drawn) {
    ctx.drawn->texts["commission_state"] = status;
    ctx.drawn->texts["commission_step"] = kSteps[k].name;
  }

  // The buttons: BACK on the left (steps 2, 3), the step's action, NEXT or APPLY on the right.
  const float bw = std::min(ctx.Px(170), (width - 2 * gap) / 3);
  const float bh = std::max(ctx.touch_px, kMinTouch_px);
  const float by = r.pos.y + r.size.y - ctx.Px(10) - bh;
  const bool holding = m.CommissionHolding();
  if (step != WizardStep::kValve) {
    ImGui::SetCursorScreenPos(ImVec2(c.x, by));
    if (TouchButton(ctx, "wizard_back", "BACK", ImVec2(bw, bh), DefaultButton(ctx), !holding)) {
      m.WizardGo(static_cast<WizardStep>(k - 1));
    }
  }
  const float mid = step == WizardStep::kValve ? c.x : c.x + bw + gap;
  ImGui::SetCursorScreenPos(ImVec2(mid, by));
  if (step == WizardStep::kSuggest) {
    if (TouchButton(ctx, "commission_discard", "DISCARD", ImVec2(bw, bh), DefaultButton(ctx),
                    ctx.link_live && ci.running == "none" && !m.Pending("commission_discard"))) {
      m.CommissionDiscard(ctx.now_s);
    }
    ImGui::SetCursorScreenPos(ImVec2(right - bw, by));
    if (TouchButton(ctx, "commission_apply", "APPLY", ImVec2(bw, bh), StateButton(ctx, p.standby),
                    ctx.link_live && ci.suggested_c_N_per_m.has_value() &&
                        !m.Pending("commission_apply"))) {
      m.CommissionApply(ctx.now_s);
    }
    return;
  }
  const bool valve = step == WizardStep::kValve;
  const bool can_start = ctx.link_live && m.state() == DampingState::kStandby;
  const bool held = HoldButton(ctx, valve ? "commission_valve" : "commission_boom",
                               valve ? "VALVE TEST" : "BOOM TEST", ImVec2(bw, bh),
                               DefaultButton(ctx), can_start || holding);
  if (held) {
    m.CommissionHeld(valve ? "valve" : "boom", ctx.now_s);
  } else {
    m.CommissionRelease(ctx.now_s);
  }
  // NEXT stands out once this step has its result.
  const bool has_result = valve ? ci.dead_band.has_value() : !ci.modes_hz.empty();
  ImGui::SetCursorScreenPos(ImVec2(right - bw, by));
  if (TouchButton(ctx, "wizard_next", "NEXT", ImVec2(bw, bh),
                  has_result ? StateButton(ctx, p.standby) : DefaultButton(ctx),
                  !holding && ci.running == "none")) {
    m.WizardGo(static_cast<WizardStep>(k + 1));
  }
}

}  // namespace

void DrawTuningPanel(AppModel& m, ViewContext& ctx, Rect r) {
  const Palette& p = *ctx.pal;
  const ImVec2 c =
      BeginPanel(ctx, "tuning",
                 m.tune().state == TuneState::kNone && m.commissioning() ? "COMMISSIONING"
                                                                         : "TUNING SUGGESTION",
                 r.pos, r.size);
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
