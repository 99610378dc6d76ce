// The few GL calls the backends make themselves (ImGui's OpenGL3 renderer loads its own).
// Declared through GLVND's libOpenGL, which dispatches to whichever context is current, EGL or
// GLX alike, so both backends share this code.
#pragma once

#define GL_GLEXT_PROTOTYPES 1
#include <GL/glcorearb.h>

#include <string>

#include "backend.hpp"

namespace boomdamp::hmi::gl {

// "renderer | version" of the current context.
std::string ContextInfo();
// Reads the currently bound read framebuffer (its colour buffer) into an image, rows from the top.
Image ReadFramebuffer(int width_px, int height_px);

// An RGBA8 colour renderbuffer in a framebuffer object: the off-screen target.
class OffscreenTarget {
 public:
  OffscreenTarget() = default;
  OffscreenTarget(const OffscreenTarget&) = delete;
  OffscreenTarget& operator=(const OffscreenTarget&) = delete;
  ~OffscreenTarget();
  // Creates or resizes. False (with the GL status in *error) if the FBO is incomplete.
  bool Resize(int width_px, int height_px, std::string* error);
  void Bind() const;
  int width_px() const { return width_px_; }
  int height_px() const { return height_px_; }

 private:
  GLuint fbo_ = 0;
  GLuint colour_ = 0;
  int width_px_ = 0;
  int height_px_ = 0;
};

}  // namespace boomdamp::hmi::gl
