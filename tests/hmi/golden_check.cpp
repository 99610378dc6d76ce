// Golden snapshot check for one scene of boomdamp-hmi:
//   1. renders the scene off-screen with the real binary (or takes --actual: a PNG, or an XWD
//      screenshot of a window under Xvfb),
//   2. checks that it was llvmpipe that rendered (goldens are llvmpipe renders: another renderer's
//      anti-aliasing differs in every edge),
//   3. checks every touch target of the frame is at least 48 px on both sides, and that no text
//      is cut by its box, broken inside a word, or drawn over another text or another control
//      (LayoutProblems: the widgets record each text with its box),
//   4. compares with the golden: a pixel differs when a channel is off by more than --threshold;
//      the check fails when more than --max-fraction of the pixels differ, and then writes
//      OUT/NAME.diff.png (the golden dimmed, differing pixels magenta) and OUT/NAME.png.
// With BOOMDAMP_UPDATE_GOLDENS=1 it writes the render to the golden instead
// (scripts/update-goldens).
//
//   hmi_golden_check --hmi BIN --scene NAME --golden G.png --out-dir DIR [--actual F]
//                    [--threshold 24] [--max-fraction 0.002] [--args "..."]
//   hmi_golden_check --hmi BIN --scene NAME --layout-only WxH --out-dir DIR
//                    the scene at another size: steps 1-3 only (there is no golden for it)
//   hmi_golden_check --hmi BIN --expect-scenes a,b,c     the binary lists exactly these scenes
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "backend/image_io.hpp"

using namespace boomdamp::hmi;

