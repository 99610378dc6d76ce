// `boomdamp-hmi report --db FILE --session N --commissioning`: a session's commissioning (issue
// 17) on one page, from the store's own records. Left, the valve test: every step's opening (as
// eqs. 14-17 compute it from the speed and the pressures) against its command, per sweep, with
// the four edge lines the analysis fitted, the edges it found and the config's - the picture
// that says whether the proposed [valve_curve] is to be believed. Right, the boom test: the
// ringdowns' force as measured and as the identified modes explain it, the modes and the
// suggestion. A technician signs a commissioning off by looking at these, not at the numbers
// alone: a fit that misses the steps, or a model that misses the ringdown, shows at a glance.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "app/commissioning_data.hpp"
#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

namespace {

const char* const kDash = "\xE2\x80\x94";

std::string TestLine(const CommissioningTest& t, const char* what) {
  if (!t.present) return std::string("no ") + what + " in this session";
  std::string s = std::string(what) + " " + t.outcome;
  if (!t.reason.empty()) s += ": " + t.reason;
  s += "  \xC2\xB7  ended at " + Fmt(t.t_s, 1) + " s";
  if (!t.who.empty()) s += " by " + t.who;
  if (t.aborted_after > 0) {
    s += "  \xC2\xB7  " + std::to_string(t.aborted_after) + " later attempt" +
         (t.aborted_after > 1 ? "s" : "") + " aborted (" + t.last_abort_reason + ")";
  }
  return s;
}

std::string BoundsLine(const CommissioningTest& t) {
  if (!t.present) return "";
  return Fmt(t.duration_s, 1) + " s  \xC2\xB7  travel " + Fmt(t.piston_travel_max_m, 1, 1e-3) +
         " of " + Fmt(t.travel_bound_m, 0, 1e-3) + " mm  \xC2\xB7  speed " +
         Fmt(t.piston_speed_max_m_s, 1, 1e-3) + " of " + Fmt(t.speed_bound_m_s, 0, 1e-3) +
         " mm/s  \xC2\xB7  " + std::to_string(t.record_samples) + " samples kept";
}

// Rows of label / value (wrapped inside width), returns the y below them.
float Rows(const ViewContext& ctx, ImVec2 pos, float label_w, float width,
           std::initializer_list<std::pair<const char*, std::string>> rows) {
  ImDrawList* dl = ImGui::GetWindowDrawList();
  float y = pos.y;
  const float value_w = width - label_w;
  for (const auto& [label, value] : rows) {
    TextAt(dl, ctx.fonts.body, ImVec2(pos.x, y), ctx.pal->text_dim, label);
    TextAtWrapped(dl, ctx.fonts.bold, ImVec2(pos.x + label_w, y), ctx.pal->text, value.c_str(),
                  value_w);
    y += std::max(ctx.fonts.body->FontSize, TextSize(ctx.fonts.bold, value.c_str(), value_w).y) +
         ctx.Px(3);
  }
  return y;
}

// A wrapped line of text, returns the y below it.
float Para(ImDrawList* dl, ImFont* font, ImVec2 pos, ImU32 colour, const std::string& text,
           float width) {
  TextAtWrapped(dl, font, pos, colour, text.c_str(), width);
  return pos.y + TextSize(font, text.c_str(), width).y;
}

void VLine(const TimePlot& plot, double x, ImU32 colour, float thick, bool dashed) {
  if (!std::isfinite(x)) return;
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const ImVec2 a = plot.Map(x, 0);
  if (a.x < plot.p0().x || a.x > plot.p1().x) return;
  if (!dashed) {
    dl->AddLine(ImVec2(a.x, plot.p0().y), ImVec2(a.x, plot.p1().y), colour, thick);
    return;
  }
  const float dash = 6 * thick;
  for (float y = plot.p0().y; y < plot.p1().y; y += 2 * dash) {
    dl->AddLine(ImVec2(a.x, y), ImVec2(a.x, std::min(y + dash, plot.p1().y)), colour, thick);
  }
}

void DrawValve(const CommissioningData& c, ViewContext& ctx, ImVec2 p0, ImVec2 p1) {
  const Palette& p = *ctx.pal;
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const ValvePicture& v = c.valve;
  float y = p0.y;
  TextAt(dl, ctx.fonts.bold, ImVec2(p0.x, y), p.text,
         "Valve test: opening against command, per sweep");
  y += ctx.fonts.bold->FontSize + ctx.Px(4);
  const float w = p1.x - p0.x;
  y = Para(dl, ctx.fonts.body, ImVec2(p0.x, y), p.text_dim, TestLine(c.valve_test, "valve test"),
           w);
  y = Para(dl, ctx.fonts.small, ImVec2(p0.x, y), p.text_dim, BoundsLine(c.valve_test), w) +
      ctx.Px(10);
  const float plot_h = (p1.y - y) * 0.46f;
  const ImVec2 a(p0.x + ctx.Px(56), y), b(p1.x, y + plot_h);
  // The commands the test went through, with a margin; the openings they gave.
  double x_lo = -0.1, x_hi = 0.1, o_lo = -0.02, o_hi = 0.02;
  for (std::size_t i = 0; i < v.command.size(); ++i) {
    x_lo = std::min(x_lo, v.command[i]);
    x_hi = std::max(x_hi, v.command[i]);
    o_lo = std::min(o_lo, v.opening[i]);
    o_hi = std::max(o_hi, v.opening[i]);
  }
  x_lo -= 0.01, x_hi += 0.01;
  const double o_pad = 0.1 * (o_hi - o_lo);
  o_lo -= o_pad, o_hi += o_pad;
  NiceRange(&o_lo, &o_hi, 5);
  TimePlot plot(ctx, a, b, x_lo, x_hi, o_lo, o_hi);
  plot.XyAxes(
      "opening (eqs. 14\xE2\x80\x93"
      "17, from the speed)",
      "");
  plot.HLine(0, p.text_dim, ctx.Px(1), false);
  const float thick = StrokePx(ctx.Px(2));
  // The config's curve (what the daemon compensated with) and the proposed one.
  if (!v.config_command.empty()) {
    plot.Line(v.config_command.data(), v.config_opening.data(), v.config_command.size(),
              sizeof(double), p.text_dim, thick);
  }
  if (!v.proposed_command.empty()) {
    plot.Line(v.proposed_command.data(), v.proposed_opening.data(), v.proposed_command.size(),
              sizeof(double), p.damping, thick);
  }
  VLine(plot, v.config_edge_positive, p.text_dim, thick, true);
  VLine(plot, v.config_edge_negative, p.text_dim, thick, true);
  VLine(plot, v.edge_positive, p.damping, thick, false);
  VLine(plot, v.edge_negative, p.damping, thick, false);
  // The edge lines: from the edge to the farthest step of their sweep.
  const ImU32 sweep_colour[4] = {p.force, p.v_set, p.v_set, p.force};
  for (int s = 0; s < 4; ++s) {
    const ValvePicture::Line& l = v.lines[s];
    if (!l.ok) continue;
    double far = l.edge;
    for (std::size_t i = 0; i < v.command.size(); ++i) {
      if (v.sweep[i] == s && v.used[i]) {
        far = (s == 0 || s == 3) ? std::max(far, v.command[i]) : std::min(far, v.command[i]);
      }
    }
    const double xs[2] = {l.edge, far}, ys[2] = {0, l.slope * (far - l.edge)};
    plot.Line(xs, ys, 2, sizeof(double), sweep_colour[s], std::max(1.0f, ctx.Px(1)));
  }
  // The steps: filled rising, hollow falling; dim where the fit did not take them.
  dl->PushClipRect(a, b, true);
  for (std::size_t i = 0; i < v.command.size(); ++i) {
    const ImVec2 q = plot.Map(v.command[i], v.opening[i]);
    const int s = std::clamp(v.sweep[i], 0, 3);
    const ImU32 col = v.used[i] ? sweep_colour[s] : p.text_dim;
    if (s <= 1) {
      dl->AddCircleFilled(q, ctx.Px(3.5f), col);
    } else {
      dl->AddCircle(q, ctx.Px(4.5f), col, 0, StrokePx(ctx.Px(1.5f)));
    }
  }
  dl->PopClipRect();
  float ry = Para(dl, ctx.fonts.small, ImVec2(a.x, b.y + ctx.fonts.small->FontSize + ctx.Px(6)),
                  p.text_dim,
                  "command  \xC2\xB7  dots: rising sweeps, rings: falling (grey: not on an edge "
                  "line)  \xC2\xB7  green: the measured edges and the proposed curve  \xC2\xB7  "
                  "grey: the config's",
                  b.x - a.x) +
             ctx.Px(10);
  if (!c.valve_test.present) return;
  if (!v.ok) {
    TextAtWrapped(dl, ctx.fonts.bold, ImVec2(p0.x, ry), p.fault,
                  ("no valve curve: " + c.valve_test.reason).c_str(), p1.x - p0.x);
    return;
  }
  const double cfg_db = 0.5 * (v.config_edge_positive - v.config_edge_negative);
  const double cfg_null = 0.5 * (v.config_edge_positive + v.config_edge_negative);
  Rows(ctx, ImVec2(p0.x, ry), ctx.Px(215), w,
       {{"dead band", Fmt(v.dead_band, 4) + "   (config " + Fmt(cfg_db, 4) + ")"},
        {"hydraulic null", Fmt(v.offset, 4) + "   (config " + Fmt(cfg_null, 4) + ")"},
        {"hysteresis", Fmt(v.hysteresis, 4)},
        {"edge gains",
         "P\xE2\x86\x92"
         "A " +
             Fmt(v.gain_positive, 3) +
             ", A\xE2\x86\x92"
             "T " +
             Fmt(v.gain_negative, 3)},
        {"proposed curve", "boomdampctl commission valve"}});
}

// The ringdowns, measured and modelled; a gap in time (the pulse between them) is not drawn
// across.
void DrawRingdown(const BoomPicture& b, TimePlot& plot, const std::vector<double>& y_N,
                  ImU32 colour, float thick) {
  const std::size_t n = b.t_s.size();
  if (n < 2) return;
  const double step = b.t_s[1] - b.t_s[0];
  std::vector<double> kN;
  std::size_t start = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (i + 1 < n && b.t_s[i + 1] - b.t_s[i] <= 3 * step) continue;
    kN.clear();
    for (std::size_t k = start; k <= i; ++k) kN.push_back(y_N[k] * 1e-3);
    plot.Line(b.t_s.data() + start, kN.data(), kN.size(), sizeof(double), colour, thick);
    start = i + 1;
  }
}

