// Off-screen: EGL on Mesa's surfaceless platform (no X server, no GPU needed: llvmpipe renders),
// a desktop OpenGL 3.3 core context and an FBO as the render target.
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <backends/imgui_impl_opengl3.h>
#include <imgui.h>

#include <cstdio>

#include "backend.hpp"
#include "gl.hpp"

namespace boomdamp::hmi {
namespace {

std::string EglError(const char* what) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "%s failed (EGL error 0x%04X)", what,
                static_cast<unsigned>(eglGetError()));
  return buf;
}

class EglBackend final : public Backend {
 public:
  ~EglBackend() override {
    if (imgui_ready_) ImGui_ImplOpenGL3_Shutdown();
    target_.reset();  // GL objects die while the context is still current
    if (display_ != EGL_NO_DISPLAY) {
      eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      if (context_ != EGL_NO_CONTEXT) eglDestroyContext(display_, context_);
      eglTerminate(display_);
    }
  }

  bool Init(const BackendOptions& options, std::string* error) {
    width_px_ = options.width_px;
    height_px_ = options.height_px;
    auto get_platform_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
        eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (get_platform_display == nullptr) {
      *error = "EGL has no eglGetPlatformDisplayEXT (EGL_EXT_platform_base)";
      return false;
    }
    display_ = get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    if (display_ == EGL_NO_DISPLAY) {
      *error = EglError("eglGetPlatformDisplayEXT(EGL_PLATFORM_SURFACELESS_MESA)");
      return false;
    }
    EGLint major = 0, minor = 0;
    if (!eglInitialize(display_, &major, &minor)) {
      *error = EglError("eglInitialize");
      display_ = EGL_NO_DISPLAY;
      return false;
    }
    const EGLint config_attribs[] = {EGL_SURFACE_TYPE,
                                     EGL_PBUFFER_BIT,
                                     EGL_RENDERABLE_TYPE,
                                     EGL_OPENGL_BIT,
                                     EGL_RED_SIZE,
                                     8,
                                     EGL_GREEN_SIZE,
                                     8,
                                     EGL_BLUE_SIZE,
                                     8,
                                     EGL_ALPHA_SIZE,
                                     8,
                                     EGL_NONE};
    EGLConfig config = nullptr;
    EGLint n = 0;
    if (!eglChooseConfig(display_, config_attribs, &config, 1, &n) || n < 1) {
      *error = EglError("eglChooseConfig (pbuffer, OpenGL, RGBA8)");
      return false;
    }
    if (!eglBindAPI(EGL_OPENGL_API)) {
      *error = EglError("eglBindAPI(EGL_OPENGL_API)");
      return false;
    }
    const EGLint context_attribs[] = {EGL_CONTEXT_MAJOR_VERSION,
                                      3,
                                      EGL_CONTEXT_MINOR_VERSION,
                                      3,
                                      EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                      EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                      EGL_NONE};
    context_ = eglCreateContext(display_, config, EGL_NO_CONTEXT, context_attribs);
    if (context_ == EGL_NO_CONTEXT) {
      *error = EglError("eglCreateContext (OpenGL 3.3 core)");
      return false;
    }
    // No surface at all (EGL_KHR_surfaceless_context): we only ever draw into our FBO.
    if (!eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_)) {
      *error = EglError("eglMakeCurrent (surfaceless)");
      return false;
    }
    target_ = std::make_unique<gl::OffscreenTarget>();
    if (!target_->Resize(width_px_, height_px_, error)) return false;
    if (!ImGui_ImplOpenGL3_Init("#version 330 core")) {
      *error = "ImGui_ImplOpenGL3_Init failed";
      return false;
    }
    imgui_ready_ = true;
    ImGui::GetIO().BackendPlatformName = "boomdamp_egl_offscreen";
    return true;
  }

  const char* Name() const override { return "egl"; }
  std::string RendererInfo() const override { return gl::ContextInfo(); }

  void NewFrame() override {
    ImGuiIO& io = ImGui::GetIO();
    io.DisplaySize = ImVec2(static_cast<float>(width_px_), static_cast<float>(height_px_));
    io.DisplayFramebufferScale = ImVec2(1, 1);
    ImGui_ImplOpenGL3_NewFrame();
  }

  void Render(ImDrawData* data, const float clear_rgba[4]) override {
    target_->Bind();
    glViewport(0, 0, width_px_, height_px_);
    glClearColor(clear_rgba[0], clear_rgba[1], clear_rgba[2], clear_rgba[3]);
    glClear(GL_COLOR_BUFFER_BIT);
    ImGui_ImplOpenGL3_RenderDrawData(data);
  }

  Image ReadPixels() override {
    target_->Bind();
    return gl::ReadFramebuffer(width_px_, height_px_);
  }

  // Off-screen there is no display to wait for; finishing makes a frame's cost measurable.
  void Present() override { glFinish(); }
  bool ShouldClose() const override { return false; }
  bool WaitEvents(double) override { return false; }
  void ReloadFonts() override {
    ImGui_ImplOpenGL3_DestroyFontsTexture();
    ImGui_ImplOpenGL3_CreateFontsTexture();
  }

 private:
  EGLDisplay display_ = EGL_NO_DISPLAY;
  EGLContext context_ = EGL_NO_CONTEXT;
  std::unique_ptr<gl::OffscreenTarget> target_;
  int width_px_ = 0;
  int height_px_ = 0;
  bool imgui_ready_ = false;
};

}  // namespace

std::unique_ptr<Backend> MakeEglBackend(const BackendOptions& options, std::string* error) {
  auto backend = std::make_unique<EglBackend>();
  if (!backend->Init(options, error)) return nullptr;
  return backend;
}

}  // namespace boomdamp::hmi
