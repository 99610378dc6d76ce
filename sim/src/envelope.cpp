// The pumping envelope (issue 18 §3).
//
// Why the stroke frequencies are multiples of each pose's own first mode and not one list of
// hertz: the resonance is what the envelope must go through, and it moves with the pose (0.81 Hz
// stretched out, 1.16 Hz folded on the default plant) and with the line's fill (0.81 Hz full,
// 0.92 Hz empty). One list of hertz would miss it at some poses; the rows still carry the hertz
// and the delivery rate, so a technician can read what the pump was doing.
//
// Why a pair of lockstep runs per point, not the linear model: what the operator sees while pumping
// is shaped by what the linear model leaves out (the valve's dead band and the seals against the
// stroke switch's pulses, the position hold against the line's couple, the watchdog), and the
// lockstep runs the daemon's own cycle (lockstep.hpp). The runs go to threads as in
// uncertainty.cpp (run_lockstep is reentrant; each job writes its own slot).
#include "boomdamp/sim/envelope.hpp"

#include <stb/stb_image_write.h>
#include <stb/stb_truetype.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <limits>
#include <stdexcept>

#include "boomdamp/envelope_colour.hpp"
#include "boomdamp/sim/linear.hpp"
#include "boomdamp/toml_reader.hpp"
#include "parallel.hpp"

