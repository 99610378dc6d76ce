#include "ui.hpp"

#include <imgui.h>

#include <algorithm>
#include <cfloat>

#include "views/views.hpp"
#include "views/widgets.hpp"

namespace boomdamp::hmi {

Ui::~Ui() {
  if (ready_) ImGui::DestroyContext();
}

bool Ui::Init(int width_px, int height_px, Theme theme, const std::string& font_dir,
              std::string* error) {
  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ready_ = true;
  ImGuiIO& io = ImGui::GetIO();
  // No imgui.ini: the layout is fixed, and a file written next to the binary would make a
  // snapshot depend on the previous run.
  io.IniFilename = nullptr;
  io.LogFilename = nullptr;
  // A tap must act on release at the same place, not after a drag threshold of a few pixels that a
  // shaking glove always exceeds.
  io.MouseDragThreshold = 24;
  theme_ = theme;
  font_dir_ = font_dir;
  scale_ = ScaleFor(width_px, height_px);
  if (!LoadFonts(font_dir_, scale_, &fonts_, error)) return false;
  ApplyStyle(theme_, scale_);
  return true;
}

void Ui::SetTheme(Theme t) {
  theme_ = t;
  ApplyStyle(theme_, scale_);
}

void Ui::BeginFrame(Backend& backend, double dt_s, const PointerInput* pointer) {
  backend.NewFrame();
  ImGuiIO& io = ImGui::GetIO();
  io.DeltaTime = static_cast<float>(std::max(dt_s, 1e-4));
  if (pointer != nullptr) {
    io.MousePos = pointer->x >= 0 ? ImVec2(pointer->x, pointer->y) : ImVec2(-FLT_MAX, -FLT_MAX);
    io.MouseDown[0] = pointer->down;
  }
  // A window resized into another size class gets fonts of that class.
  const float s = ScaleFor(static_cast<int>(io.DisplaySize.x), static_cast<int>(io.DisplaySize.y));
  if (s != scale_ && io.DisplaySize.x > 0) {
    std::string error;
    if (LoadFonts(font_dir_, s, &fonts_, &error)) {
      scale_ = s;
      backend.ReloadFonts();
      ApplyStyle(theme_, scale_);
    }
  }
  ImGui::NewFrame();
  drawn_.Clear();
  RecordTextsInto(record_texts_ ? &drawn_ : nullptr);
}

void Ui::EndFrame(Backend& backend) {
  ImGui::Render();
  backend.Render(ImGui::GetDrawData(), PaletteFor(theme_).clear_rgba);
}

ViewContext Ui::Context(double now_s) {
  ViewContext ctx;
  ctx.theme = theme_;
  ctx.pal = &PaletteFor(theme_);
  ctx.fonts = fonts_;
  ctx.scale = scale_;
  ctx.touch_px = std::max(64.0f * scale_, kMinTouch_px);
  ctx.gap_px = std::max(8.0f * scale_, 6.0f);
  ctx.now_s = now_s;
  ctx.drawn = &drawn_;
  return ctx;
}

void Ui::Frame(Backend& backend, AppModel& model, double now_s, double dt_s,
               const PointerInput* pointer) {
  BuildFrame(backend, model, now_s, dt_s, pointer);
  DrawBuilt(backend);
}

void Ui::BuildFrame(Backend& backend, AppModel& model, double now_s, double dt_s,
                    const PointerInput* pointer) {
  BeginFrame(backend, dt_s, pointer);
  ViewContext ctx = Context(now_s);
  ctx.link_live = model.LinkLive(now_s);
  ctx.live = model.Live(now_s);
  DrawScreen(model, ctx, ImGui::GetIO().DisplaySize);
  ImGui::Render();
  if (ctx.request_theme_toggle) SetTheme(theme_ == Theme::kDay ? Theme::kNight : Theme::kDay);
}

void Ui::DrawBuilt(Backend& backend) {
  backend.Render(ImGui::GetDrawData(), PaletteFor(theme_).clear_rgba);
}

void Ui::ReportFrame(Backend& backend, const SessionData& session, double dt_s) {
  BeginFrame(backend, dt_s, nullptr);
  ViewContext ctx = Context(0);
  ctx.live = ctx.link_live = true;
  DrawReport(session, ctx, ImGui::GetIO().DisplaySize);
  EndFrame(backend);
}

void Ui::EnvelopeFrame(Backend& backend, const EnvelopeData& envelope, double dt_s) {
  BeginFrame(backend, dt_s, nullptr);
  ViewContext ctx = Context(0);
  ctx.live = ctx.link_live = true;
  DrawEnvelopeReport(envelope, ctx, ImGui::GetIO().DisplaySize);
  EndFrame(backend);
}

void Ui::CommissioningFrame(Backend& backend, const CommissioningData& c, double dt_s) {
  BeginFrame(backend, dt_s, nullptr);
  ViewContext ctx = Context(0);
  ctx.live = ctx.link_live = true;
  DrawCommissioningReport(c, ctx, ImGui::GetIO().DisplaySize);
  EndFrame(backend);
}

}  // namespace boomdamp::hmi
