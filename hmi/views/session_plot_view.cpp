// A recorded session's rod force with its damping episodes shaded (on: green, off: grey), and the
// KPIs of its longest on and off episodes computed from the trace.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

void DrawSessionForce(const ViewContext& ctx, const SessionData& s, ImVec2 p0, ImVec2 p1,
                      double t0_s, double t1_s, double y_lo_kN, double y_hi_kN, bool shade_episodes,
                      double t_ref_s, double data_t0_s, double data_t1_s) {
  const Palette& p = *ctx.pal;
  TimePlot plot(ctx, p0, p1, t0_s, t1_s, y_lo_kN, y_hi_kN);
  if (shade_episodes) {
    for (const Episode& e : FindEpisodes(s.samples)) {
      plot.VSpan(e.t0_s, e.t1_s, e.damping_on ? p.episode_on : p.episode_off);
    }
  }
  plot.Axes("kN", t_ref_s, false);
  const double from_s = std::max(t0_s, data_t0_s), to_s = std::min(t1_s, data_t1_s);
  // Only the samples inside the window, at most ~2 per pixel: a long session has millions.
  const auto lo = std::lower_bound(s.samples.begin(), s.samples.end(), from_s,
                                   [](const SessionSample& a, double t) { return a.t_s < t; });
  const auto hi = std::upper_bound(s.samples.begin(), s.samples.end(), to_s,
                                   [](double t, const SessionSample& a) { return t < a.t_s; });
  const std::size_t n = static_cast<std::size_t>(hi - lo);
  if (n < 2) return;
  const std::size_t max_pts = static_cast<std::size_t>(std::max(2.0f, 2 * (p1.x - p0.x)));
  // Decimate by min/max pairs per bucket so that peaks survive.
  std::vector<double> t, y;
  if (n <= max_pts) {
    for (auto it = lo; it != hi; ++it) t.push_back(it->t_s), y.push_back(it->force_N * 1e-3);
  } else {
    const std::size_t buckets = max_pts / 2;
    for (std::size_t b = 0; b < buckets; ++b) {
      const std::size_t i0 = b * n / buckets, i1 = std::max(i0 + 1, (b + 1) * n / buckets);
      auto mn = lo + static_cast<std::ptrdiff_t>(i0), mx = mn;
      for (auto it = mn; it != lo + static_cast<std::ptrdiff_t>(i1); ++it) {
        if (it->force_N < mn->force_N) mn = it;
        if (it->force_N > mx->force_N) mx = it;
      }
      const auto first = mn->t_s <= mx->t_s ? mn : mx, second = mn->t_s <= mx->t_s ? mx : mn;
      t.push_back(first->t_s), y.push_back(first->force_N * 1e-3);
      t.push_back(second->t_s), y.push_back(second->force_N * 1e-3);
    }
  }
  plot.Line(t.data(), y.data(), t.size(), sizeof(double), p.force, std::max(1.5f, ctx.Px(2)));
}

void DrawSessionPlotPanel(AppModel& m, ViewContext& ctx, Rect r) {
  const Palette& p = *ctx.pal;
  char title[64];
  if (m.session()) {
    std::snprintf(title, sizeof title, "SESSION #%lld  \xC2\xB7  force",
                  static_cast<long long>(m.session()->summary.id));
  } else {
    std::snprintf(title, sizeof title, "SESSION  \xC2\xB7  force");
  }
  const ImVec2 c = BeginPanel(ctx, "session_plot", title, r.pos, r.size);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  if (!m.session() || m.session()->samples.size() < 2) {
    const char* msg = m.Pending("session") ? "loading\xE2\x80\xA6" : "tap a session above";
    if (const Feedback* fb = m.FeedbackFor("session", ctx.now_s); fb && !fb->pending && !fb->ok) {
      msg = "the daemon refused the session";
    }
    TextAt(dl, ctx.fonts.body, c, p.text_dim, msg);
    EndPanel();
    return;
  }
  const SessionData& s = *m.session();
  double lo = 1e300, hi = -1e300;
  for (const SessionSample& x : s.samples)
    lo = std::min(lo, x.force_N), hi = std::max(hi, x.force_N);
  lo *= 1e-3, hi *= 1e-3;
  NiceRange(&lo, &hi, 5);
  // KPI line: the largest free decay off and on (what the report compares), "—" and the reason
  // for a kind without one; one line each where both do not fit on one.
  const EpisodeComparison& cmp = m.session_analysis()->comparison;
  std::vector<std::string> parts;
  for (bool on : {false, true}) {
    if ((on ? cmp.on : cmp.off) == nullptr) continue;
    const EpisodeKpis& k = on ? cmp.on_kpis : cmp.off_kpis;
    char buf[160];
    if (!k.valid) {
      std::snprintf(buf, sizeof buf, "%s: \xE2\x80\x94 %s", on ? "ON" : "OFF", k.reason.c_str());
    } else {
      const std::string settle = k.settled
                                     ? Fmt(k.settle_time_s, 1) + " s"
                                     : "\xE2\x89\x88" + Fmt(k.settle_estimate_s, 1) + " s (est.)";
      std::snprintf(buf, sizeof buf, "%s: \xC2\xB1%s kN, settle %s, \xCE\xB6 %s", on ? "ON" : "OFF",
                    Fmt(k.amplitude_N, 1, 1e3).c_str(), settle.c_str(),
                    Fmt(k.damping_ratio, 2).c_str());
    }
    parts.push_back(buf);
  }
  const float right = r.pos.x + r.size.x - ctx.Px(12);
  std::string joined;
  for (const std::string& x : parts) joined += (joined.empty() ? "" : "   ") + x;
  float kpi_y = c.y;
  if (TextSize(ctx.fonts.small, joined.c_str()).x <= right - c.x) {
    TextAt(dl, ctx.fonts.small, ImVec2(c.x, kpi_y), p.text, joined.c_str());
    kpi_y += ctx.fonts.small->FontSize;
  } else {
    for (const std::string& x : parts) {
      TextAt(dl, ctx.fonts.small, ImVec2(c.x, kpi_y), p.text, x.c_str());
      kpi_y += ctx.fonts.small->FontSize;
    }
  }
  const ImVec2 p0(c.x + ctx.Px(56), kpi_y + ctx.Px(8));
  const ImVec2 p1(right, r.pos.y + r.size.y - ctx.fonts.small->FontSize - ctx.Px(10));
  DrawSessionForce(ctx, s, p0, p1, s.samples.front().t_s, s.samples.back().t_s, lo, hi, true, 0);
  EndPanel();
}

}  // namespace boomdamp::hmi
