// The ImGui side of a frame, independent of the backend: context, fonts, theme, and the frame
// sequence NewFrame -> panels -> Render -> backend draw.
#pragma once

#include <string>

#include "app/commissioning_data.hpp"
#include "app/envelope_data.hpp"
#include "app/model.hpp"
#include "backend/backend.hpp"
#include "views/view_context.hpp"

namespace boomdamp::hmi {

// A pointer state to feed instead of (or with no) platform input: scripts and tests.
struct PointerInput {
  float x = -1;
  float y = -1;
  bool down = false;
};

class Ui {
 public:
  Ui() = default;
  Ui(const Ui&) = delete;
  Ui& operator=(const Ui&) = delete;
  ~Ui();

  // Creates the ImGui context and loads the fonts for a display of this size. Create the backend
  // after this and destroy it before the Ui.
  bool Init(int width_px, int height_px, Theme theme, const std::string& font_dir,
            std::string* error);

  // One frame of the operator/technician screens. dt_s goes to ImGui (fixed in snapshots).
  void Frame(Backend& backend, AppModel& model, double now_s, double dt_s,
             const PointerInput* pointer);
  // The CPU half of Frame: ImGui's frame built and rendered into draw lists, nothing drawn by GL.
  // Frame() is BuildFrame() + the backend's draw; the benchmark times the halves apart.
  void BuildFrame(Backend& backend, AppModel& model, double now_s, double dt_s,
                  const PointerInput* pointer);
  void DrawBuilt(Backend& backend);
  // One frame of the session report.
  void ReportFrame(Backend& backend, const SessionData& session, double dt_s);
  void EnvelopeFrame(Backend& backend, const EnvelopeData& envelope, double dt_s);
  void CommissioningFrame(Backend& backend, const CommissioningData& c, double dt_s);

  const DrawnFrame& drawn() const { return drawn_; }
  // Every drawn text with its box (DrawnFrame::drawn_texts), for --targets and the layout check.
  // Off by default: a string per text per frame is work the cab display need not do.
  void RecordTexts(bool on) { record_texts_ = on; }
  Theme theme() const { return theme_; }
  void SetTheme(Theme t);

 private:
  void BeginFrame(Backend& backend, double dt_s, const PointerInput* pointer);
  void EndFrame(Backend& backend);
  ViewContext Context(double now_s);

  bool ready_ = false;
  Theme theme_ = Theme::kDay;
  std::string font_dir_;
  float scale_ = 1;
  Fonts fonts_;
  DrawnFrame drawn_;
  bool record_texts_ = false;
};

}  // namespace boomdamp::hmi
