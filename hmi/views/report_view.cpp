// `boomdamp-hmi report`: one page per session, like the paper's Figs. 15 (off) and 14 (on) side
// by side. The largest free decay of each kind (session_data.hpp: CompareEpisodes) is plotted from
// just before its peak over the same duration and force range, so that the two swings compare at
// a glance, with the band it settles into; the page says what it compared and why (or why not),
// and the daemon's own KPI records are summarised below.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

namespace {

constexpr int kKpiRows = 7;

// One decay's figures, or "—" and the reason there is none.
void KpiBlock(const ViewContext& ctx, ImVec2 pos, float width, const EpisodeKpis& k,
              const Episode* e) {
  const Palette& p = *ctx.pal;
  ImDrawList* dl = ImGui::GetWindowDrawList();
  if (e == nullptr) {
    TextAt(dl, ctx.fonts.body, pos, p.text_dim, "no such episode in this session");
    return;
  }
  const std::string dash = "\xE2\x80\x94";
  std::string settle;
  if (!k.valid) {
    settle = dash;
  } else if (k.settled) {
    settle = Fmt(k.settle_time_s, 1) + " s";
  } else {
    settle = "not within the episode; \xE2\x89\x88" + Fmt(k.settle_estimate_s, 1) +
             " s from its decay rate";
  }
  std::string zeta = Fmt(k.damping_ratio, 3);
  if (std::isfinite(k.frequency_hz)) zeta += "  at " + Fmt(k.frequency_hz, 2) + " Hz";
  const std::pair<const char*, std::string> rows[kKpiRows] = {
      {"episode", Fmt(e->t0_s, 1) + " \xE2\x80\x93 " + Fmt(e->t1_s, 1) + " s"},
      {"free decay", k.valid ? Fmt(k.decay_t0_s, 1) + " \xE2\x80\x93 " + Fmt(k.decay_t1_s, 1) + " s"
                             : dash + " " + k.reason},
      {"static force", k.valid ? Fmt(k.static_force_N, 1, 1e3) + " kN" : dash},
      {"amplitude", k.valid ? "\xC2\xB1" + Fmt(k.amplitude_N, 1, 1e3) + " kN" : dash},
      {"settle band", k.valid
                          ? "\xC2\xB1" + Fmt(k.band_N, 1, 1e3) + " kN" +
                                (k.band_is_noise ? " (the gauges' noise)" : " (5 % of the swing)")
                          : dash},
      {"settle", settle},
      {"damping ratio \xCE\xB6", k.valid ? zeta : dash},
  };
  float y = pos.y;
  const float x_val = pos.x + ctx.Px(200);
  for (const auto& [label, value] : rows) {
    TextAt(dl, ctx.fonts.body, ImVec2(pos.x, y), p.text_dim, label);
    TextAtWrapped(dl, ctx.fonts.bold, ImVec2(x_val, y), p.text, value.c_str(),
                  pos.x + width - x_val);
    y += ctx.fonts.body->FontSize + ctx.Px(3);
  }
}

}  // namespace

