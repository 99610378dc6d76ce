#include "widgets.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>

namespace boomdamp::hmi {

namespace {
DrawnFrame* g_texts = nullptr;  // the frame's record, set by the frame loop

// True if wrapping `text` at wrap_px must break inside a word: a word wider than the line.
bool SplitsAWord(ImFont* font, const char* text, float wrap_px) {
  if (wrap_px <= 0) return false;
  const char* w = text;
  for (const char* q = text;; ++q) {
    if (*q == ' ' || *q == '\n' || *q == '\0') {
      if (q > w && font->CalcTextSizeA(font->FontSize, 1e9f, 0, w, q).x > wrap_px + 0.5f) {
        return true;
      }
      if (*q == '\0') return false;
      w = q + 1;
    }
  }
}

void Record(ImDrawList* dl, ImFont* font, ImVec2 pos, const char* text, float wrap_px,
            const ImVec2* box_min = nullptr, const ImVec2* box_max = nullptr,
            const char* label_of = nullptr) {
  if (g_texts == nullptr || text == nullptr || text[0] == '\0') return;
  const ImVec2 size = font->CalcTextSizeA(font->FontSize, 1e9f, wrap_px > 0 ? wrap_px : 0, text);
  const ImVec2 b0 = box_min != nullptr ? *box_min : dl->GetClipRectMin();
  const ImVec2 b1 = box_max != nullptr ? *box_max : dl->GetClipRectMax();
  DrawnFrame::Text t;
  t.text = text;
  t.x0 = pos.x;
  t.y0 = pos.y;
  t.x1 = pos.x + size.x;
  t.y1 = pos.y + size.y;
  t.bx0 = b0.x;
  t.by0 = b0.y;
  t.bx1 = b1.x;
  t.by1 = b1.y;
  t.split_word = SplitsAWord(font, text, wrap_px);
  t.scrolls = ImGui::GetScrollMaxY() > 0;
  if (label_of != nullptr) t.label_of = label_of;
  g_texts->drawn_texts.push_back(std::move(t));
}

void Register(const ViewContext& ctx, const char* target, bool enabled) {
  if (ctx.drawn == nullptr || target == nullptr || target[0] == '\0') return;
  const ImVec2 a = ImGui::GetItemRectMin(), b = ImGui::GetItemRectMax();
  ctx.drawn->targets.push_back({target, a.x, a.y, b.x, b.y, enabled});
}
}  // namespace

void RegisterVisibleItem(const ViewContext& ctx, const std::string& name, bool enabled) {
  if (ctx.drawn == nullptr) return;
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const ImVec2 c0 = dl->GetClipRectMin(), c1 = dl->GetClipRectMax();
  const ImVec2 a = ImGui::GetItemRectMin(), b = ImGui::GetItemRectMax();
  const float x0 = std::max(a.x, c0.x), y0 = std::max(a.y, c0.y);
  const float x1 = std::min(b.x, c1.x), y1 = std::min(b.y, c1.y);
  // A sliver at the region's edge is no target to aim at (scroll it into view first).
  if (x1 - x0 < kMinTouch_px || y1 - y0 < kMinTouch_px) return;
  ctx.drawn->targets.push_back({name, x0, y0, x1, y1, enabled});
}

ImVec2 BeginPanel(const ViewContext& ctx, const char* id, const char* title, ImVec2 pos,
                  ImVec2 size) {
  ImGui::SetCursorScreenPos(pos);
  ImGui::BeginChild(id, size, true,
                    ImGuiWindowFlags_NoScrollbar | ImGuiWindowFlags_NoScrollWithMouse);
  const float pad = ctx.Px(12);
  ImVec2 cursor(pos.x + pad, pos.y + ctx.Px(8));
  if (title != nullptr && title[0] != '\0') {
    TextAt(ImGui::GetWindowDrawList(), ctx.fonts.bold, cursor, ctx.pal->text_dim, title);
    cursor.y += ctx.fonts.bold->FontSize + ctx.Px(6);
  }
  ImGui::SetCursorScreenPos(cursor);
  return cursor;
}

void EndPanel() { ImGui::EndChild(); }

ButtonColours DefaultButton(const ViewContext& ctx) {
  return {ctx.pal->button, ctx.pal->button_text, ctx.pal->panel_border};
}
ButtonColours StateButton(const ViewContext& ctx, ImU32 fill) {
  return {fill, ctx.pal->text_on_colour, ctx.pal->panel_border};
}

static void DrawButtonFace(const ViewContext& ctx, const char* target, const char* label,
                           const ButtonColours& c, bool enabled, bool pressed, ImFont* font) {
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const ImVec2 a = ImGui::GetItemRectMin(), b = ImGui::GetItemRectMax();
  const float r = 0;  // square: see ApplyStyle
  const ImU32 fill =
      enabled ? (pressed ? ctx.pal->button_active : c.fill) : ctx.pal->button_disabled;
  const ImU32 text = enabled ? c.text : ctx.pal->button_disabled_text;
  dl->AddRectFilled(a, b, fill, r);
  // A thick inner outline while pressed: the operator sees the tap registered even when the
  // fill colour hardly changes in sunlight.
  dl->AddRect(a, b, pressed ? ctx.pal->text : c.border, r, 0,
              StrokePx(pressed ? ctx.Px(5) : ctx.Px(2)));
  ImFont* f = font != nullptr ? font : ctx.fonts.bold;
  const float wrap = b.x - a.x - ctx.Px(12);
  const ImVec2 ts = TextSize(f, label, wrap);
  const ImVec2 tp(a.x + (b.x - a.x - ts.x) * 0.5f, a.y + (b.y - a.y - ts.y) * 0.5f);
  dl->AddText(f, f->FontSize, tp, text, label, nullptr, wrap);
  const ImVec2 in0(a.x + ctx.Px(4), a.y), in1(b.x - ctx.Px(4), b.y);
  Record(dl, f, tp, label, wrap, &in0, &in1, target);
}

bool TouchButton(const ViewContext& ctx, const char* target, const char* label, ImVec2 size,
                 const ButtonColours& colours, bool enabled, ImFont* font) {
  size.x = std::max(size.x, kMinTouch_px);
  size.y = std::max(size.y, kMinTouch_px);
  ImGui::PushID(target);
  if (!enabled) ImGui::BeginDisabled();
  const bool clicked = ImGui::InvisibleButton("##b", size);
  const bool pressed = enabled && ImGui::IsItemActive();
  if (!enabled) ImGui::EndDisabled();
  Register(ctx, target, enabled);
  DrawButtonFace(ctx, target, label, colours, enabled, pressed, font);
  ImGui::PopID();
  return enabled && clicked;
}

bool HoldButton(const ViewContext& ctx, const char* target, const char* label, ImVec2 size,
                const ButtonColours& colours, bool enabled, ImFont* font) {
  size.x = std::max(size.x, kMinTouch_px);
  size.y = std::max(size.y, kMinTouch_px);
  ImGui::PushID(target);
  if (!enabled) ImGui::BeginDisabled();
  ImGui::InvisibleButton("##h", size);
  // Active = pressed on this item and not yet released, wherever the pointer went since.
  const bool held = enabled && ImGui::IsItemActive();
  if (!enabled) ImGui::EndDisabled();
  Register(ctx, target, enabled);
  DrawButtonFace(ctx, target, label, colours, enabled, held, font);
  ImGui::PopID();
  return held;
}

void RecordTextsInto(DrawnFrame* drawn) { g_texts = drawn; }

void TextColoured(ImFont* font, ImU32 colour, const char* text) {
  Record(ImGui::GetWindowDrawList(), font, ImGui::GetCursorScreenPos(), text, 0);
  ImGui::PushFont(font);
  ImGui::PushStyleColor(ImGuiCol_Text, colour);
  ImGui::TextUnformatted(text);
  ImGui::PopStyleColor();
  ImGui::PopFont();
}

void TextAt(ImDrawList* dl, ImFont* font, ImVec2 pos, ImU32 colour, const char* text) {
  Record(dl, font, pos, text, 0);
  dl->AddText(font, font->FontSize, pos, colour, text);
}

void TextAtWrapped(ImDrawList* dl, ImFont* font, ImVec2 pos, ImU32 colour, const char* text,
                   float wrap_px) {
  Record(dl, font, pos, text, wrap_px);
  dl->AddText(font, font->FontSize, pos, colour, text, nullptr, std::max(wrap_px, 0.0f));
}

ImVec2 TextSize(ImFont* font, const char* text, float wrap_px) {
  return font->CalcTextSizeA(font->FontSize, 1e9f, wrap_px > 0 ? wrap_px : 0.0f, text);
}

void TextWrapped(ImFont* font, ImU32 colour, const char* text, float wrap_px) {
  const ImVec2 pos = ImGui::GetCursorScreenPos();
  TextAtWrapped(ImGui::GetWindowDrawList(), font, pos, colour, text, wrap_px);
  const ImVec2 size = TextSize(font, text, wrap_px);
  ImGui::Dummy(ImVec2(std::min(size.x, wrap_px), size.y));
}

// ---- plots ----

double NiceRange(double* lo, double* hi, int max_ticks) {
  if (!(*hi > *lo)) {
    const double pad = std::max(std::abs(*lo) * 0.05, 1e-9);
    *lo -= pad, *hi += pad;
  }
  const double raw = (*hi - *lo) / std::max(max_ticks, 1);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0}) {
    step = m * mag;
    if (step >= raw) break;
  }
  *lo = std::floor(*lo / step) * step;
  *hi = std::ceil(*hi / step) * step;
  return step;
}

