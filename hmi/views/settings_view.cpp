// Technician: every parameter of the daemon's table, grouped by its section, with value, unit,
// min and max. Tapping a row selects it; the editor under the table steps or types a new value,
// clamped to the row's range, and sends it.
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
double StepFor(const ParamEntry& e) {
  double base = std::abs(e.value) * 0.01;
  if (!(base > 0)) base = (e.max - e.min) * 0.01;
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
  static std::string selected;  // UI-only: the row the editor works on
  static double edit_value = 0;
  const float right = r.pos.x + r.size.x - ctx.Px(12);
  const float width = right - c.x;
  const float editor_h =
      std::max(ctx.touch_px, kMinTouch_px) + ctx.fonts.small->FontSize + ctx.Px(20);
  const float table_h = r.pos.y + r.size.y - c.y - editor_h - ctx.Px(8);

  // Sections in the order the table first names them.
  std::vector<std::string> sections;
  for (const ParamEntry& e : m.params()) {
    if (std::find(sections.begin(), sections.end(), e.Section()) == sections.end()) {
      sections.push_back(e.Section());
    }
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
    ImGui::TableSetupColumn("parameter", ImGuiTableColumnFlags_WidthStretch, 2.3f);
    ImGui::TableSetupColumn("value", ImGuiTableColumnFlags_WidthStretch, 1.1f);
    ImGui::TableSetupColumn("unit", ImGuiTableColumnFlags_WidthStretch, 1.0f);
    ImGui::TableSetupColumn("min", ImGuiTableColumnFlags_WidthStretch, 0.8f);
    ImGui::TableSetupColumn("max", ImGuiTableColumnFlags_WidthStretch, 0.8f);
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
          edit_value = e.value;
        }
        if (ctx.drawn) {
          const ImVec2 a = ImGui::GetItemRectMin(), b = ImGui::GetItemRectMax();
          ctx.drawn->targets.push_back({"param_row:" + e.name, a.x, a.y, b.x, b.y, true});
        }
        ImGui::PopID();
        const float pad_y = (row_h - ctx.fonts.body->FontSize) * 0.5f;
        ImGui::SetCursorPosY(y_text + pad_y);
        // Operator rows in bold: those are the ones the operator screen changes too.
        const std::string label = "  " + e.Key();
        TextColoured(e.technician_only ? ctx.fonts.body : ctx.fonts.bold, p.text, label.c_str());
        const std::string cols[] = {Num(e.value), e.unit, Num(e.min), Num(e.max)};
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
  const float bh = std::max(ctx.touch_px, kMinTouch_px);
  const float bw = std::max(ctx.Px(64), kMinTouch_px);
  if (e == nullptr) {
    TextAt(dl, ctx.fonts.body, ImVec2(c.x, ey + ctx.Px(12)), p.text_dim, "tap a row to change it");
  } else {
    const double step = StepFor(*e);
    const bool enabled = ctx.link_live;
    char buf[160];
    std::snprintf(buf, sizeof buf, "%s  [%s, %s] %s  step %s", e->name.c_str(), Num(e->min).c_str(),
                  Num(e->max).c_str(), e->unit.c_str(), Num(step).c_str());
    TextAt(dl, ctx.fonts.small, ImVec2(c.x, ey), p.text_dim, buf);
    const float y = ey + ctx.fonts.small->FontSize + ctx.Px(6);
    ImGui::SetCursorScreenPos(ImVec2(c.x, y));
    if (TouchButton(ctx, "param_minus", "\xE2\x88\x92", ImVec2(bw, bh), DefaultButton(ctx), enabled,
                    ctx.fonts.value)) {
      edit_value = std::max(e->min, edit_value - step);
    }
    ImGui::SetCursorScreenPos(ImVec2(c.x + bw + ctx.Px(8), y));
    ImGui::PushStyleVar(ImGuiStyleVar_FramePadding,
                        ImVec2(ctx.Px(8), (bh - ImGui::GetFontSize()) * 0.5f));
    ImGui::PushItemWidth(width - 3 * bw - ctx.Px(150));
    if (!enabled) ImGui::BeginDisabled();
    ImGui::InputDouble("##edit", &edit_value, 0, 0, "%.6g");
    if (!enabled) ImGui::EndDisabled();
    ImGui::PopItemWidth();
    ImGui::PopStyleVar();
    edit_value = std::clamp(edit_value, e->min, e->max);
    ImGui::SetCursorScreenPos(ImVec2(right - bw - ctx.Px(150) - ctx.Px(8), y));
    if (TouchButton(ctx, "param_plus", "+", ImVec2(bw, bh), DefaultButton(ctx), enabled,
                    ctx.fonts.value)) {
      edit_value = std::min(e->max, edit_value + step);
    }
    ImGui::SetCursorScreenPos(ImVec2(right - ctx.Px(150), y));
    const std::string purpose = "param:" + e->name;
    if (TouchButton(ctx, "param_send", m.Pending(purpose) ? "SENDING" : "SEND",
                    ImVec2(ctx.Px(150), bh), StateButton(ctx, p.standby),
                    enabled && !m.Pending(purpose))) {
      m.RequestParam(e->name, edit_value, ctx.now_s);
    }
    if (const Feedback* fb = m.FeedbackFor(purpose, ctx.now_s); fb && !fb->pending) {
      const std::string t = fb->ok ? "accepted" : "refused: " + fb->text;
      const float tx = c.x + TextSize(ctx.fonts.small, buf).x + ctx.Px(16);
      dl->PushClipRect(ImVec2(tx, ey), ImVec2(right, ey + ctx.fonts.small->FontSize + 2), true);
      TextAt(dl, ctx.fonts.small, ImVec2(tx, ey), fb->ok ? p.damping : p.fault, t.c_str());
      dl->PopClipRect();
    }
  }
  EndPanel();
}

}  // namespace boomdamp::hmi
