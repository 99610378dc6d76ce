// The damping KPIs the daemon computes live: force amplitude, decay time, damping ratio.
#include <cmath>
#include <cstdio>
#include <limits>

#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

void DrawKpiPanel(AppModel& m, ViewContext& ctx, Rect r) {
  const Palette& p = *ctx.pal;
  const ImVec2 c = BeginPanel(ctx, "kpi", "DAMPING KPIs", r.pos, r.size);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const Kpis& k = m.kpis();
  const ImU32 col = ctx.live ? p.text : p.stale;
  struct Row {
    const char* label;
    std::string value;
    const char* unit;
  };
  // Decay time and damping ratio only of a free decay; else "—" and the daemon's reason.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Row rows[] = {
      {"amplitude", (std::isfinite(k.amplitude_N) ? "\xC2\xB1" : "") + Fmt(k.amplitude_N, 1, 1e3),
       "kN"},
      {"decay time", Fmt(k.valid ? k.decay_time_s : nan, 1), "s"},
      {"damping \xCE\xB6", Fmt(k.valid ? k.damping_ratio : nan, 2), ""},
  };
  const bool why = !k.valid && ctx.live;
  const float x_val = r.pos.x + r.size.x - ctx.Px(12);
  const char* why_text = KpiReasonText(k.reason);
  const float why_h = why ? TextSize(ctx.fonts.small, why_text, x_val - c.x).y + ctx.Px(4) : 0;
  const float avail = r.pos.y + r.size.y - c.y - ctx.Px(8) - why_h;
  const float row_h = std::min(avail / 3.0f, ctx.fonts.value->FontSize + ctx.Px(14));
  float y = c.y;
  for (const Row& row : rows) {
    TextAt(dl, ctx.fonts.body, ImVec2(c.x, y + (row_h - ctx.fonts.body->FontSize) * 0.5f),
           p.text_dim, row.label);
    const float unit_w = row.unit[0] ? TextSize(ctx.fonts.body, row.unit).x + ctx.Px(6) : 0;
    const ImVec2 vs = TextSize(ctx.fonts.value, row.value.c_str());
    TextAt(dl, ctx.fonts.value, ImVec2(x_val - unit_w - vs.x, y + (row_h - vs.y) * 0.5f), col,
           row.value.c_str());
    if (row.unit[0]) {
      TextAt(dl, ctx.fonts.body,
             ImVec2(x_val - unit_w + ctx.Px(6), y + (row_h - ctx.fonts.body->FontSize) * 0.5f),
             p.text_dim, row.unit);
    }
    y += row_h;
  }
  if (why) {
    // A narrow panel: the words wrap rather than run out of it.
    TextAtWrapped(dl, ctx.fonts.small, ImVec2(c.x, y + ctx.Px(2)), p.text_dim, why_text,
                  x_val - c.x);
  }
  EndPanel();
}

}  // namespace boomdamp::hmi