DisplayUnit DisplayUnitFor(const std::string& u) {
  if (u == "N/m") return {1e-3, "kN/m"};
  if (u == "N*s/m") return {1e-3, "kN\xC2\xB7s/m"};
  if (u == "N") return {1e-3, "kN"};
  if (u == "Pa") return {1e-5, "bar"};
  if (u == "m/s^2") return {1, "m/s\xC2\xB2"};
  if (u == "m^2") return {1, "m\xC2\xB2"};
  if (u == "m^3/(s*sqrt(Pa))") return {1, "m\xC2\xB3/(s\xC2\xB7\xE2\x88\x9APa)"};
  return {1, u};
}

std::string Fmt(double v, int decimals, double unit_div) {
  if (!std::isfinite(v)) return "\xE2\x80\x94";  // em dash: no value
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v / unit_div);
  // "-0.0" reads as a sign flip on a display; show 0.
  if (buf[0] == '-' && std::strtod(buf, nullptr) == 0.0) return std::string(buf + 1);
  return buf;
}

TimePlot::TimePlot(const ViewContext& ctx, ImVec2 p0, ImVec2 p1, double t0_s, double t1_s,
                   double y_lo, double y_hi)
    : ctx_(ctx),
      dl_(ImGui::GetWindowDrawList()),
      p0_(p0),
      p1_(p1),
      t0_(t0_s),
      t1_(t1_s),
      y_lo_(y_lo),
      y_hi_(y_hi) {
  if (ctx_.pal->plot_bg != ctx_.pal->panel) dl_->AddRectFilled(p0_, p1_, ctx_.pal->plot_bg);
}

