// Frame cost off-screen at 1280x800 (EGL surfaceless, llvmpipe here): a full HMI frame of the
// busiest operator scene against a bare ImGui frame at the same size (one empty full-screen
// window). Both include everything a frame costs: NewFrame, drawing, Render, the GL draw and a
// glFinish. Prints both means, and the ratio, which the HMI keeps at or below 2.
//
// Also the frame's work as a software rasteriser sees it, which no neighbour's load changes:
// its triangles and the 4x4 pixel blocks they touch. On llvmpipe here a frame costs about a
// microsecond per triangle and 50 ns per block (a full-screen window is 2 triangles and 64000
// blocks, 3.4 ms), so these two say where a change went when the milliseconds are noise; and the
// triangles by kind (fills, lines, glyphs), which says which drawing they came from.
//
//   boomdamp-hmi-bench [--frames N] [--scene NAME] [--size WxH] [--max-ratio R]
// Exit 1 if --max-ratio is given and exceeded (not used by ctest: timing on a shared machine is
// no test).
#include <imgui.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "app/scenes.hpp"
#include "backend/backend.hpp"
#include "main/ui.hpp"
#include "views/theme.hpp"

using namespace boomdamp::hmi;
using Clock = std::chrono::steady_clock;

namespace {

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

struct Work {
  long triangles = 0;
  long blocks = 0;  // 4x4 pixel blocks a triangle overlaps, summed over the triangles
  // The triangles by what they sample of the font atlas: its white pixel (fills, and the
  // anti-aliasing fringes of fills), its baked line strips (lines), or anything else (glyphs).
  long fill_triangles = 0, line_triangles = 0, text_triangles = 0;
};

enum class TriangleKind { kFill, kLine, kText };

TriangleKind KindOf(const ImDrawVert* const v[3]) {
  const ImFontAtlas& atlas = *ImGui::GetIO().Fonts;
  const ImVec2 white = atlas.TexUvWhitePixel;
  bool all_white = true, in_lines = true;
  // The line strips' rectangle in the atlas: the union of TexUvLines' rows.
  float u0 = 1, v0 = 1, u1 = 0, v1 = 0;
  for (const ImVec4& r : atlas.TexUvLines) {
    u0 = std::min({u0, r.x, r.z}), v0 = std::min({v0, r.y, r.w});
    u1 = std::max({u1, r.x, r.z}), v1 = std::max({v1, r.y, r.w});
  }
  for (int k = 0; k < 3; ++k) {
    const ImVec2 uv = v[k]->uv;
    all_white = all_white && uv.x == white.x && uv.y == white.y;
    in_lines = in_lines && uv.x >= u0 && uv.x <= u1 && uv.y >= v0 && uv.y <= v1;
  }
  return all_white ? TriangleKind::kFill : in_lines ? TriangleKind::kLine : TriangleKind::kText;
}

// A block counts for a triangle unless one of its edges has all four block corners outside
// (conservative, as a rasteriser's block test is); cut to the command's clip rectangle.
Work CountWork(const ImDrawData& dd) {
  Work w;
  for (int n = 0; n < dd.CmdListsCount; ++n) {
    const ImDrawList& l = *dd.CmdLists[n];
    for (const ImDrawCmd& c : l.CmdBuffer) {
      for (unsigned t = 0; t + 2 < c.ElemCount; t += 3) {
        ImVec2 v[3];
        const ImDrawVert* vert[3];
        for (unsigned k = 0; k < 3; ++k) {
          const unsigned i = l.IdxBuffer[static_cast<int>(c.IdxOffset + t + k)] + c.VtxOffset;
          vert[k] = &l.VtxBuffer[static_cast<int>(i)];
          v[k] = vert[k]->pos;
        }
        const double area2 =
            (v[1].x - v[0].x) * (v[2].y - v[0].y) - (v[2].x - v[0].x) * (v[1].y - v[0].y);
        const float x0 = std::max(c.ClipRect.x, std::min({v[0].x, v[1].x, v[2].x}));
        const float x1 = std::min(c.ClipRect.z, std::max({v[0].x, v[1].x, v[2].x}));
        const float y0 = std::max(c.ClipRect.y, std::min({v[0].y, v[1].y, v[2].y}));
        const float y1 = std::min(c.ClipRect.w, std::max({v[0].y, v[1].y, v[2].y}));
        if (area2 == 0 || x1 <= x0 || y1 <= y0) continue;
        ++w.triangles;
        switch (KindOf(vert)) {
          case TriangleKind::kFill:
            ++w.fill_triangles;
            break;
          case TriangleKind::kLine:
            ++w.line_triangles;
            break;
          case TriangleKind::kText:
            ++w.text_triangles;
            break;
        }
        const double sign = area2 > 0 ? 1 : -1;
        for (int by = static_cast<int>(y0) / 4; by * 4 < y1; ++by) {
          for (int bx = static_cast<int>(x0) / 4; bx * 4 < x1; ++bx) {
            bool outside = false;
            for (int e = 0; e < 3 && !outside; ++e) {
              const ImVec2 a = v[e], b = v[(e + 1) % 3];
              int corners_out = 0;
              for (int cy = 0; cy < 2; ++cy) {
                for (int cx = 0; cx < 2; ++cx) {
                  const double px = 4.0 * (bx + cx), py = 4.0 * (by + cy);
                  if (sign * ((b.x - a.x) * (py - a.y) - (b.y - a.y) * (px - a.x)) < 0) {
                    ++corners_out;
                  }
                }
              }
              outside = corners_out == 4;
            }
            if (!outside) ++w.blocks;
          }
        }
      }
    }
  }
  return w;
}

}  // namespace

