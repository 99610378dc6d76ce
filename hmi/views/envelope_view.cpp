// `boomdamp-hmi report --envelope FILE`: the pumping envelope (issue 18 §3) on one page for the
// technician: the ratio off/on per pose and stroke frequency, the line empty and full side by
// side, in the colours `boomdamp-sim envelope --png` uses (shared/include/boomdamp/
// envelope_colour.hpp), and below it what the page's figures mean for the machine: the worst
// point and the resonance, each with its tip RMS off and on and what stopped the damping there.
#include <algorithm>
#include <cmath>
#include <string>

#include "app/envelope_data.hpp"
#include "boomdamp/envelope_colour.hpp"
#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

namespace {

ImU32 Rgb(unsigned rgb) { return IM_COL32((rgb >> 16) & 0xFF, (rgb >> 8) & 0xFF, rgb & 0xFF, 255); }

std::string RatioText(double r) {
  if (!std::isfinite(r)) return "\xE2\x80\x94";
  return Fmt(r, r >= 10 ? 0 : r >= 1 ? 1 : 2) + "\xC3\x97";
}

std::string PointLine(const EnvelopeData& e, int index, const char* what) {
  if (index < 0 || index >= static_cast<int>(e.cells.size())) {
    return std::string(what) + ": \xE2\x80\x94";
  }
  const EnvelopeCell& c = e.cells[static_cast<std::size_t>(index)];
  std::string s = std::string(what) + ": " + RatioText(c.ratio) + "  " + c.pose + ", line " +
                  (c.filled ? "full" : "empty") + ", " + Fmt(c.frequency_factor, 2) +
                  " f1 = " + Fmt(c.stroke_frequency_hz, 2) + " Hz (" + Fmt(c.rate_m3_h, 0) +
                  " m\xC2\xB3/h); tip RMS " + Fmt(c.tip_rms_off_m, 2) + " m off, " +
                  Fmt(c.tip_rms_on_m, 2) + " m on";
  if (!c.first_fault_on.empty()) s += "; damping stopped by " + c.first_fault_on;
  return s;
}

}  // namespace

