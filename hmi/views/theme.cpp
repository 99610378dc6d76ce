#include "theme.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace boomdamp::hmi {

const char* ThemeName(Theme t) { return t == Theme::kNight ? "night" : "day"; }

namespace {

constexpr ImU32 Rgb(unsigned rgb, unsigned alpha = 255) {
  // ImGui packs ABGR.
  return (alpha << 24) | ((rgb & 0xFF) << 16) | (rgb & 0xFF00) | ((rgb >> 16) & 0xFF);
}

// Day: sunlight washes out a display, so black on white with saturated state colours. Panels
// are the background's colour, told apart by their borders: no panel needs a fill of its own.
const Palette kDay = {
    Rgb(0xFFFFFF),     Rgb(0xFFFFFF), Rgb(0x7A7A7A), Rgb(0x000000),
    Rgb(0x3C3C3C),     Rgb(0xFFFFFF), Rgb(0x1D4E89), Rgb(0x0B7A33),
    Rgb(0xC40000),     Rgb(0xE08A00), Rgb(0x7D7D7D), Rgb(0x2B2B2B),
    Rgb(0x000000),     Rgb(0xFFFFFF), Rgb(0xC8C8C8), Rgb(0x6E6E6E),
    Rgb(0xFFFFFF),     Rgb(0xD2D2D2), Rgb(0x0047AB), Rgb(0x000000),
    Rgb(0x0B7A33, 48), Rgb(0xC85A00), Rgb(0x0047AB), Rgb(0x0B7A33, 56),
    Rgb(0x808080, 36), Rgb(0xDADADA), Rgb(0x0047AB), {1.0f, 1.0f, 1.0f, 1.0f},
};

// Night: a dark cab must not be lit up by the panel, and the driver's eyes stay adapted. Nothing
// brighter than a warm light grey, state colours dimmed but still told apart.
const Palette kNight = {
    Rgb(0x0B0E12),     Rgb(0x0B0E12), Rgb(0x3A424C), Rgb(0xCFCFC6),
    Rgb(0x8C939C),     Rgb(0xE6E6DC), Rgb(0x23406A), Rgb(0x1B6B36),
    Rgb(0x9A1E1E),     Rgb(0x8F6200), Rgb(0x4A4E55), Rgb(0x2A3038),
    Rgb(0x3E4856),     Rgb(0xD8D8CE), Rgb(0x1A1E24), Rgb(0x5A6068),
    Rgb(0x0B0E12),     Rgb(0x262C34), Rgb(0x5EA2F0), Rgb(0xA8A8A0),
    Rgb(0x2E9E55, 46), Rgb(0xE08A3C), Rgb(0x5EA2F0), Rgb(0x2E9E55, 60),
    Rgb(0x8C939C, 30), Rgb(0x262C34), Rgb(0x4D86C8), {0.043f, 0.055f, 0.071f, 1.0f},
};

}  // namespace

const Palette& PaletteFor(Theme t) { return t == Theme::kNight ? kNight : kDay; }

float ScaleFor(int width_px, int height_px) {
  const float s =
      std::min(static_cast<float>(width_px) / 1280.0f, static_cast<float>(height_px) / 800.0f);
  return std::clamp(s, 0.75f, 2.0f);
}

bool LoadFonts(const std::string& font_dir, float scale, Fonts* fonts, std::string* error) {
  const std::string regular = font_dir + "/DejaVuSans.ttf";
  const std::string bold = font_dir + "/DejaVuSans-Bold.ttf";
  for (const std::string& f : {regular, bold}) {
    if (FILE* fp = std::fopen(f.c_str(), "rb")) {
      std::fclose(fp);
    } else {
      *error = "font not found: " + f + " (Debian package fonts-dejavu-core)";
      return false;
    }
  }
  ImFontAtlas* atlas = ImGui::GetIO().Fonts;
  atlas->Clear();
  // Latin-1 plus the few symbols the screens use: Greek (zeta, sigma), dashes, middle dot,
  // ellipsis, arrows, minus, approx, triangles. The big fonts get only what they show (ASCII and
  // a few signs): the atlas stays small, and a small atlas is a cheap one for a software renderer.
  static const ImWchar kTextRanges[] = {0x0020, 0x00FF, 0x0370, 0x03FF, 0x2010, 0x2027,
                                        0x2190, 0x21FF, 0x2212, 0x2212, 0x221A, 0x221A,
                                        0x2248, 0x2248, 0x25B2, 0x25C0, 0};
  static const ImWchar kBigRanges[] = {0x0020, 0x007E, 0x00B1, 0x00B1, 0x00B7, 0x00B7, 0x2014,
                                       0x2014, 0x2026, 0x2026, 0x2212, 0x2212, 0};
  ImFontConfig cfg;
  cfg.OversampleH = 2;
  cfg.OversampleV = 1;
  cfg.PixelSnapH = true;
  ImFontConfig big = cfg;
  big.OversampleH = 1;  // at 40 px and more, horizontal oversampling is invisible
  auto add = [&](const std::string& file, float size_px, const ImFontConfig& c,
                 const ImWchar* ranges) {
    return atlas->AddFontFromFileTTF(file.c_str(), std::round(size_px * scale), &c, ranges);
  };
  fonts->body = add(regular, 24, cfg, kTextRanges);  // the first font is ImGui's default
  fonts->small = add(regular, 19, cfg, kTextRanges);
  fonts->bold = add(bold, 24, cfg, kTextRanges);
  fonts->value = add(bold, 40, big, kBigRanges);
  fonts->huge = add(bold, 64, big, kBigRanges);
  if (!fonts->body || !fonts->small || !fonts->bold || !fonts->value || !fonts->huge ||
      !atlas->Build()) {
    *error = "cannot build the font atlas from " + font_dir;
    return false;
  }
  return true;
}

