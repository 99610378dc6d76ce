// The renderer backend: where ImGui's frames come from (platform: display size, input) and where
// they go (OpenGL 3.3 core into a window or into an off-screen framebuffer). Chosen once at start;
// everything above it (views, app state) does not know which one runs.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

struct ImDrawData;

namespace boomdamp::hmi {

// 8-bit RGBA, rows from the top: what a PNG holds.
struct Image {
  int width_px = 0;
  int height_px = 0;
  std::vector<std::uint8_t> rgba;

  const std::uint8_t* Pixel(int x, int y) const {
    return &rgba[(static_cast<std::size_t>(y) * static_cast<std::size_t>(width_px) +
                  static_cast<std::size_t>(x)) *
                 4];
  }
};

struct BackendOptions {
  int width_px = 1280;
  int height_px = 800;
  std::string title = "boomdamp";
  bool vsync = true;  // window only: throttle to the display rate
};

// Requires a current ImGui context (with its font atlas built) when created; must be destroyed
// before that context is.
class Backend {
 public:
  virtual ~Backend() = default;
  virtual const char* Name() const = 0;
  // GL_RENDERER / GL_VERSION of the context, for logs and for the golden tests' sanity check.
  virtual std::string RendererInfo() const = 0;
  // The platform half of ImGui's frame: display size, framebuffer scale and (window only) the
  // window's input. Call before ImGui::NewFrame(). The caller sets io.DeltaTime.
  virtual void NewFrame() = 0;
  // Clears to clear_rgba and draws `data` (ImGui::GetDrawData() after ImGui::Render()).
  virtual void Render(ImDrawData* data, const float clear_rgba[4]) = 0;
  // Reads back what Render drew (before Present for a window).
  virtual Image ReadPixels() = 0;
  // Window: swap buffers (blocks on vsync). Off-screen: nothing.
  virtual void Present() = 0;
  virtual bool ShouldClose() const = 0;
  // Waits up to timeout_s for input; true if any input event (or a resize) arrived. Off-screen:
  // returns false at once, the caller paces itself.
  virtual bool WaitEvents(double timeout_s) = 0;
  // After the font atlas was rebuilt (e.g. on a resize to another size class).
  virtual void ReloadFonts() = 0;
};

// EGL on Mesa's surfaceless platform, desktop GL 3.3 core, rendering into an FBO. No X server.
std::unique_ptr<Backend> MakeEglBackend(const BackendOptions& options, std::string* error);
// GLFW window with an OpenGL 3.3 core context.
std::unique_ptr<Backend> MakeGlfwBackend(const BackendOptions& options, std::string* error);

}  // namespace boomdamp::hmi
