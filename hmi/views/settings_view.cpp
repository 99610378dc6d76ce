// Technician: every parameter of the daemon's table, grouped by its section, with value, unit,
// min and max, in the units the operator's screen uses (kN/m, kN·s/m, bar). Tapping a row selects
// it; the editor under the table steps or types a new value and sends it. The editor names the
// range the daemon takes now (c and d inside the operator's limits, a limit not past the value it
// bounds), warns before sending what it would refuse, and shows the daemon's answer whole.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

namespace {

// A number in the table's style: plain for moderate magnitudes, engineering notation otherwise.
std::string Num(double v) {
  if (!std::isfinite(v)) return "\xE2\x80\x94";
  char buf[32];
  const double a = std::abs(v);
  if (a != 0 && (a >= 1e5 || a < 1e-3)) {
    std::snprintf(buf, sizeof buf, "%.3g", v);
  } else {
    std::snprintf(buf, sizeof buf, "%.4g", v);
  }
  return buf;
}

// A step of about 1 % of the value (or of the range for a zero value), rounded to 1, 2 or 5 x
// a power of ten so that repeated taps land on round numbers.
double StepFor(const ParamEntry& e, double lo, double hi) {
  double base = std::abs(e.value) * 0.01;
  if (!(base > 0)) base = (hi - lo) * 0.01;
  if (!(base > 0) || !std::isfinite(base)) return 1;
  const double mag = std::pow(10.0, std::floor(std::log10(base)));
  for (double m : {1.0, 2.0, 5.0}) {
    if (m * mag >= base) return m * mag;
  }
  return 10 * mag;
}

}  // namespace