namespace {

int Fail(const std::string& msg) {
  std::fprintf(stderr, "FAIL: %s\n", msg.c_str());
  return 1;
}

// Runs a shell command, returns its exit status and (stdout+stderr) output.
int Run(const std::string& cmd, std::string* output) {
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (p == nullptr) return -1;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) output->append(buf, n);
  const int st = pclose(p);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

std::uint32_t Be32(const unsigned char* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         p[3];
}

// An X window dump (xwd -root) at 24/32 bits per pixel, ZPixmap: header of 25 big-endian
// CARD32, the window name, the colour map (12 bytes per entry), then the pixels.
bool ReadXwd(const std::string& path, Image* img, std::string* error) {
  std::ifstream in(path, std::ios::binary);
  std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto* d = reinterpret_cast<const unsigned char*>(data.data());
  if (data.size() < 100) {
    *error = path + ": not an XWD file";
    return false;
  }
  const std::uint32_t header_size = Be32(d), format = Be32(d + 8), width = Be32(d + 16),
                      height = Be32(d + 20), byte_order = Be32(d + 28), bpp = Be32(d + 44),
                      bytes_per_line = Be32(d + 48), red_mask = Be32(d + 56),
                      ncolors = Be32(d + 76);
  if (format != 2 || (bpp != 32 && bpp != 24) || width == 0 || height == 0) {
    *error = path + ": unsupported XWD (format " + std::to_string(format) + ", " +
             std::to_string(bpp) + " bpp)";
    return false;
  }
  const std::size_t offset = header_size + std::size_t{ncolors} * 12;
  if (data.size() < offset + std::size_t{bytes_per_line} * height) {
    *error = path + ": truncated XWD";
    return false;
  }
  img->width_px = static_cast<int>(width);
  img->height_px = static_cast<int>(height);
  img->rgba.assign(std::size_t{width} * height * 4, 255);
  const std::size_t step = bpp / 8;
  for (std::uint32_t y = 0; y < height; ++y) {
    for (std::uint32_t x = 0; x < width; ++x) {
      const unsigned char* p = d + offset + std::size_t{y} * bytes_per_line + x * step;
      std::uint32_t v =
          byte_order == 0
              ? (std::uint32_t{p[0]} | (std::uint32_t{p[1]} << 8) | (std::uint32_t{p[2]} << 16))
              : ((std::uint32_t{p[step - 3]} << 16) | (std::uint32_t{p[step - 2]} << 8) |
                 p[step - 1]);
      if (step == 4 && byte_order != 0) v = Be32(p) & 0xFFFFFF;
      const bool rgb = red_mask == 0xFF0000;
      std::uint8_t* o = &img->rgba[(std::size_t{y} * width + x) * 4];
      o[0] = static_cast<std::uint8_t>(rgb ? (v >> 16) : v);
      o[1] = static_cast<std::uint8_t>(v >> 8);
      o[2] = static_cast<std::uint8_t>(rgb ? v : (v >> 16));
    }
  }
  return true;
}

struct Box {
  double x0, y0, x1, y1;
  double W() const { return x1 - x0; }
  double H() const { return y1 - y0; }
};
Box BoxOf(const nlohmann::json& a) {
  return {a[0].get<double>(), a[1].get<double>(), a[2].get<double>(), a[3].get<double>()};
}
// Overlap of two boxes, by axis (negative: apart).
double OverlapX(const Box& a, const Box& b) { return std::min(a.x1, b.x1) - std::max(a.x0, b.x0); }
double OverlapY(const Box& a, const Box& b) { return std::min(a.y1, b.y1) - std::max(a.y0, b.y0); }
bool Contains(const Box& outer, const Box& inner, double tol) {
  return inner.x0 >= outer.x0 - tol && inner.y0 >= outer.y0 - tol && inner.x1 <= outer.x1 + tol &&
         inner.y1 <= outer.y1 + tol;
}

// What a reader of the frame would trip over, one line each:
//   cut       a text that its box shows only in part (a text wholly outside is scrolled away, and
//             in a region that scrolls, a row half shown at its top or bottom edge is scrolling);
//   split     a text wrapped inside a word;
//   overlap   two texts drawn over each other, or a text partly over a control it is not the
//             label of (a text wholly inside a control, like a row's, is that control's).
// Glyph boxes include the font's line gap: a few pixels of slack are not a collision.
std::vector<std::string> LayoutProblems(const nlohmann::json& frame) {
  constexpr double kTol_px = 2.0;
  std::vector<std::string> out;
  struct T {
    std::string text, label_of;
    Box r;
  };
  std::vector<T> visible;
  if (!frame.contains("drawn_texts")) return {"the frame recorded no texts"};
  for (const auto& x : frame["drawn_texts"]) {
    const std::string text = x["text"].get<std::string>();
    const Box r = BoxOf(x["rect"]), b = BoxOf(x["box"]);
    if (OverlapX(r, b) <= 0 || OverlapY(r, b) <= 0) continue;  // scrolled away or hidden
    const bool scrolled_edge =
        x.value("scrolls", false) && r.x0 >= b.x0 - kTol_px && r.x1 <= b.x1 + kTol_px;
    if (!Contains(b, r, kTol_px) && !scrolled_edge) {
      char buf[160];
      std::snprintf(buf, sizeof buf,
                    " is %.0fx%.0f px at (%.0f, %.0f) in a %.0fx%.0f box at (%.0f, %.0f)", r.W(),
                    r.H(), r.x0, r.y0, b.W(), b.H(), b.x0, b.y0);
      out.push_back("cut: '" + text + "'" + buf);
    }
    if (x["split_word"].get<bool>()) out.push_back("split: '" + text + "' breaks inside a word");
    // What shows of it: the part inside its box.
    const Box shown{std::max(r.x0, b.x0), std::max(r.y0, b.y0), std::min(r.x1, b.x1),
                    std::min(r.y1, b.y1)};
    visible.push_back({text, x["label_of"].get<std::string>(), shown});
  }
  for (std::size_t i = 0; i < visible.size(); ++i) {
    for (std::size_t j = i + 1; j < visible.size(); ++j) {
      const T& a = visible[i];
      const T& b = visible[j];
      if (OverlapX(a.r, b.r) > kTol_px && OverlapY(a.r, b.r) > 2 * kTol_px) {
        out.push_back("overlap: '" + a.text + "' and '" + b.text + "'");
      }
    }
  }
  for (const T& a : visible) {
    for (const auto& x : frame["targets"]) {
      const std::string name = x["name"].get<std::string>();
      if (name == a.label_of) continue;
      const Box t{x["x0"].get<double>(), x["y0"].get<double>(), x["x1"].get<double>(),
                  x["y1"].get<double>()};
      if (OverlapX(a.r, t) > kTol_px && OverlapY(a.r, t) > 2 * kTol_px &&
          !Contains(t, a.r, kTol_px)) {
        out.push_back("overlap: '" + a.text + "' runs onto the control '" + name + "'");
      }
    }
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::string hmi, scene, golden, out_dir = ".", actual, extra_args, expect_scenes, layout_only;
  int threshold = 24;
  double max_fraction = 0.002;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) return Fail("option " + a + " needs a value");
    const std::string v = argv[++i];
    if (a == "--hmi")
      hmi = v;
    else if (a == "--scene")
      scene = v;
    else if (a == "--golden")
      golden = v;
    else if (a == "--out-dir")
      out_dir = v;
    else if (a == "--actual")
      actual = v;
    else if (a == "--threshold")
      threshold = std::atoi(v.c_str());
    else if (a == "--max-fraction")
      max_fraction = std::atof(v.c_str());
    else if (a == "--args")
      extra_args = v;
    else if (a == "--layout-only")
      layout_only = v;
    else if (a == "--expect-scenes")
      expect_scenes = v;
    else
      return Fail("unknown option " + a);
  }
  if (!expect_scenes.empty()) {
    std::string out;
    if (Run("'" + hmi + "' --list-scenes", &out) != 0) return Fail("--list-scenes failed: " + out);
    std::set<std::string> listed, expected;
    std::istringstream lines(out);
    std::string line;
    while (std::getline(lines, line)) {
      std::istringstream w(line);
      std::string name;
      if (w >> name) listed.insert(name);
    }
    std::istringstream names(expect_scenes);
    while (std::getline(names, line, ',')) expected.insert(line);
    for (const auto& n : listed) {
      if (!expected.count(n)) return Fail("scene '" + n + "' has no golden test (tests/hmi)");
    }
    for (const auto& n : expected) {
      if (!listed.count(n)) return Fail("tests/hmi lists scene '" + n + "' the binary lacks");
    }
    std::printf("%zu scenes, each with a golden test\n", listed.size());
    return 0;
  }
  if (hmi.empty() && actual.empty()) return Fail("need --hmi or --actual");
  if (scene.empty() || (golden.empty() && layout_only.empty())) {
    return Fail("need --scene and --golden (or --layout-only WxH)");
  }
  if (!layout_only.empty()) {
    if (hmi.empty()) return Fail("--layout-only renders: it needs --hmi");
    extra_args += " --size " + layout_only;
  }
  std::filesystem::create_directories(out_dir);
  const std::string stem = out_dir + "/" + scene + (layout_only.empty() ? "" : "." + layout_only);
  const std::string png = stem + ".png";
  const std::string targets = stem + ".targets.json";
  Image img;
  std::string error;
  if (actual.empty()) {
    std::string out;
    const std::string cmd = "'" + hmi + "' --headless --scene " + scene + " --snapshot '" + png +
                            "' --targets '" + targets + "' -v " + extra_args;
    if (Run(cmd, &out) != 0) return Fail(cmd + " failed:\n" + out);
    if (out.find("llvmpipe") == std::string::npos) {
      return Fail("not rendered by llvmpipe (" + out +
                  "): goldens are llvmpipe renders; run with GALLIUM_DRIVER=llvmpipe "
                  "LIBGL_ALWAYS_SOFTWARE=1");
    }
    // Touch targets: nothing the operator must hit may be smaller than a gloved fingertip.
    std::ifstream tin(targets);
    const nlohmann::json t = nlohmann::json::parse(tin, nullptr, false);
    if (t.is_discarded() || !t.contains("targets")) return Fail("no targets in " + targets);
    int checked = 0;
    for (const auto& x : t["targets"]) {
      const double w = x["x1"].get<double>() - x["x0"].get<double>();
      const double h = x["y1"].get<double>() - x["y0"].get<double>();
      if (w < 48 - 0.01 || h < 48 - 0.01) {
        return Fail("touch target '" + x["name"].get<std::string>() + "' is " + std::to_string(w) +
                    " x " + std::to_string(h) + " px (< 48)");
      }
      ++checked;
    }
    if (checked == 0) return Fail("the frame drew no touch targets");
    const std::vector<std::string> problems = LayoutProblems(t);
    for (const std::string& p : problems) std::fprintf(stderr, "  %s\n", p.c_str());
    if (!problems.empty()) {
      return Fail(scene + (layout_only.empty() ? "" : " at " + layout_only) + ": " +
                  std::to_string(problems.size()) + " layout problems (listed above); render " +
                  png);
    }
    if (!layout_only.empty()) {
      std::printf("%s at %s: layout ok, %d touch targets\n", scene.c_str(), layout_only.c_str(),
                  checked);
      return 0;
    }
    if (!ReadPng(png, &img, &error)) return Fail(error);
  } else {
    const bool xwd = actual.size() > 4 && actual.substr(actual.size() - 4) == ".xwd";
    if (!(xwd ? ReadXwd(actual, &img, &error) : ReadPng(actual, &img, &error))) return Fail(error);
    if (!WritePng(png, img, &error)) return Fail(error);
  }