ImVec2 TimePlot::Map(double t_s, double y) const {
  const double ft = (t_s - t0_) / (t1_ - t0_);
  const double fy = (y - y_lo_) / (y_hi_ - y_lo_);
  return ImVec2(static_cast<float>(p0_.x + ft * (p1_.x - p0_.x)),
                static_cast<float>(p1_.y - fy * (p1_.y - p0_.y)));
}

void TimePlot::YTicks() {
  ImFont* f = ctx_.fonts.small;
  const float thick = StrokePx(ctx_.Px(1.5f));
  double lo = y_lo_, hi = y_hi_;
  const double y_step =
      NiceRange(&lo, &hi, std::max(2, static_cast<int>((p1_.y - p0_.y) / ctx_.Px(55))));
  const int y_decimals = y_step >= 1 ? 0 : (y_step >= 0.1 ? 1 : (y_step >= 0.01 ? 2 : 3));
  for (double y = lo; y <= hi + y_step * 0.01; y += y_step) {
    if (y < y_lo_ - 1e-9 || y > y_hi_ + 1e-9) continue;
    const ImVec2 a = Map(t0_, y);
    dl_->AddLine(ImVec2(p0_.x, a.y), ImVec2(p1_.x, a.y), ctx_.pal->grid, thick);
    const std::string label = Fmt(y, y_decimals);
    const ImVec2 ts = TextSize(f, label.c_str());
    TextAt(dl_, f, ImVec2(p0_.x - ts.x - ctx_.Px(6), a.y - ts.y * 0.5f), ctx_.pal->text_dim,
           label.c_str());
  }
}

void TimePlot::Frame(const char* y_unit) {
  if (y_unit != nullptr) {
    TextAt(dl_, ctx_.fonts.small, ImVec2(p0_.x + ctx_.Px(6), p0_.y + ctx_.Px(2)),
           ctx_.pal->text_dim, y_unit);
  }
  dl_->AddRect(p0_, p1_, ctx_.pal->panel_border, 0, 0, StrokePx(ctx_.Px(1.5f)));
}