namespace boomdamp::sim {

namespace {

EnvelopeGrid read_grid(const toml::table& root, const std::string& file) {
  TableReader r(root, file);
  EnvelopeGrid g;
  g.file = file;
  g.frequency_factors = r.get_double_array("frequency_factors");
  if (g.frequency_factors.empty()) r.fail("frequency_factors", "must list at least one factor");
  for (const double f : g.frequency_factors) {
    if (!(f >= 0.1 && f <= 10)) r.fail("frequency_factors", "every factor must be in [0.1, 10]");
  }
  for (const std::string& s : r.get_string_array("line", {"empty", "full"})) {
    if (s != "empty" && s != "full") r.fail("line", "entries must be \"empty\" or \"full\"");
    g.filled.push_back(s == "full");
  }
  if (g.filled.empty()) r.fail("line", "must list \"empty\", \"full\" or both");
  g.pumping_s = r.get_double("pumping_s", g.pumping_s, 2, 600);
  g.transient_s = r.get_double("transient_s", g.transient_s, 0, 300);
  if (!(g.transient_s < g.pumping_s)) r.fail("transient_s", "must be shorter than pumping_s");

  auto pr = r.require_table("pump");
  Excitation& p = g.pump;
  p.kind = ExcitationKind::kPumping;
  p.start_s = pr.get_double("start_s", 2, 0, 60);
  p.stroke_volume_m3 = pr.get_double("stroke_volume_m3", 0.0548, 1e-3, 1);
  p.switch_time_s = pr.get_double("switch_time_s", p.switch_time_s, 0, 2);
  p.ramp_time_s = pr.get_double("ramp_time_s", p.ramp_time_s, 0, 2);
  p.line_pressure_Pa = pr.get_double("line_pressure_Pa", p.line_pressure_Pa, 0, 3e7);
  pr.finish();

  const toml::array* raw = root["pose"].as_array();
  std::vector<TableReader> poses = r.require_table_array("pose");
  for (std::size_t i = 0; i < poses.size(); ++i) {
    TableReader& t = poses[i];
    EnvelopePose ep;
    ep.name = t.require_string("name");
    if (ep.name.empty()) t.fail("name", "must not be empty");
    for (const EnvelopePose& other : g.poses) {
      if (other.name == ep.name) t.fail("name", "\"" + ep.name + "\" is listed twice");
    }
    const toml::table* tt = raw != nullptr ? raw->get_as<toml::table>(i) : nullptr;
    if (tt != nullptr) {
      for (const auto& [key, node] : *tt) {
        const std::string k(key.str());
        if (k == "name") continue;
        if (k.size() < 5 || !k.ends_with("_deg")) {
          t.fail(k, "must be name or <link>_deg (A_deg, B_deg, ...)");
        }
        ep.pose.push_back({k.substr(0, k.size() - 4), t.require_double(k, -180, 180)});
      }
    }
    t.finish();
    g.poses.push_back(std::move(ep));
  }
  if (g.poses.empty()) r.fail("pose", "must list at least one pose");
  g.reference_pose = r.get_string("reference_pose", g.poses.front().name);
  if (std::none_of(g.poses.begin(), g.poses.end(),
                   [&](const EnvelopePose& q) { return q.name == g.reference_pose; })) {
    r.fail("reference_pose", "\"" + g.reference_pose + "\" is not a [[pose]] name");
  }
  r.finish();
  return g;
}

}  // namespace

PlantConfig envelope_plant(const PlantConfig& plant, const EnvelopeGrid& grid,
                           const EnvelopePose& pose, bool filled) {
  PlantConfig p = plant;
  if (!p.pipeline) {
    throw std::invalid_argument("envelope: the plant " + plant.file +
                                " has no [pipeline] to pump through");
  }
  p.pipeline->filled = filled;
  if (!pose.pose.empty()) apply_pose(p, pose.pose, grid.file + " pose " + pose.name);
  return p;
}

EnvelopeGrid parse_envelope_grid(std::string_view text, const std::string& name) {
  return read_grid(TableReader::parse_text(text, name), name);
}

EnvelopeGrid load_envelope_grid(const std::string& path) {
  return read_grid(TableReader::parse_file(path), path);
}

std::vector<EnvelopePoint> envelope_points(const PlantConfig& plant, const EnvelopeGrid& grid) {
  std::vector<EnvelopePoint> out;
  const double shortest_stroke_s = grid.pump.switch_time_s + 2 * grid.pump.ramp_time_s;
  for (const EnvelopePose& pose : grid.poses) {
    for (const bool filled : grid.filled) {
      const double f1 =
          analyse_blocked(envelope_plant(plant, grid, pose, filled)).frequencies_hz.at(0);
      for (const double k : grid.frequency_factors) {
        EnvelopePoint p;
        p.pose = pose.name;
        p.filled = filled;
        p.frequency_factor = k;
        p.first_mode_hz = f1;
        p.stroke_frequency_hz = k * f1;
        p.rate_m3_h = grid.pump.stroke_volume_m3 * p.stroke_frequency_hz * 3600;
        if (!(1 / p.stroke_frequency_hz > shortest_stroke_s)) {
          p.reachable = false;
          char buf[160];
          std::snprintf(buf, sizeof buf,
                        "beyond the pump: a %.3f s stroke is not longer than its switch and "
                        "ramps (%.3f s)",
                        1 / p.stroke_frequency_hz, shortest_stroke_s);
          p.error = buf;
        }
        out.push_back(std::move(p));
      }
    }
  }
  return out;
}

Scenario envelope_scenario(const EnvelopeGrid& grid, const EnvelopePoint& point) {
  Scenario sc;
  sc.file = grid.file;
  char buf[128];
  std::snprintf(buf, sizeof buf, "envelope %s line %s %.2fx f1", point.pose.c_str(),
                point.filled ? "full" : "empty", point.frequency_factor);
  sc.name = buf;
  Excitation e = grid.pump;
  e.kind = ExcitationKind::kPumping;
  e.rate_m3_h = 0;
  e.stroke_frequency_hz = point.stroke_frequency_hz;
  e.end_s = e.start_s + grid.pumping_s;
  // The pump stops over a ramp after end_s; the run ends right after (no ringdown: the envelope
  // is about pumping).
  sc.duration_s = e.end_s + e.ramp_time_s + 0.5;
  sc.evaluation_start_s = e.start_s + grid.transient_s;
  sc.evaluation_end_s = e.end_s;
  sc.excitations.push_back(e);
  for (const EnvelopePose& p : grid.poses) {
    if (p.name == point.pose) sc.pose = p.pose;
  }
  return sc;
}

void summarise_envelope(const PlantConfig& plant, const EnvelopeGrid& grid, EnvelopeResult& r) {
  r.runs = 0;
  r.worst_ratio = std::numeric_limits<double>::quiet_NaN();
  r.worst_point = -1;
  r.resonant_ratio = std::numeric_limits<double>::quiet_NaN();
  r.resonant_point = -1;
  r.never_worse = true;
  r.max_valve_saturated_fraction = 0;
  r.end_zone_reached = false;
  const bool own_fill = plant.pipeline && plant.pipeline->filled;
  double nearest = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < r.points.size(); ++i) {
    const EnvelopePoint& p = r.points[i];
    if (!p.reachable || !p.error.empty()) continue;
    ++r.runs;
    const int idx = static_cast<int>(i);
    if (r.worst_point < 0 || p.ratio < r.worst_ratio) {
      r.worst_ratio = p.ratio;
      r.worst_point = idx;
    }
    if (p.tip_rms_on_m > p.tip_rms_off_m) r.never_worse = false;
    r.max_valve_saturated_fraction =
        std::max(r.max_valve_saturated_fraction, p.valve_saturated_fraction);
    r.end_zone_reached = r.end_zone_reached || p.end_zone_reached;
    if (p.pose == grid.reference_pose && p.filled == own_fill &&
        std::abs(p.frequency_factor - 1) < nearest) {
      nearest = std::abs(p.frequency_factor - 1);
      r.resonant_ratio = p.ratio;
      r.resonant_point = idx;
    }
  }
}

