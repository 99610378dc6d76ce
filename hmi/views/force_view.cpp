// Rod force over the last 30 s (or, one tap away, the last 10 minutes), in kN, with the static
// load (the window's mean) and the +-5 % band around it: inside the band the boom is calm. Shaded
// where damping was on (green), paused (amber) or faulted (red), so that a swing can be read
// against what the damping did; a link outage is a gap in the line. Greyed, and labelled, when
// not live.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "views.hpp"
#include "widgets.hpp"

namespace boomdamp::hmi {

namespace {
// "30 s", "10 min": a window's length as the title and its switch say it.
std::string SpanText(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, s >= 120 ? "%.0f min" : "%.0f s", s >= 120 ? s / 60 : s);
  return buf;
}
}  // namespace

void DrawForcePanel(AppModel& m, ViewContext& ctx, Rect r) {
  const Palette& p = *ctx.pal;
  const double window_s = m.force_trend ? m.config().trend_s : m.config().history_s;
  const std::string span = SpanText(window_s);
  // The title, the window switch and the value share the top line; a narrow panel gets the
  // short title.
  const std::string now_kN = Fmt(m.rod_force_N(), 1, 1e3) + " kN";
  const ImVec2 vs = TextSize(ctx.fonts.value, now_kN.c_str());
  const float pad = ctx.Px(12);
  const float bw = std::max(ctx.Px(96), kMinTouch_px);
  char title[96];
  std::snprintf(title, sizeof title, "ACTUATOR FORCE  \xC2\xB7  last %s", span.c_str());
  if (TextSize(ctx.fonts.bold, title).x > r.size.x - 2 * pad - vs.x - 2 * ctx.Px(14) - bw) {
    std::snprintf(title, sizeof title, "FORCE  \xC2\xB7  %s", span.c_str());
  }
  const ImVec2 c = BeginPanel(ctx, "force", title, r.pos, r.size);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const ImU32 data_col = ctx.live ? p.text : p.stale;

  // Current value, top right, big.
  TextAt(dl, ctx.fonts.value, ImVec2(r.pos.x + r.size.x - pad - vs.x, r.pos.y + ctx.Px(4)),
         data_col, now_kN.c_str());
  // The window switch, left of the value: 30 s <-> 10 min.
  {
    const std::string other = SpanText(m.force_trend ? m.config().history_s : m.config().trend_s);
    ImGui::SetCursorScreenPos(
        ImVec2(r.pos.x + r.size.x - pad - vs.x - ctx.Px(14) - bw, r.pos.y + ctx.Px(4)));
    if (TouchButton(ctx, "force_window", other.c_str(), ImVec2(bw, kMinTouch_px),
                    DefaultButton(ctx), true, ctx.fonts.small)) {
      m.force_trend = !m.force_trend;
    }
  }

  double static_N = kNaN, band_N = kNaN;
  const bool have_static = m.StaticLoad(ctx.now_s, &static_N, &band_N);
  // Legend under the title.
  const float legend_y = c.y;
  if (have_static) {
    char legend[128];
    std::snprintf(legend, sizeof legend, "static %s kN   band \xC2\xB1%s kN (\xC2\xB1%.0f %%)",
                  Fmt(static_N, 1, 1e3).c_str(), Fmt(band_N, 1, 1e3).c_str(),
                  m.config().band_fraction * 100);
    TextAt(dl, ctx.fonts.small, ImVec2(c.x, legend_y), p.text_dim, legend);
  }

  const ImVec2 p0(c.x + ctx.Px(62), legend_y + ctx.fonts.small->FontSize + ctx.Px(10));
  const ImVec2 p1(r.pos.x + r.size.x - pad,
                  r.pos.y + r.size.y - ctx.fonts.small->FontSize - ctx.Px(12));
  const double t1 = ctx.now_s, t0 = ctx.now_s - window_s;
  double lo = 0, hi = 0;
  bool any = m.force().RangeSince(t0, &lo, &hi);
  if (any) {
    lo *= 1e-3, hi *= 1e-3;
    if (have_static) {
      lo = std::min(lo, (static_N - 1.3 * band_N) * 1e-3);
      hi = std::max(hi, (static_N + 1.3 * band_N) * 1e-3);
    }
    // At least 10 kN of span: a flat line must not be magnified into apparent noise.
    const double mid = 0.5 * (lo + hi);
    if (hi - lo < 10) lo = mid - 5, hi = mid + 5;
    NiceRange(&lo, &hi, 5);
  } else {
    lo = 0, hi = 200;
  }
  TimePlot plot(ctx, p0, p1, t0, t1, lo, hi);
  // What the damping did, under everything else: each state from its change to the next.
  const auto tint = [](ImU32 col, unsigned alpha) { return (col & 0x00FFFFFFu) | (alpha << 24); };
  const TimeSeries& st = m.states();
  for (std::size_t i = 0; i < st.size(); ++i) {
    const double a = st[i].t_s, b = i + 1 < st.size() ? st[i + 1].t_s : t1;
    if (b < t0) continue;
    switch (static_cast<DampingState>(static_cast<int>(st[i].value))) {
      case DampingState::kDamping:
      case DampingState::kDegraded:
        plot.VSpan(a, b, tint(p.damping, 34));
        break;
      case DampingState::kHold:
        plot.VSpan(a, b, tint(p.warning, 60));
        break;
      case DampingState::kFault:
        plot.VSpan(a, b, tint(p.fault, 40));
        break;
      default:
        break;
    }
  }
  if (have_static) {
    plot.HBand((static_N - band_N) * 1e-3, (static_N + band_N) * 1e-3,
               ctx.live ? p.band : p.episode_off);
  }
  plot.Axes("kN", t1);
  if (have_static) {
    plot.HLine(static_N * 1e-3, ctx.live ? p.static_line : p.stale, ctx.Px(2), true);
  }
  // Telemetry comes at 50 Hz: a hole longer than the stale limit is an outage, drawn as one.
  plot.Series(m.force(), 1e-3, ctx.live ? p.force : p.stale, std::max(2.0f, ctx.Px(3)),
              m.config().stale_after_s);

  if (!ctx.live) {
    // Say it in words too: grey alone can be missed in glare.
    char buf[96];
    const double age = m.DataAge_s(ctx.now_s);
    if (std::isfinite(age)) {
      std::snprintf(buf, sizeof buf, "NOT LIVE  \xC2\xB7  %.1f s old", age);
    } else {
      std::snprintf(buf, sizeof buf, "NO DATA");
    }
    const ImVec2 ts = TextSize(ctx.fonts.value, buf);
    const ImVec2 mid((p0.x + p1.x - ts.x) * 0.5f, (p0.y + p1.y - ts.y) * 0.5f);
    const float m_px = ctx.Px(12);
    dl->AddRectFilled(ImVec2(mid.x - m_px, mid.y - m_px),
                      ImVec2(mid.x + ts.x + m_px, mid.y + ts.y + m_px), p.panel);
    dl->AddRect(ImVec2(mid.x - m_px, mid.y - m_px),
                ImVec2(mid.x + ts.x + m_px, mid.y + ts.y + m_px), p.stale, 0, 0,
                StrokePx(ctx.Px(3)));
    TextAt(dl, ctx.fonts.value, mid, p.stale, buf);
  }
  if (ctx.drawn) ctx.drawn->texts["force"] = ctx.live ? now_kN : "stale";
  EndPanel();
}

}  // namespace boomdamp::hmi