void DrawBoom(const CommissioningData& c, ViewContext& ctx, ImVec2 p0, ImVec2 p1) {
  const Palette& p = *ctx.pal;
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const BoomPicture& b = c.boom;
  float y = p0.y;
  TextAt(dl, ctx.fonts.bold, ImVec2(p0.x, y), p.text,
         "Boom test: ringdown force, measured and identified");
  y += ctx.fonts.bold->FontSize + ctx.Px(4);
  const float w = p1.x - p0.x;
  y = Para(dl, ctx.fonts.body, ImVec2(p0.x, y), p.text_dim, TestLine(c.boom_test, "boom test"), w);
  y = Para(dl, ctx.fonts.small, ImVec2(p0.x, y), p.text_dim, BoundsLine(c.boom_test), w) +
      ctx.Px(10);
  const float plot_h = (p1.y - y) * 0.46f;
  const ImVec2 a(p0.x + ctx.Px(56), y), e(p1.x, y + plot_h);
  double t0 = 0, t1 = 1, lo = -1, hi = 1;
  if (!b.t_s.empty()) {
    t0 = b.t_s.front(), t1 = b.t_s.back();
    lo = 1e300, hi = -1e300;
    for (std::size_t i = 0; i < b.t_s.size(); ++i) {
      lo = std::min({lo, b.force_N[i] * 1e-3, b.force_model_N[i] * 1e-3});
      hi = std::max({hi, b.force_N[i] * 1e-3, b.force_model_N[i] * 1e-3});
    }
    NiceRange(&lo, &hi, 5);
  }
  TimePlot plot(ctx, a, e, t0, t1, lo, hi);
  plot.Axes("kN (rod force)", 0, false);
  if (!b.t_s.empty()) {
    DrawRingdown(b, plot, b.force_N, p.force, std::max(1.0f, ctx.Px(3)));
    DrawRingdown(b, plot, b.force_model_N, p.damping, std::max(1.0f, ctx.Px(1.5f)));
  }
  float ry = Para(dl, ctx.fonts.small, ImVec2(a.x, e.y + ctx.fonts.small->FontSize + ctx.Px(6)),
                  p.text_dim,
                  "time into the test (the two ringdowns after their pulses)  \xC2\xB7  blue, "
                  "wide: the strain gauges  \xC2\xB7  green, thin: the identified modes",
                  e.x - a.x) +
             ctx.Px(10);
  if (!c.boom_test.present) return;
  if (!b.ok) {
    TextAtWrapped(dl, ctx.fonts.bold, ImVec2(p0.x, ry), p.fault,
                  ("no boom model: " + c.boom_test.reason).c_str(), p1.x - p0.x);
    return;
  }
  std::string modes, zetas;
  for (std::size_t i = 0; i < b.frequencies_hz.size() && i < 4; ++i) {
    modes += (i ? ", " : "") + Fmt(b.frequencies_hz[i], 3);
    if (i < b.damping_ratios.size()) zetas += (i ? ", " : "") + Fmt(b.damping_ratios[i], 3);
  }
  std::string suggestion = kDash;
  if (b.suggestion_ok) {
    suggestion = Fmt(b.c_N_per_m, 0, 1e3) + " kN/m, " + Fmt(b.d_Ns_per_m, 0, 1e3) +
                 " kN\xC2\xB7s/m" + (b.on_limit ? " (on a limit)" : "");
  } else if (!b.suggestion_reason.empty()) {
    suggestion += " " + b.suggestion_reason;
  }
  std::string applied = "no";
  if (c.discarded) {
    applied = "no: discarded at " + Fmt(c.discarded_t_s, 1) + " s by " + c.discarded_who;
  }
  if (c.applied) {
    applied = "at " + Fmt(c.applied_t_s, 1) + " s by " + c.applied_who + ": c " +
              Fmt(c.applied_c_N_per_m, 0, 1e3) + ", d " + Fmt(c.applied_d_Ns_per_m, 0, 1e3);
  }
  Rows(ctx, ImVec2(p0.x, ry), ctx.Px(215), w,
       {{"modes (C blocked)", modes + " Hz"},
        {"damping ratios \xCE\xB6", zetas},
        {"fit R\xC2\xB2", Fmt(b.fit_quality, 3) + " ringdown, " + Fmt(b.model_fit_quality, 3) +
                              " record (swing " + Fmt(b.force_swing_N, 1, 1e3) + " kN, noise " +
                              Fmt(b.noise_N, 2, 1e3) + ")"},
        {"suggested c, d", suggestion},
        {"settle predicted", Fmt(b.predicted_settle_s, 2) + " s  (" + Fmt(b.decay_rate_1_s, 2) +
                                 " 1/s; with today's c, d " + Fmt(b.current_decay_rate_1_s, 2) +
                                 " 1/s)"},
        {"applied", applied}});
}

}  // namespace