EnvelopeResult run_envelope(const PlantConfig& plant, const EnvelopeGrid& grid,
                            const EnvelopeOptions& opt) {
  const auto wall0 = std::chrono::steady_clock::now();
  EnvelopeResult res;
  res.points = envelope_points(plant, grid);
  struct Job {
    std::size_t point;
    bool damping;
  };
  std::vector<Job> jobs;
  for (std::size_t i = 0; i < res.points.size(); ++i) {
    if (!res.points[i].reachable) continue;
    jobs.push_back({i, false});
    jobs.push_back({i, true});
  }
  std::vector<RunResult> results(res.points.size() * 2);
  std::vector<std::string> errors(results.size());
  const auto slot = [](const Job& j) { return j.point * 2 + (j.damping ? 1 : 0); };

  parallel_for(jobs.size(), opt.jobs, [&](std::size_t i) {
    const Job& j = jobs[i];
    const EnvelopePoint& p = res.points[j.point];
    try {
      // The pose goes in through the scenario (as `run` takes it); the fill through the plant.
      const PlantConfig filled = envelope_plant(plant, grid, EnvelopePose{}, p.filled);
      RunOptions ro = opt.run;
      ro.damping = j.damping;
      ro.ideal = false;
      results[slot(j)] = run_lockstep(filled, envelope_scenario(grid, p), ro);
    } catch (const std::exception& e) {
      errors[slot(j)] = e.what();
    }
  });

  for (std::size_t i = 0; i < res.points.size(); ++i) {
    EnvelopePoint& p = res.points[i];
    if (!p.reachable) continue;
    const std::string& eoff = errors[i * 2];
    const std::string& eon = errors[i * 2 + 1];
    if (!eoff.empty() || !eon.empty()) {
      p.error = !eoff.empty() ? "off: " + eoff : "on: " + eon;
      continue;
    }
    const RunResult& off = results[i * 2];
    const RunResult& on = results[i * 2 + 1];
    p.tip_rms_off_m = off.tip.rms_m;
    p.tip_rms_on_m = on.tip.rms_m;
    p.ratio =
        on.tip.rms_m > 0 ? off.tip.rms_m / on.tip.rms_m : std::numeric_limits<double>::infinity();
    p.tip_offset_off_m = off.tip.mean_offset_m;
    p.tip_offset_on_m = on.tip.mean_offset_m;
    p.tip_vibration_rms_off_m = off.tip.vibration_rms_m;
    p.tip_vibration_rms_on_m = on.tip.vibration_rms_m;
    p.valve_saturated_fraction = on.valve.saturated_fraction;
    p.end_zone_reached = off.end_zone_reached || on.end_zone_reached;
    p.faults_off = off.faults;
    p.faults_on = on.faults;
  }
  summarise_envelope(plant, grid, res);
  res.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return res;
}

// ---- The heatmap.

unsigned envelope_ratio_colour(double ratio) { return ratio_colour_rgb(ratio); }

namespace {

class Canvas {
 public:
  Canvas(int w, int h, const std::string& font_file) : w_(w), h_(h), px_(w * h * 3, 255) {
    std::ifstream in(font_file, std::ios::binary);
    font_data_.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    if (font_data_.empty() ||
        stbtt_InitFont(&font_, reinterpret_cast<const unsigned char*>(font_data_.data()),
                       stbtt_GetFontOffsetForIndex(
                           reinterpret_cast<const unsigned char*>(font_data_.data()), 0)) == 0) {
      throw std::runtime_error("envelope: cannot read the font " + font_file +
                               " (Debian package fonts-dejavu-core)");
    }
  }

  void fill(int x0, int y0, int w, int h, unsigned rgb) {
    for (int y = std::max(0, y0); y < std::min(h_, y0 + h); ++y) {
      for (int x = std::max(0, x0); x < std::min(w_, x0 + w); ++x) put(x, y, rgb, 1.0);
    }
  }