void ApplyStyle(Theme t, float scale) {
  const Palette& p = PaletteFor(t);
  ImGuiStyle style;  // fresh defaults, then ours: ScaleAllSizes must not compound
  style.WindowPadding = ImVec2(0, 0);
  style.WindowBorderSize = 0;
  style.ChildBorderSize = 2;
  // Square corners everywhere: a rounded fill is a fan of slanted triangles with an
  // anti-aliased fringe, a square one is two triangles that a software rasteriser fills as a
  // rectangle (llvmpipe's fast path); on llvmpipe that is most of a frame's cost.
  style.ChildRounding = 0;
  style.FrameRounding = 0;
  style.FramePadding = ImVec2(10, 10);
  style.ItemSpacing = ImVec2(10, 8);
  style.ScrollbarSize = 28;  // a scrollbar a gloved thumb can drag
  style.ScrollbarRounding = 0;
  style.GrabMinSize = 40;
  style.AntiAliasedLines = true;
  style.AntiAliasedFill = true;
  style.ScaleAllSizes(scale);
  // Whole pixels, or ImGui strokes the border with six triangles a side instead of two
  // (StrokePx in widgets.hpp).
  style.ChildBorderSize = std::max(1.0f, std::round(style.ChildBorderSize));
  style.ScrollbarSize = std::max(style.ScrollbarSize, 24.0f);
  auto c = [](ImU32 v) { return ImGui::ColorConvertU32ToFloat4(v); };
  ImVec4* col = style.Colors;
  col[ImGuiCol_Text] = c(p.text);
  col[ImGuiCol_TextDisabled] = c(p.text_dim);
  col[ImGuiCol_WindowBg] = c(p.background);
  // Panels have the background's colour (see the palettes): a transparent child background
  // saves a fill of most of the screen per frame.
  col[ImGuiCol_ChildBg] = ImVec4(0, 0, 0, 0);
  col[ImGuiCol_Border] = c(p.panel_border);
  col[ImGuiCol_FrameBg] = c(p.bar_bg);
  col[ImGuiCol_FrameBgHovered] = c(p.bar_bg);
  col[ImGuiCol_FrameBgActive] = c(p.bar_bg);
  col[ImGuiCol_SliderGrab] = c(p.text_dim);
  col[ImGuiCol_SliderGrabActive] = c(p.button_active);
  col[ImGuiCol_ScrollbarBg] = c(p.bar_bg);
  col[ImGuiCol_ScrollbarGrab] = c(p.button);
  col[ImGuiCol_ScrollbarGrabHovered] = c(p.button);
  col[ImGuiCol_ScrollbarGrabActive] = c(p.button_active);
  col[ImGuiCol_Header] = c(p.bar_bg);
  col[ImGuiCol_HeaderHovered] = c(p.bar_bg);
  col[ImGuiCol_HeaderActive] = c(p.bar_bg);
  col[ImGuiCol_TableHeaderBg] = c(p.bar_bg);
  col[ImGuiCol_TableBorderStrong] = c(p.panel_border);
  col[ImGuiCol_TableBorderLight] = c(p.grid);
  col[ImGuiCol_TableRowBg] = c(p.panel);
  col[ImGuiCol_TableRowBgAlt] = c(p.plot_bg);
  ImGui::GetStyle() = style;
}

}  // namespace boomdamp::hmi