  const char* update = std::getenv("BOOMDAMP_UPDATE_GOLDENS");
  if (update != nullptr && std::string(update) == "1") {
    std::filesystem::create_directories(std::filesystem::path(golden).parent_path());
    if (!WritePng(golden, img, &error)) return Fail(error);
    std::printf("updated %s\n", golden.c_str());
    return 0;
  }
  Image expected;
  if (!ReadPng(golden, &expected, &error)) {
    return Fail(error + " (new scene? run scripts/update-goldens)");
  }
  Image diff;
  const ImageDiff d = CompareImages(expected, img, threshold, &diff);
  if (!d.same_size) {
    return Fail("size " + std::to_string(img.width_px) + "x" + std::to_string(img.height_px) +
                ", golden " + std::to_string(expected.width_px) + "x" +
                std::to_string(expected.height_px));
  }
  std::printf("%s: %ld of %ld px differ by more than %d (%.4f %%, limit %.4f %%), max delta %d\n",
              scene.c_str(), d.differing_px, d.total_px, threshold, 100 * d.DifferingFraction(),
              100 * max_fraction, d.max_channel_delta);
  if (d.DifferingFraction() > max_fraction) {
    const std::string diff_path = out_dir + "/" + scene + ".diff.png";
    WritePng(diff_path, diff, &error);
    return Fail("differs from " + golden + "; actual " + png + ", diff " + diff_path +
                " (if the change is intended: scripts/update-goldens)");
  }
  return 0;
}