void TimePlot::Axes(const char* y_unit, double t_ref_s, bool relative_time) {
  ImFont* f = ctx_.fonts.small;
  const float thick = StrokePx(ctx_.Px(1.5f));
  YTicks();
  // t ticks
  // In minutes from 5 minutes of span on: "-10 min" reads better than "-600 s".
  const double unit_s = t1_ - t0_ >= 300 ? 60 : 1;
  const char* unit = unit_s > 1 ? "min" : "s";
  double t_lo = (t0_ - t_ref_s) / unit_s, t_hi = (t1_ - t_ref_s) / unit_s;
  const double t_step =
      NiceRange(&t_lo, &t_hi, std::max(2, static_cast<int>((p1_.x - p0_.x) / ctx_.Px(110))));
  for (double t = t_lo; t <= t_hi + t_step * 0.01; t += t_step) {
    const double ta = t * unit_s + t_ref_s;
    if (ta < t0_ - 1e-9 || ta > t1_ + 1e-9) continue;
    const ImVec2 a = Map(ta, y_lo_);
    dl_->AddLine(ImVec2(a.x, p0_.y), ImVec2(a.x, p1_.y), ctx_.pal->grid, thick);
    char buf[32];
    if (relative_time && std::abs(t) < 1e-9) {
      std::snprintf(buf, sizeof buf, "now");
    } else {
      std::snprintf(buf, sizeof buf, "%s %s", Fmt(t, t_step >= 1 ? 0 : 1).c_str(), unit);
    }
    const ImVec2 ts = TextSize(f, buf);
    const float x = std::clamp(a.x - ts.x * 0.5f, p0_.x, p1_.x - ts.x);
    TextAt(dl_, f, ImVec2(x, p1_.y + ctx_.Px(3)), ctx_.pal->text_dim, buf);
  }
  Frame(y_unit);
}

void TimePlot::XyAxes(const char* y_unit, const char* x_unit) {
  ImFont* f = ctx_.fonts.small;
  const float thick = StrokePx(ctx_.Px(1.5f));
  YTicks();
  double x_lo = t0_, x_hi = t1_;
  const double x_step =
      NiceRange(&x_lo, &x_hi, std::max(2, static_cast<int>((p1_.x - p0_.x) / ctx_.Px(90))));
  const int x_decimals = x_step >= 1 ? 0 : (x_step >= 0.1 ? 1 : (x_step >= 0.01 ? 2 : 3));
  for (double x = x_lo; x <= x_hi + x_step * 0.01; x += x_step) {
    if (x < t0_ - 1e-9 || x > t1_ + 1e-9) continue;
    const ImVec2 a = Map(x, y_lo_);
    dl_->AddLine(ImVec2(a.x, p0_.y), ImVec2(a.x, p1_.y), ctx_.pal->grid, thick);
    std::string label = Fmt(std::abs(x) < x_step * 1e-6 ? 0.0 : x, x_decimals);
    if (x_unit != nullptr && *x_unit != '\0') label += std::string(" ") + x_unit;
    const ImVec2 ts = TextSize(f, label.c_str());
    const float lx = std::clamp(a.x - ts.x * 0.5f, p0_.x, p1_.x - ts.x);
    TextAt(dl_, f, ImVec2(lx, p1_.y + ctx_.Px(3)), ctx_.pal->text_dim, label.c_str());
  }
  Frame(y_unit);
}

namespace {

// Decimates a polyline in screen space to a minimum and a maximum per bucket of kBucket_px
// columns, in time order: peaks survive, and a software renderer is spared thousands of
// sub-pixel segments (each anti-aliased segment is triangles to set up).
constexpr float kBucket_px = 2.0f;

class Decimator {
 public:
  explicit Decimator(std::vector<ImVec2>* out) : out_(out) {}
  void Add(ImVec2 p) {
    const auto bucket = static_cast<long>(std::floor(p.x / kBucket_px));
    if (n_ == 0 || bucket != bucket_) {
      Flush();
      bucket_ = bucket;
      first_ = lo_ = hi_ = last_ = p;
      n_ = 1;
      return;
    }
    if (p.y < lo_.y) lo_ = p;
    if (p.y > hi_.y) hi_ = p;
    last_ = p;
    ++n_;
  }
  void Flush() {
    if (n_ == 0) return;
    out_->push_back(first_);
    if (n_ > 1) {
      // The extremes in the order they happened, then where the bucket ends.
      const bool lo_first = lo_.x <= hi_.x;
      const ImVec2 a = lo_first ? lo_ : hi_, b = lo_first ? hi_ : lo_;
      if (a.x != first_.x || a.y != first_.y) out_->push_back(a);
      if (b.x != a.x || b.y != a.y) out_->push_back(b);
      if (last_.x != b.x || last_.y != b.y) out_->push_back(last_);
    }
    n_ = 0;
  }

