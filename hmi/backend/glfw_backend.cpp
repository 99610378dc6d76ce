// On a display: a GLFW window with an OpenGL 3.3 core context, swapped on vsync. Input reaches
// ImGui through imgui_impl_glfw; our own callbacks only note *that* something happened, so that
// the frame loop can sleep while nothing does.
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl3.h>
#include <imgui.h>

#include <cstdio>

#include "backend.hpp"
#include "gl.hpp"

namespace boomdamp::hmi {
namespace {

std::string g_glfw_error;

void OnGlfwError(int code, const char* description) {
  g_glfw_error = "GLFW error " + std::to_string(code) + ": " + description;
}

class GlfwBackend final : public Backend {
 public:
  ~GlfwBackend() override {
    if (imgui_ready_) {
      ImGui_ImplOpenGL3_Shutdown();
      ImGui_ImplGlfw_Shutdown();
    }
    if (window_ != nullptr) glfwDestroyWindow(window_);
    if (glfw_ready_) glfwTerminate();
  }

  bool Init(const BackendOptions& options, std::string* error) {
    glfwSetErrorCallback(OnGlfwError);
    if (!glfwInit()) {
      *error = "glfwInit failed (no display?): " + g_glfw_error;
      return false;
    }
    glfw_ready_ = true;
    glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
    glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
    glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
    glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
    window_ = glfwCreateWindow(options.width_px, options.height_px, options.title.c_str(), nullptr,
                               nullptr);
    if (window_ == nullptr) {
      *error = "glfwCreateWindow (OpenGL 3.3 core) failed: " + g_glfw_error;
      return false;
    }
    glfwMakeContextCurrent(window_);
    glfwSwapInterval(options.vsync ? 1 : 0);
    glfwSetWindowUserPointer(window_, this);
    // Installed before ImGui's: imgui_impl_glfw chains to callbacks that were already set.
    glfwSetMouseButtonCallback(window_, [](GLFWwindow* w, int, int, int) { Self(w)->Touched(); });
    glfwSetScrollCallback(window_, [](GLFWwindow* w, double, double) { Self(w)->Touched(); });
    glfwSetKeyCallback(window_, [](GLFWwindow* w, int, int, int, int) { Self(w)->Touched(); });
    glfwSetCharCallback(window_, [](GLFWwindow* w, unsigned) { Self(w)->Touched(); });
    glfwSetWindowFocusCallback(window_, [](GLFWwindow* w, int) { Self(w)->Touched(); });
    glfwSetCursorEnterCallback(window_, [](GLFWwindow* w, int) { Self(w)->Touched(); });
    // 1.86's backend polls the cursor and sets no position callback, so this one is ours alone.
    glfwSetCursorPosCallback(window_, [](GLFWwindow* w, double, double) { Self(w)->Touched(); });
    glfwSetFramebufferSizeCallback(window_, [](GLFWwindow* w, int, int) { Self(w)->Touched(); });
    glfwSetWindowRefreshCallback(window_, [](GLFWwindow* w) { Self(w)->Touched(); });
    if (!ImGui_ImplGlfw_InitForOpenGL(window_, true) ||
        !ImGui_ImplOpenGL3_Init("#version 330 core")) {
      *error = "ImGui GLFW/OpenGL3 backend init failed";
      return false;
    }
    imgui_ready_ = true;
    return true;
  }

  const char* Name() const override { return "glfw"; }
  std::string RendererInfo() const override { return gl::ContextInfo(); }

  void NewFrame() override {
    ImGui_ImplOpenGL3_NewFrame();
    // Sets DisplaySize and input, and DeltaTime from its own clock, which the caller overrides.
    ImGui_ImplGlfw_NewFrame();
  }

  void Render(ImDrawData* data, const float clear_rgba[4]) override {
    glfwGetFramebufferSize(window_, &fb_width_px_, &fb_height_px_);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    glViewport(0, 0, fb_width_px_, fb_height_px_);
    glClearColor(clear_rgba[0], clear_rgba[1], clear_rgba[2], clear_rgba[3]);
    glClear(GL_COLOR_BUFFER_BIT);
    ImGui_ImplOpenGL3_RenderDrawData(data);
  }

  Image ReadPixels() override {
    glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
    glReadBuffer(GL_BACK);
    return gl::ReadFramebuffer(fb_width_px_, fb_height_px_);
  }

  void Present() override { glfwSwapBuffers(window_); }
  bool ShouldClose() const override { return glfwWindowShouldClose(window_) != 0; }

  bool WaitEvents(double timeout_s) override {
    touched_ = false;
    if (timeout_s > 0) {
      glfwWaitEventsTimeout(timeout_s);
    } else {
      glfwPollEvents();
    }
    return touched_;
  }

  void ReloadFonts() override {
    ImGui_ImplOpenGL3_DestroyFontsTexture();
    ImGui_ImplOpenGL3_CreateFontsTexture();
  }

 private:
  static GlfwBackend* Self(GLFWwindow* w) {
    return static_cast<GlfwBackend*>(glfwGetWindowUserPointer(w));
  }
  void Touched() { touched_ = true; }

  GLFWwindow* window_ = nullptr;
  bool glfw_ready_ = false;
  bool imgui_ready_ = false;
  bool touched_ = false;
  int fb_width_px_ = 0;
  int fb_height_px_ = 0;
};

}  // namespace

std::unique_ptr<Backend> MakeGlfwBackend(const BackendOptions& options, std::string* error) {
  auto backend = std::make_unique<GlfwBackend>();
  if (!backend->Init(options, error)) return nullptr;
  return backend;
}

}  // namespace boomdamp::hmi