void DrawSettingsPanel(AppModel& m, ViewContext& ctx, Rect r) {
  const Palette& p = *ctx.pal;
  const ImVec2 c = BeginPanel(ctx, "settings", "CONTROLLER SETTINGS", r.pos, r.size);
  std::string& selected = m.selected_param;  // UI state, the model's so a scene can set it
  double& edit_SI = m.edit_param_SI;
  const float right = r.pos.x + r.size.x - ctx.Px(12);
  const float width = right - c.x;
  const float line = ctx.fonts.small->FontSize + ctx.Px(4);
  const float bh = std::max(ctx.touch_px, kMinTouch_px);
  // Two lines for the row's name and range, the buttons, two lines for the answer or the warning.
  const float editor_h = 2 * line + ctx.Px(4) + bh + ctx.Px(6) + 2 * line;
  const float table_h = r.pos.y + r.size.y - c.y - editor_h - ctx.Px(8);

  // Sections in the order the table first names them.
  std::vector<std::string> sections;
  for (const ParamEntry& e : m.params()) {
    if (std::find(sections.begin(), sections.end(), e.Section()) == sections.end()) {
      sections.push_back(e.Section());
    }
  }
  // The value, unit, min and max columns as wide as their widest text: the names get the rest.
  float w_value = TextSize(ctx.fonts.bold, "value").x, w_unit = TextSize(ctx.fonts.small, "unit").x;
  float w_range = TextSize(ctx.fonts.small, "max").x;
  for (const ParamEntry& e : m.params()) {
    const DisplayUnit u = DisplayUnitFor(e.unit);
    w_value = std::max(w_value, TextSize(ctx.fonts.bold, Num(e.value * u.per_si).c_str()).x);
    w_unit = std::max(w_unit, TextSize(ctx.fonts.small, u.label.c_str()).x);
    w_range = std::max({w_range, TextSize(ctx.fonts.small, Num(e.min * u.per_si).c_str()).x,
                        TextSize(ctx.fonts.small, Num(e.max * u.per_si).c_str()).x});
  }
  ImGui::SetCursorScreenPos(c);
  if (m.params().empty()) {
    TextAt(ImGui::GetWindowDrawList(), ctx.fonts.body, c, p.text_dim,
           "no parameter table (the daemon's welcome carries it)");
  } else if (ImGui::BeginTable(
                 "params", 5,
                 ImGuiTableFlags_ScrollY | ImGuiTableFlags_RowBg | ImGuiTableFlags_BordersInnerH,
                 ImVec2(width, table_h))) {
    ImGui::TableSetupScrollFreeze(0, 1);
    ImGui::TableSetupColumn("parameter", ImGuiTableColumnFlags_WidthStretch);
    ImGui::TableSetupColumn("value", ImGuiTableColumnFlags_WidthFixed, w_value + ctx.Px(4));
    ImGui::TableSetupColumn("unit", ImGuiTableColumnFlags_WidthFixed, w_unit + ctx.Px(4));
    ImGui::TableSetupColumn("min", ImGuiTableColumnFlags_WidthFixed, w_range + ctx.Px(4));
    ImGui::TableSetupColumn("max", ImGuiTableColumnFlags_WidthFixed, w_range + ctx.Px(4));
    ImGui::PushFont(ctx.fonts.small);
    ImGui::TableHeadersRow();
    ImGui::PopFont();
    const float row_h = kMinTouch_px;
    for (const std::string& section : sections) {
      ImGui::TableNextRow(0, ctx.fonts.bold->FontSize + ctx.Px(10));
      ImGui::TableSetColumnIndex(0);
      TextColoured(ctx.fonts.bold, p.text_dim, (section.empty() ? "(general)" : section).c_str());
      for (const ParamEntry& e : m.params()) {
        if (e.Section() != section) continue;
        const DisplayUnit u = DisplayUnitFor(e.unit);
        ImGui::TableNextRow(0, row_h);
        ImGui::TableSetColumnIndex(0);
        const bool is_sel = selected == e.name;
        ImGui::PushID(e.name.c_str());
        const float y_text = ImGui::GetCursorPosY();
        if (ImGui::Selectable(
                "##row", is_sel,
                ImGuiSelectableFlags_SpanAllColumns | ImGuiSelectableFlags_AllowItemOverlap,
                ImVec2(0, row_h))) {
          selected = e.name;
          edit_SI = e.value;
        }
        RegisterVisibleItem(ctx, "param_row:" + e.name, true);
        ImGui::PopID();
        const float pad_y = (row_h - ctx.fonts.body->FontSize) * 0.5f;
        ImGui::SetCursorPosY(y_text + pad_y);
        // Operator rows in bold: those are the ones the operator screen changes too. A name too
        // long for its column comes in the small font.
        ImFont* name_font = e.technician_only ? ctx.fonts.body : ctx.fonts.bold;
        const float name_w = ImGui::GetContentRegionAvail().x;
        if (TextSize(name_font, e.Key().c_str()).x > name_w) name_font = ctx.fonts.small;
        TextColoured(name_font, p.text, e.Key().c_str());
        const std::string cols[] = {Num(e.value * u.per_si), u.label, Num(e.min * u.per_si),
                                    Num(e.max * u.per_si)};
        for (int i = 0; i < 4; ++i) {
          ImGui::TableSetColumnIndex(i + 1);
          ImGui::SetCursorPosY(y_text + pad_y);
          TextColoured(i == 0 ? ctx.fonts.bold : ctx.fonts.small,
                       i == 0 ? (ctx.link_live ? p.text : p.stale) : p.text_dim, cols[i].c_str());
        }
      }
    }
    ImGui::EndTable();
  }

  // The editor.
  const float ey = r.pos.y + r.size.y - editor_h - ctx.Px(2);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const ParamEntry* e = selected.empty() ? nullptr : m.FindParam(selected);
  const float bw = std::max(ctx.Px(64), kMinTouch_px);
  const float send_w = std::max(ctx.Px(150), kMinTouch_px);
  if (e == nullptr) {
    TextAt(dl, ctx.fonts.body, ImVec2(c.x, ey + ctx.Px(12)), p.text_dim, "tap a row to change it");
    EndPanel();
    return;
  }
  const DisplayUnit u = DisplayUnitFor(e->unit);
  const AppModel::Range allowed = m.AllowedRange(*e);
  if (!std::isfinite(edit_SI)) edit_SI = e->value;
  const double step = StepFor(*e, allowed.lo, allowed.hi);
  const bool enabled = ctx.link_live;
  char buf[200];
  // The range the daemon takes now; "(limits)" when the operator's limits or the value a limit
  // bounds narrow the table's own range.
  std::snprintf(buf, sizeof buf, "%s  allowed %s \xE2\x80\x93 %s %s%s  \xC2\xB7  step %s",
                e->Key().c_str(), Num(allowed.lo * u.per_si).c_str(),
                Num(allowed.hi * u.per_si).c_str(), u.label.c_str(),
                allowed.narrowed ? " (limits)" : "", Num(step * u.per_si).c_str());
  TextAtWrapped(dl, ctx.fonts.small, ImVec2(c.x, ey), p.text_dim, buf, width);
  if (ctx.drawn) ctx.drawn->texts["param_range"] = buf;
  const float y = ey + 2 * line + ctx.Px(4);
  ImGui::SetCursorScreenPos(ImVec2(c.x, y));
  if (TouchButton(ctx, "param_minus", "\xE2\x88\x92", ImVec2(bw, bh), DefaultButton(ctx),
                  enabled && edit_SI > allowed.lo, ctx.fonts.value)) {
    edit_SI = std::clamp(edit_SI - step, allowed.lo, allowed.hi);
  }
  ImGui::SetCursorScreenPos(ImVec2(c.x + bw + ctx.Px(8), y));
  ImGui::PushStyleVar(ImGuiStyleVar_FramePadding,
                      ImVec2(ctx.Px(8), (bh - ImGui::GetFontSize()) * 0.5f));
  ImGui::PushItemWidth(width - 2 * bw - send_w - 3 * ctx.Px(8));
  if (!enabled) ImGui::BeginDisabled();
  // Typed in the shown unit; not clamped: what the daemon would refuse is said before sending,
  // and if sent, the daemon's answer says why.
  double shown = edit_SI * u.per_si;
  if (ImGui::InputDouble("##edit", &shown, 0, 0, "%.6g")) edit_SI = shown / u.per_si;
  if (!enabled) ImGui::EndDisabled();
  ImGui::PopItemWidth();
  ImGui::PopStyleVar();
  ImGui::SetCursorScreenPos(ImVec2(right - send_w - bw - ctx.Px(8), y));
  if (TouchButton(ctx, "param_plus", "+", ImVec2(bw, bh), DefaultButton(ctx),
                  enabled && edit_SI < allowed.hi, ctx.fonts.value)) {
    edit_SI = std::clamp(edit_SI + step, allowed.lo, allowed.hi);
  }
  ImGui::SetCursorScreenPos(ImVec2(right - send_w, y));
  const std::string purpose = "param:" + e->name;
  if (TouchButton(ctx, "param_send", m.Pending(purpose) ? "SENDING" : "SEND", ImVec2(send_w, bh),
                  StateButton(ctx, p.standby), enabled && !m.Pending(purpose))) {
    m.RequestParamAsTyped(e->name, edit_SI, ctx.now_s);
  }
  // Under the buttons: the daemon's answer to the last send, whole; else a warning for a value
  // it would refuse.
  const ImVec2 at(c.x, y + bh + ctx.Px(6));
  std::string answer;
  ImU32 colour = p.text_dim;
  const Feedback* fb = m.FeedbackFor(purpose, ctx.now_s);
  if (fb != nullptr && !fb->pending) {
    answer = fb->ok ? "accepted" : "refused: " + fb->text;
    colour = fb->ok ? p.damping : p.fault;
  } else if (std::isfinite(edit_SI) && !allowed.Contains(edit_SI)) {
    answer = Num(edit_SI * u.per_si) + " " + u.label +
             " is outside the allowed range: the daemon will refuse it";
    colour = p.warning;
  }
  if (!answer.empty()) {
    TextAtWrapped(dl, ctx.fonts.small, at, colour, answer.c_str(), width);
    if (ctx.drawn) ctx.drawn->texts["param_answer"] = answer;
  }
  EndPanel();
}

}  // namespace boomdamp::hmi