void DrawCommissioningReport(const CommissioningData& c, ViewContext& ctx, ImVec2 d) {
  const Palette& p = *ctx.pal;
  ImGui::SetNextWindowPos(ImVec2(0, 0));
  ImGui::SetNextWindowSize(d);
  ImGui::Begin(
      "##commissioning_report", nullptr,
      ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoSavedSettings);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const float m = ctx.Px(24);
  float y = m * 0.6f;
  const std::string title = "Commissioning \xC2\xB7 session #" + std::to_string(c.session);
  TextAt(dl, ctx.fonts.value, ImVec2(m, y), p.text, title.c_str());
  y += ctx.fonts.value->FontSize + ctx.Px(4);
  const std::string sub = "machine " + c.machine + "  \xC2\xB7  config " + c.config_file +
                          "  \xC2\xB7  " + std::to_string(c.rows) + " commissioning records";
  TextAt(dl, ctx.fonts.body, ImVec2(m, y), p.text_dim, sub.c_str());
  y += ctx.fonts.body->FontSize + ctx.Px(18);
  if (c.rows == 0) {
    TextAt(dl, ctx.fonts.value, ImVec2(m, d.y * 0.4f), p.fault, "no commissioning in this session");
    ImGui::End();
    return;
  }
  const float col_w = (d.x - 2 * m - ctx.Px(48)) * 0.5f;
  DrawValve(c, ctx, ImVec2(m, y), ImVec2(m + col_w, d.y - m));
  DrawBoom(c, ctx, ImVec2(m + col_w + ctx.Px(48), y), ImVec2(d.x - m, d.y - m));
  ImGui::End();
}

}  // namespace boomdamp::hmi