 private:
  std::vector<ImVec2>* out_;
  long bucket_ = 0;
  int n_ = 0;
  ImVec2 first_, lo_, hi_, last_;
};

// Drops the points that bend the line by less than kSimplify_px (Ramer-Douglas-Peucker), in
// place. After the min/max decimation a smooth stretch of a trace is still about one point per
// pixel column; each point is two triangles, and on llvmpipe a frame's cost is its triangles and
// the 4x4 pixel blocks they touch, so a sub-pixel segment under a 2-3 px wide line costs as much
// as a long one and shows nothing. Three quarters of a pixel: at 4x the damping scene's trace
// looks the same as at half a pixel, with 14 % fewer triangles in the frame (2826 -> 2424); at
// a whole pixel the peaks show corners.
constexpr float kSimplify_px = 0.75f;

void Simplify(std::vector<ImVec2>* pts) {
  const std::size_t n = pts->size();
  if (n < 3) return;
  static thread_local std::vector<unsigned char> keep;
  static thread_local std::vector<std::pair<std::size_t, std::size_t>> todo;
  keep.assign(n, 0);
  keep[0] = keep[n - 1] = 1;
  todo.clear();
  todo.emplace_back(0, n - 1);
  const std::vector<ImVec2>& p = *pts;
  while (!todo.empty()) {
    const auto [a, b] = todo.back();
    todo.pop_back();
    if (b <= a + 1) continue;
    // The farthest point from the chord a-b (the segment, not its line: a trace can turn back).
    const float dx = p[b].x - p[a].x, dy = p[b].y - p[a].y;
    const float len2 = dx * dx + dy * dy;
    float worst2 = -1;
    std::size_t at = a;
    for (std::size_t i = a + 1; i < b; ++i) {
      float t = len2 > 0 ? ((p[i].x - p[a].x) * dx + (p[i].y - p[a].y) * dy) / len2 : 0;
      t = std::clamp(t, 0.0f, 1.0f);
      const float ex = p[a].x + t * dx - p[i].x, ey = p[a].y + t * dy - p[i].y;
      const float d2 = ex * ex + ey * ey;
      if (d2 > worst2) worst2 = d2, at = i;
    }
    if (worst2 > kSimplify_px * kSimplify_px) {
      keep[at] = 1;
      todo.emplace_back(a, at);
      todo.emplace_back(at, b);
    }
  }
  std::size_t out = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (keep[i]) (*pts)[out++] = p[i];
  }
  pts->resize(out);
}

void DrawPolyline(ImDrawList* dl, std::vector<ImVec2>& pts, ImU32 colour, float thickness) {
  Simplify(&pts);
  // Integer thickness: ImGui then anti-aliases with its baked line texture, two triangles per
  // segment. Segment by segment rather than one polyline: ImGui's joins break up on the sharp
  // reversals of a noisy trace (its miters are clamped), leaving gaps in the line.
  thickness = StrokePx(thickness);
  for (std::size_t i = 0; i + 1 < pts.size(); ++i)
    dl->AddLine(pts[i], pts[i + 1], colour, thickness);
}

}  // namespace

void TimePlot::Series(const TimeSeries& s, double scale, ImU32 colour, float thickness_px,
                      double max_gap_s) {
  static thread_local std::vector<ImVec2> pts;
  pts.clear();
  dl_->PushClipRect(p0_, p1_, true);
  Decimator dec(&pts);
  double last_t = INFINITY;  // no sample yet: no gap before the first
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Sample& sm = s[i];
    if (sm.t_s < t0_ || !std::isfinite(sm.value)) continue;
    if (sm.t_s - last_t > max_gap_s) {
      dec.Flush();
      DrawPolyline(dl_, pts, colour, thickness_px);
      pts.clear();
      dec = Decimator(&pts);
    }
    last_t = sm.t_s;
    dec.Add(Map(sm.t_s, sm.value * scale));
  }
  dec.Flush();
  DrawPolyline(dl_, pts, colour, thickness_px);
  dl_->PopClipRect();
}