void DrawReport(const SessionData& s, ViewContext& ctx, ImVec2 d) {
  const Palette& p = *ctx.pal;
  ImGui::SetNextWindowPos(ImVec2(0, 0));
  ImGui::SetNextWindowSize(d);
  ImGui::Begin(
      "##report", nullptr,
      ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoSavedSettings);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const float m = ctx.Px(24);
  char buf[256];
  std::snprintf(buf, sizeof buf, "Session #%lld", static_cast<long long>(s.summary.id));
  TextAt(dl, ctx.fonts.value, ImVec2(m, m * 0.6f), p.text, buf);
  std::snprintf(buf, sizeof buf, "started %s  \xC2\xB7  %.1f s  \xC2\xB7  %zu samples  %s",
                s.summary.started.c_str(),
                s.samples.empty() ? 0.0 : s.samples.back().t_s - s.samples.front().t_s,
                s.samples.size(), s.summary.note.c_str());
  TextAt(dl, ctx.fonts.body, ImVec2(m, m * 0.6f + ctx.fonts.value->FontSize + ctx.Px(4)),
         p.text_dim, buf);
  if (s.samples.size() < 2) {
    TextAt(dl, ctx.fonts.value, ImVec2(m, d.y * 0.4f), p.fault, "no telemetry in this session");
    ImGui::End();
    return;
  }
  double lo = 1e300, hi = -1e300;
  for (const SessionSample& x : s.samples)
    lo = std::min(lo, x.force_N), hi = std::max(hi, x.force_N);
  lo *= 1e-3, hi *= 1e-3;
  NiceRange(&lo, &hi, 5);

  // Overview: the whole session, episodes shaded.
  float y = m * 0.6f + ctx.fonts.value->FontSize + ctx.fonts.body->FontSize + ctx.Px(24);
  TextAt(dl, ctx.fonts.bold, ImVec2(m, y), p.text,
         "Whole session: rod force, damping on (green) and off (grey)");
  y += ctx.fonts.bold->FontSize + ctx.Px(6);
  const float overview_h = d.y * 0.10f;
  const float left = m + ctx.Px(60);
  DrawSessionForce(ctx, s, ImVec2(left, y), ImVec2(d.x - m, y + overview_h), s.samples.front().t_s,
                   s.samples.back().t_s, lo, hi, true, 0);
  y += overview_h + ctx.fonts.small->FontSize + ctx.Px(24);

  // Off and on side by side over a common duration: each free decay from a few seconds before
  // its peak (the push), or the episode from its start where it has none.
  const std::vector<Episode> eps = FindEpisodes(s.samples);
  const EpisodeComparison cmp = CompareEpisodes(s.samples, eps);
  const auto plot_from = [](const Episode* e, const EpisodeKpis& k) {
    return k.valid ? std::max(e->t0_s, k.decay_t0_s - 5.0) : e->t0_s;
  };
  double span = 0;
  for (int i = 0; i < 2; ++i) {
    const Episode* e = i == 0 ? cmp.off : cmp.on;
    const EpisodeKpis& k = i == 0 ? cmp.off_kpis : cmp.on_kpis;
    if (e == nullptr) continue;
    span = std::max(span, (k.valid ? k.decay_t1_s : e->t1_s) - plot_from(e, k));
  }
  span = std::min(span, 60.0);
  const float col_w = (d.x - 2 * m - ctx.Px(40)) * 0.5f;
  const float plot_h = d.y * 0.16f;
  float kpi_bottom = y;
  for (int i = 0; i < 2; ++i) {
    const Episode* e = i == 0 ? cmp.off : cmp.on;
    const EpisodeKpis& k = i == 0 ? cmp.off_kpis : cmp.on_kpis;
    const float x = m + i * (col_w + ctx.Px(40));
    TextAt(dl, ctx.fonts.bold, ImVec2(x, y), i == 0 ? p.text : p.damping,
           i == 0 ? "Damping OFF (cf. Fig. 15)" : "Damping ON (cf. Fig. 14)");
    const ImVec2 p0(x + ctx.Px(60), y + ctx.fonts.bold->FontSize + ctx.Px(8));
    const ImVec2 p1(x + col_w, p0.y + plot_h);
    if (e != nullptr && span > 0) {
      const double t0 = plot_from(e, k);
      DrawSessionForce(ctx, s, p0, p1, t0, t0 + span, lo, hi, false, t0, t0, e->t1_s);
      if (k.valid) {
        // The band it settles into and the decay's start.
        TimePlot marks(ctx, p0, p1, t0, t0 + span, lo, hi);
        marks.HBand((k.static_force_N - k.band_N) * 1e-3, (k.static_force_N + k.band_N) * 1e-3,
                    p.band);
        marks.VSpan(k.decay_t0_s, k.decay_t0_s + span * 0.004, p.text_dim);
      }
    } else {
      TimePlot empty(ctx, p0, p1, 0, 1, lo, hi);
      empty.Axes("kN", 0, false);
    }
    const float ky = p1.y + ctx.fonts.small->FontSize + ctx.Px(16);
    KpiBlock(ctx, ImVec2(x, ky), col_w, k, e);
    kpi_bottom = ky + kKpiRows * (ctx.fonts.body->FontSize + ctx.Px(3));
  }
  // The comparison, what it compares and why, and what the daemon itself recorded.
  float by = kpi_bottom + ctx.Px(12);
  if (std::isfinite(cmp.amplitude_off_on) && std::isfinite(cmp.settle_off_on)) {
    std::snprintf(buf, sizeof buf, "amplitude off/on %.1f\xC3\x97   settle off/on %.1f\xC3\x97%s",
                  cmp.amplitude_off_on, cmp.settle_off_on,
                  cmp.settle_estimated ? " (from a decay rate)" : "");
    TextAt(dl, ctx.fonts.bold, ImVec2(m, by), p.text, buf);
    by += ctx.fonts.bold->FontSize + ctx.Px(6);
  }
  TextAtWrapped(dl, ctx.fonts.body, ImVec2(m, by), p.text, cmp.why.c_str(), d.x - 2 * m);
  by += TextSize(ctx.fonts.body, cmp.why.c_str(), d.x - 2 * m).y + ctx.Px(8);
  if (!s.kpis.empty()) {
    const SessionKpi& k = s.kpis.back();
    std::snprintf(buf, sizeof buf,
                  "daemon KPIs: %zu damping episodes; last (%.1f \xE2\x80\x93 %.1f s): amplitude "
                  "\xC2\xB1%s \xE2\x86\x92 \xC2\xB1%s kN, decay %s s, \xCE\xB6 %s",
                  s.kpis.size(), k.start_t_s, k.end_t_s, Fmt(k.amplitude_start_N, 1, 1e3).c_str(),
                  Fmt(k.amplitude_end_N, 1, 1e3).c_str(), Fmt(k.decay_time_s, 1).c_str(),
                  Fmt(k.damping_ratio, 3).c_str());
  } else {
    std::snprintf(buf, sizeof buf, "daemon KPIs: none recorded in this session");
  }
  TextAt(dl, ctx.fonts.body, ImVec2(m, by), p.text_dim, buf);
  ImGui::End();
}

}  // namespace boomdamp::hmi