void DrawEnvelopeReport(const EnvelopeData& e, ViewContext& ctx, ImVec2 d) {
  const Palette& p = *ctx.pal;
  ImGui::SetNextWindowPos(ImVec2(0, 0));
  ImGui::SetNextWindowSize(d);
  ImGui::Begin(
      "##envelope", nullptr,
      ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoSavedSettings);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const float m = ctx.Px(24);
  float y = m * 0.6f;
  TextAt(dl, ctx.fonts.value, ImVec2(m, y), p.text, "Pumping envelope");
  y += ctx.fonts.value->FontSize + ctx.Px(4);
  std::string sub = "tip RMS damping off / on while pumping";
  if (!e.corner.empty()) sub += "  \xC2\xB7  plant: " + e.corner;
  if (!e.grid.empty()) sub += "  \xC2\xB7  grid: " + e.grid;
  TextAt(dl, ctx.fonts.body, ImVec2(m, y), p.text_dim, sub.c_str());
  y += ctx.fonts.body->FontSize + ctx.Px(6);
  const std::string verdict =
      "worst " + RatioText(e.worst_ratio) + "   at resonance " + RatioText(e.resonant_ratio) +
      "   on never worse than off: " + (e.never_worse ? "yes" : "NO") +
      "   valve saturated at most " + Fmt(100 * e.max_valve_saturated_fraction, 1) +
      " %   end zone " + (e.end_zone_reached ? "REACHED" : "never reached");
  TextAtWrapped(dl, ctx.fonts.bold, ImVec2(m, y), p.text, verdict.c_str(), d.x - 2 * m);
  y += TextSize(ctx.fonts.bold, verdict.c_str(), d.x - 2 * m).y + ctx.Px(18);

  const int rows = static_cast<int>(e.poses.size());
  const int cols = static_cast<int>(e.frequency_factors.size());
  const int panels = static_cast<int>(e.fills.size());
  float label_w = 0;
  for (const std::string& pose : e.poses) {
    label_w = std::max(label_w, TextSize(ctx.fonts.body, pose.c_str()).x);
  }
  label_w += ctx.Px(14);
  const float panel_gap = ctx.Px(28);
  const float footer_h = 3 * ctx.fonts.body->FontSize + ctx.fonts.small->FontSize * 2 + ctx.Px(70);
  const float header_h = ctx.fonts.bold->FontSize + ctx.Px(8);
  const float avail_w = d.x - 2 * m - label_w - (panels - 1) * panel_gap;
  const float cell_w = std::floor(avail_w / std::max(1, panels * cols));
  const float axis_h = 2 * ctx.fonts.small->FontSize + ctx.Px(12);
  const float cell_h =
      std::floor(std::min(cell_w * 0.6f, (d.y - y - header_h - axis_h - footer_h) /
                                             static_cast<float>(std::max(1, rows))));
  const float grid_top = y + header_h;
  for (int pi = 0; pi < panels; ++pi) {
    const bool filled = e.fills[static_cast<std::size_t>(pi)];
    const float x0 = m + label_w + pi * (cols * cell_w + panel_gap);
    const char* title = filled ? "line full of concrete" : "line empty";
    const float tw = TextSize(ctx.fonts.bold, title).x;
    TextAt(dl, ctx.fonts.bold, ImVec2(x0 + (cols * cell_w - tw) / 2, y), p.text, title);
    for (int ri = 0; ri < rows; ++ri) {
      const std::string& pose = e.poses[static_cast<std::size_t>(ri)];
      const float cy = grid_top + ri * cell_h;
      if (pi == 0) {
        const float pw = TextSize(ctx.fonts.body, pose.c_str()).x;
        TextAt(dl, ctx.fonts.body,
               ImVec2(x0 - ctx.Px(10) - pw, cy + (cell_h - ctx.fonts.body->FontSize) / 2), p.text,
               pose.c_str());
      }
      for (int ci = 0; ci < cols; ++ci) {
        const double k = e.frequency_factors[static_cast<std::size_t>(ci)];
        const EnvelopeCell* c = e.Find(pose, filled, k);
        const ImVec2 a(x0 + ci * cell_w + 1, cy + 1),
            b(x0 + (ci + 1) * cell_w - 1, cy + cell_h - 1);
        ImU32 bg = IM_COL32(180, 180, 180, 255);
        std::string label = "\xE2\x80\x94";
        if (c != nullptr && c->run) {
          bg = Rgb(ratio_colour_rgb(c->ratio));
          label = RatioText(c->ratio);
        } else if (c != nullptr && c->reachable) {
          bg = IM_COL32(112, 112, 112, 255);
          label = "error";
        }
        dl->AddRectFilled(a, b, bg);
        const ImU32 ink = IM_COL32(32, 32, 32, 255);
        if (c != nullptr && c->run && !c->first_fault_on.empty()) {
          dl->AddRect(a, b, ink, 0, 0, StrokePx(ctx.Px(3)));  // a fault stopped the damping run
        }
        const ImVec2 ls = TextSize(ctx.fonts.bold, label.c_str());
        TextAt(dl, ctx.fonts.bold, ImVec2((a.x + b.x - ls.x) / 2, a.y + ctx.Px(4)), ink,
               label.c_str());
        if (c != nullptr && c->run) {
          std::string marks = Fmt(c->stroke_frequency_hz, 2) + " Hz";
          if (c->valve_saturated_fraction > 0.01) marks += " sat";
          if (c->end_zone_reached) marks += " end";
          if (!c->first_fault_on.empty()) marks += " F";
          const ImVec2 ms = TextSize(ctx.fonts.small, marks.c_str());
          if (ms.x < cell_w - ctx.Px(4)) {
            TextAt(dl, ctx.fonts.small, ImVec2((a.x + b.x - ms.x) / 2, b.y - ms.y - ctx.Px(3)), ink,
                   marks.c_str());
          }
        }
      }
    }
    const float ay = grid_top + rows * cell_h + ctx.Px(4);
    for (int ci = 0; ci < cols; ++ci) {
      const std::string t = Fmt(e.frequency_factors[static_cast<std::size_t>(ci)], 2);
      const float w = TextSize(ctx.fonts.small, t.c_str()).x;
      TextAt(dl, ctx.fonts.small, ImVec2(x0 + ci * cell_w + (cell_w - w) / 2, ay), p.text_dim,
             t.c_str());
    }
    const char* axis = "stroke frequency / first mode (C blocked)";
    const float aw = TextSize(ctx.fonts.small, axis).x;
    TextAt(dl, ctx.fonts.small,
           ImVec2(x0 + (cols * cell_w - aw) / 2, ay + ctx.fonts.small->FontSize + ctx.Px(2)),
           p.text_dim, axis);
  }

  // What the page says, in the machine's terms.
  float fy = grid_top + rows * cell_h + axis_h + ctx.Px(14);
  const float wrap = d.x - 2 * m;
  for (const std::string& line : {PointLine(e, e.worst_point, "Worst point"),
                                  PointLine(e, e.resonant_point, "At resonance")}) {
    TextAtWrapped(dl, ctx.fonts.body, ImVec2(m, fy), p.text, line.c_str(), wrap);
    fy += TextSize(ctx.fonts.body, line.c_str(), wrap).y + ctx.Px(4);
  }
  // The scale.
  fy += ctx.Px(8);
  const float lw = ctx.Px(300), lh = ctx.Px(14);
  for (int i = 0; i < 150; ++i) {
    const double r = std::pow(10.0, 1.2 * i / 150.0);
    dl->AddRectFilled(ImVec2(m + lw * i / 150.0f, fy), ImVec2(m + lw * (i + 1) / 150.0f, fy + lh),
                      Rgb(ratio_colour_rgb(r)));
  }
  for (const double mark : {1.0, 3.0, 10.0}) {
    const float x = m + static_cast<float>(std::log10(mark) / 1.2) * lw;
    dl->AddLine(ImVec2(x, fy - ctx.Px(2)), ImVec2(x, fy + lh + ctx.Px(2)), p.text,
                StrokePx(ctx.Px(1.5f)));
    const std::string t = RatioText(mark);
    TextAt(dl, ctx.fonts.small,
           ImVec2(x - TextSize(ctx.fonts.small, t.c_str()).x / 2, fy + lh + ctx.Px(3)), p.text_dim,
           t.c_str());
  }
  TextAtWrapped(dl, ctx.fonts.small, ImVec2(m + lw + ctx.Px(20), fy - ctx.Px(2)), p.text_dim,
                "off/on. Grey: the pump cannot stroke that fast. Framed, F: a fault stopped the "
                "damping run (what is left is the held valve). sat: valve saturated > 1 % of the "
                "time. end: the piston in an end zone.",
                d.x - m - (m + lw + ctx.Px(20)));
  ImGui::End();
}

}  // namespace boomdamp::hmi