  // Width of `text` at pixel height `px`.
  int text_width(const std::string& text, float px) const {
    const float scale = stbtt_ScaleForPixelHeight(&font_, px);
    float x = 0;
    for (const unsigned char ch : text) {
      int adv = 0, lsb = 0;
      stbtt_GetCodepointHMetrics(&font_, ch, &adv, &lsb);
      x += static_cast<float>(adv) * scale;
    }
    return static_cast<int>(std::ceil(x));
  }

  // Draws ASCII `text` with its baseline at y; align 0 left, 1 centre, 2 right of x.
  void text(int x, int y, const std::string& s, float px, unsigned rgb, int align = 0) {
    const float scale = stbtt_ScaleForPixelHeight(&font_, px);
    float pen = static_cast<float>(x);
    if (align == 1) pen -= static_cast<float>(text_width(s, px)) / 2;
    if (align == 2) pen -= static_cast<float>(text_width(s, px));
    for (const unsigned char ch : s) {
      int adv = 0, lsb = 0;
      stbtt_GetCodepointHMetrics(&font_, ch, &adv, &lsb);
      int gw = 0, gh = 0, ox = 0, oy = 0;
      unsigned char* bmp = stbtt_GetCodepointBitmap(&font_, scale, scale, ch, &gw, &gh, &ox, &oy);
      const int gx = static_cast<int>(std::lround(pen)) + ox;
      for (int j = 0; j < gh; ++j) {
        for (int i = 0; i < gw; ++i) {
          const double a = bmp[j * gw + i] / 255.0;
          if (a > 0) put(gx + i, y + oy + j, rgb, a);
        }
      }
      stbtt_FreeBitmap(bmp, nullptr);
      pen += static_cast<float>(adv) * scale;
    }
  }

  void write_png(const std::string& path) const {
    if (stbi_write_png(path.c_str(), w_, h_, 3, px_.data(), w_ * 3) == 0) {
      throw std::runtime_error("envelope: cannot write " + path);
    }
  }

 private:
  void put(int x, int y, unsigned rgb, double a) {
    if (x < 0 || y < 0 || x >= w_ || y >= h_) return;
    unsigned char* p = &px_[(static_cast<std::size_t>(y) * w_ + x) * 3];
    const unsigned c[3] = {(rgb >> 16) & 0xFF, (rgb >> 8) & 0xFF, rgb & 0xFF};
    for (int k = 0; k < 3; ++k) {
      p[k] = static_cast<unsigned char>(std::lround(p[k] * (1 - a) + c[k] * a));
    }
  }

  int w_, h_;
  std::vector<unsigned char> px_;
  std::string font_data_;
  stbtt_fontinfo font_{};
};

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

std::string ratio_text(double r) {
  if (!std::isfinite(r)) return "inf";
  return r >= 10 ? fmt("%.0fx", r) : r >= 1 ? fmt("%.1fx", r) : fmt("%.2fx", r);
}

}  // namespace