int main(int argc, char** argv) {
  int frames = 300, w = 1280, h = 800;
  double max_ratio = 0;
  std::string scene = "damping";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--frames") {
      frames = std::max(1, std::atoi(next()));
    } else if (a == "--scene") {
      scene = next();
    } else if (a == "--size") {
      if (std::sscanf(next(), "%dx%d", &w, &h) != 2) return 2;
    } else if (a == "--max-ratio") {
      max_ratio = std::atof(next());
    } else {
      std::fprintf(stderr, "usage: %s [--frames N] [--scene NAME] [--size WxH] [--max-ratio R]\n",
                   argv[0]);
      return 2;
    }
  }
  AppModel model;
  SceneSpec spec;
  if (!BuildScene(scene, &model, &spec)) {
    std::fprintf(stderr, "no scene %s\n", scene.c_str());
    return 2;
  }
  std::string error;
  Ui ui;
  if (!ui.Init(w, h, Theme::kDay, BOOMDAMP_FONT_DIR, &error)) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 1;
  }
  BackendOptions bo;
  bo.width_px = w;
  bo.height_px = h;
  std::unique_ptr<Backend> backend = MakeEglBackend(bo, &error);
  if (!backend) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 1;
  }
  const float clear[4] = {0.9f, 0.9f, 0.9f, 1};
  auto bare_frame = [&] {
    backend->NewFrame();
    ImGui::GetIO().DeltaTime = 1.0f / 30;
    ImGui::NewFrame();
    ImGui::SetNextWindowPos(ImVec2(0, 0));
    ImGui::SetNextWindowSize(ImGui::GetIO().DisplaySize);
    ImGui::Begin("bare", nullptr, ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoSavedSettings);
    ImGui::End();
    ImGui::Render();
    backend->Render(ImGui::GetDrawData(), clear);
    backend->Present();  // glFinish off-screen
  };
  double build_ms_sum = 0;
  int build_n = 0;
  auto hmi_frame = [&] {
    const Clock::time_point t0 = Clock::now();
    ui.BuildFrame(*backend, model, spec.now_s, 1.0 / 30, nullptr);
    build_ms_sum += std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    ++build_n;
    ui.DrawBuilt(*backend);
    backend->Present();
  };
  // Interleaved in blocks, so that a neighbour's load on the shared cores hits both alike.
  std::vector<double> bare_ms, hmi_ms;
  for (int i = 0; i < 5; ++i) bare_frame(), hmi_frame();  // warm-up: shaders, atlas upload
  const int block = 10;
  for (int done = 0; done < frames; done += block) {
    const int n = std::min(block, frames - done);
    for (int k = 0; k < 2; ++k) {
      const Clock::time_point t0 = Clock::now();
      for (int i = 0; i < n; ++i) k == 0 ? bare_frame() : hmi_frame();
      const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count() / n;
      (k == 0 ? bare_ms : hmi_ms).push_back(ms);
    }
  }
  bare_frame();
  const Work bare_work = CountWork(*ImGui::GetDrawData());
  hmi_frame();
  const Work hmi_work = CountWork(*ImGui::GetDrawData());
  const double bare = Median(bare_ms), full = Median(hmi_ms);
  const double ratio = full / bare;
  std::printf("renderer: %s\n", backend->RendererInfo().c_str());
  std::printf("size %dx%d, %d frames each, median of blocks of %d\n", w, h, frames, block);
  std::printf("bare ImGui frame: %.3f ms\n", bare);
  std::printf("HMI frame (%s): %.3f ms (of which building the draw lists %.3f ms, mean)\n",
              scene.c_str(), full, build_ms_sum / build_n);
  const ImDrawData* dd = ImGui::GetDrawData();
  int cmds = 0;
  for (int i = 0; i < dd->CmdListsCount; ++i) cmds += dd->CmdLists[i]->CmdBuffer.Size;
  std::printf("HMI frame: %d vertices, %d indices, %d draw calls; font atlas %dx%d\n",
              dd->TotalVtxCount, dd->TotalIdxCount, cmds, ImGui::GetIO().Fonts->TexWidth,
              ImGui::GetIO().Fonts->TexHeight);
  std::printf(
      "work: HMI frame %ld triangles, %ld 4x4 blocks; bare frame %ld triangles, %ld blocks\n",
      hmi_work.triangles, hmi_work.blocks, bare_work.triangles, bare_work.blocks);
  std::printf("work: HMI frame's triangles: %ld fills, %ld lines, %ld glyphs\n",
              hmi_work.fill_triangles, hmi_work.line_triangles, hmi_work.text_triangles);
  std::printf("ratio: %.2f\n", ratio);
  if (max_ratio > 0 && ratio > max_ratio) {
    std::fprintf(stderr, "ratio %.2f above %.2f\n", ratio, max_ratio);
    return 1;
  }
  return 0;
}