void TimePlot::Line(const double* t, const double* y, std::size_t n, std::size_t stride_bytes,
                    ImU32 colour, float thickness_px) {
  static thread_local std::vector<ImVec2> pts;
  pts.clear();
  Decimator dec(&pts);
  auto at = [&](const double* base, std::size_t i) {
    return *reinterpret_cast<const double*>(reinterpret_cast<const char*>(base) + i * stride_bytes);
  };
  for (std::size_t i = 0; i < n; ++i) dec.Add(Map(at(t, i), at(y, i)));
  dec.Flush();
  dl_->PushClipRect(p0_, p1_, true);
  DrawPolyline(dl_, pts, colour, thickness_px);
  dl_->PopClipRect();
}

void TimePlot::HLine(double y, ImU32 colour, float thickness_px, bool dashed) {
  const float py = Map(t0_, y).y;
  if (py < p0_.y || py > p1_.y) return;
  if (!dashed) {
    dl_->AddLine(ImVec2(p0_.x, py), ImVec2(p1_.x, py), colour, StrokePx(thickness_px));
    return;
  }
  const float dash = ctx_.Px(14), gap = ctx_.Px(8);
  for (float x = p0_.x; x < p1_.x; x += dash + gap) {
    dl_->AddLine(ImVec2(x, py), ImVec2(std::min(x + dash, p1_.x), py), colour,
                 StrokePx(thickness_px));
  }
}

void TimePlot::HBand(double y_lo, double y_hi, ImU32 colour) {
  ImVec2 a = Map(t0_, y_hi), b = Map(t1_, y_lo);
  a.y = std::clamp(a.y, p0_.y, p1_.y);
  b.y = std::clamp(b.y, p0_.y, p1_.y);
  if (b.y > a.y) dl_->AddRectFilled(a, b, colour);
}

void TimePlot::VSpan(double t_a_s, double t_b_s, ImU32 colour) {
  ImVec2 a = Map(t_a_s, y_hi_), b = Map(t_b_s, y_lo_);
  a.x = std::clamp(a.x, p0_.x, p1_.x);
  b.x = std::clamp(b.x, p0_.x, p1_.x);
  if (b.x > a.x) dl_->AddRectFilled(a, b, colour);
}

void DrawBoomSilhouette(ImDrawList* dl, const ViewContext& ctx,
                        const std::array<double, 4>& inclination_deg, ImVec2 box_min,
                        ImVec2 box_max, ImU32 col, float line_px) {
  constexpr std::array<double, 4> kArmShare{0.27, 0.26, 0.25, 0.22};
  // The arm points in boom lengths, the turret at (0, 0), y up. The scale is fixed, so a folded
  // boom looks folded and a tower tall.
  std::array<double, 5> x{}, y{};
  for (std::size_t i = 0; i < 4; ++i) {
    const double a = inclination_deg[i] * std::numbers::pi / 180.0;
    x[i + 1] = x[i] + kArmShare[i] * std::cos(a);
    y[i + 1] = y[i] + kArmShare[i] * std::sin(a);
  }
  const double x_lo = std::min(0.0, *std::min_element(x.begin(), x.end()));
  const double x_hi = std::max(0.2, *std::max_element(x.begin(), x.end()));
  const double y_lo = std::min(-0.1, *std::min_element(y.begin(), y.end()));
  const double y_hi = std::max(0.1, *std::max_element(y.begin(), y.end()));
  const double sx = (box_max.x - box_min.x) / (x_hi - x_lo);
  const double sy = (box_max.y - box_min.y) / (y_hi - y_lo);
  const double k = std::min(sx, sy);
  const auto at = [&](std::size_t i) {
    return ImVec2(box_min.x + static_cast<float>((x[i] - x_lo) * k),
                  box_max.y - static_cast<float>((y[i] - y_lo) * k));
  };
  const ImVec2 base = at(0);
  const float w = ctx.Px(line_px);
  dl->AddRectFilled(ImVec2(base.x - 2 * w, base.y), ImVec2(base.x + 2 * w, base.y + 2 * w), col);
  for (std::size_t i = 0; i < 4; ++i) {
    // C, the damped joint, marked: the arm it drives (index 2) starts there.
    dl->AddLine(at(i), at(i + 1), col, StrokePx(i == 2 ? w * 4 / 3 : w));
    dl->AddCircleFilled(at(i), i == 2 ? w * 1.5f : w, col);
  }
}

}  // namespace boomdamp::hmi