void write_envelope_png(const EnvelopeResult& r, const EnvelopeGrid& grid, const std::string& title,
                        const std::string& font_file, const std::string& png_path) {
  const int rows = static_cast<int>(grid.poses.size());
  const int cols = static_cast<int>(grid.frequency_factors.size());
  const int panels = static_cast<int>(grid.filled.size());
  constexpr int kCellW = 84, kCellH = 46, kLabelW = 130, kGap = 36, kTop = 96, kMargin = 20;
  const int panel_w = cols * kCellW;
  const int width = kMargin + kLabelW + panels * panel_w + (panels - 1) * kGap + kMargin;
  const int height = kTop + rows * kCellH + 130;
  Canvas cv(width, height, font_file);
  constexpr unsigned kInk = 0x202020, kDim = 0x606060, kSub = 0x2A2A2A;

  cv.text(kMargin, 30, title, 20, kInk);
  std::string summary = "tip RMS off/on while pumping";
  if (r.worst_point >= 0) {
    const EnvelopePoint& w = r.points[static_cast<std::size_t>(r.worst_point)];
    summary += "   worst " + ratio_text(r.worst_ratio) + " (" + w.pose + ", line " +
               (w.filled ? "full" : "empty") + ", " + fmt("%.2f", w.frequency_factor) + " f1)";
  }
  if (r.resonant_point >= 0) summary += "   at resonance " + ratio_text(r.resonant_ratio);
  summary += std::string("   on never worse than off: ") + (r.never_worse ? "yes" : "NO");
  cv.text(kMargin, 56, summary, 15, kInk);

  for (int pi = 0; pi < panels; ++pi) {
    const bool filled = grid.filled[static_cast<std::size_t>(pi)];
    const int x0 = kMargin + kLabelW + pi * (panel_w + kGap);
    cv.text(x0 + panel_w / 2, kTop - 10, filled ? "line full of concrete" : "line empty", 16, kInk,
            1);
    for (int ri = 0; ri < rows; ++ri) {
      const std::string& pose = grid.poses[static_cast<std::size_t>(ri)].name;
      const int y0 = kTop + ri * kCellH;
      if (pi == 0) cv.text(x0 - 10, y0 + kCellH / 2 + 5, pose, 15, kInk, 2);
      for (int ci = 0; ci < cols; ++ci) {
        const double k = grid.frequency_factors[static_cast<std::size_t>(ci)];
        const EnvelopePoint* p = nullptr;
        for (const EnvelopePoint& q : r.points) {
          if (q.pose == pose && q.filled == filled && q.frequency_factor == k) p = &q;
        }
        const int cx = x0 + ci * kCellW;
        unsigned bg = 0xB4B4B4;
        std::string label = "-";
        if (p != nullptr && p->reachable && p->error.empty()) {
          bg = envelope_ratio_colour(p->ratio);
          label = ratio_text(p->ratio);
        } else if (p != nullptr && p->reachable) {
          bg = 0x707070;
          label = "error";
        }
        cv.fill(cx + 1, y0 + 1, kCellW - 2, kCellH - 2, bg);
        cv.text(cx + kCellW / 2, y0 + kCellH / 2 + 2, label, 16, kInk, 1);
        if (p != nullptr && p->reachable && p->error.empty()) {
          // Under the ratio: the stroke rate, and a mark where the valve saturated > 1 % of the
          // time or the piston reached an end zone (either is a limit of the machine, not of the
          // loop).
          std::string sub = fmt("%.2f Hz", p->stroke_frequency_hz);
          if (p->valve_saturated_fraction > 0.01) sub += " sat";
          if (p->end_zone_reached) sub += " end";
          if (!p->faults_on.empty()) {
            // The watchdog stopped the damping run: what is left is the held valve's figure.
            sub += " F";
            constexpr int kB = 3;
            cv.fill(cx + 1, y0 + 1, kCellW - 2, kB, kInk);
            cv.fill(cx + 1, y0 + kCellH - 1 - kB, kCellW - 2, kB, kInk);
            cv.fill(cx + 1, y0 + 1, kB, kCellH - 2, kInk);
            cv.fill(cx + kCellW - 1 - kB, y0 + 1, kB, kCellH - 2, kInk);
          }
          cv.text(cx + kCellW / 2, y0 + kCellH - 7, sub, 11, kSub, 1);
        }
      }
    }
    const int ya = kTop + rows * kCellH + 18;
    for (int ci = 0; ci < cols; ++ci) {
      cv.text(x0 + ci * kCellW + kCellW / 2, ya,
              fmt("%.2f", grid.frequency_factors[static_cast<std::size_t>(ci)]), 14, kInk, 1);
    }
    cv.text(x0 + panel_w / 2, ya + 20, "stroke frequency / first mode (C blocked)", 14, kDim, 1);
  }

  // The colour scale.
  const int ly = height - 50, lx = kMargin + kLabelW, lw = 360;
  for (int i = 0; i < lw; ++i) {
    const double ratio = std::pow(10.0, 1.2 * i / lw);
    cv.fill(lx + i, ly, 1, 16, envelope_ratio_colour(ratio));
  }
  for (const double mark : {1.0, 3.0, 10.0}) {
    const int x = lx + static_cast<int>(std::lround(std::log10(mark) / 1.2 * lw));
    cv.fill(x, ly - 3, 1, 22, kInk);
    cv.text(x, ly + 34, ratio_text(mark), 13, kInk, 1);
  }
  cv.text(lx + lw + 16, ly + 13,
          "off/on; grey: the pump cannot stroke that fast; sat: valve saturated > 1 %; end: "
          "piston in an end zone;",
          13, kDim);
  cv.text(lx + lw + 16, ly + 31,
          "F, framed: a fault stopped the damping run (the watchdog held the valve)", 13, kDim);
  cv.write_png(png_path);
}

}  // namespace boomdamp::sim
