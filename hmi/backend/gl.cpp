#include "gl.hpp"

#include <cstring>

namespace boomdamp::hmi::gl {

std::string ContextInfo() {
  const auto* renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  const auto* version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
  return std::string(renderer ? renderer : "?") + " | " + (version ? version : "?");
}

Image ReadFramebuffer(int width_px, int height_px) {
  Image img;
  img.width_px = width_px;
  img.height_px = height_px;
  const std::size_t row = static_cast<std::size_t>(width_px) * 4;
  std::vector<std::uint8_t> bottom_up(row * static_cast<std::size_t>(height_px));
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width_px, height_px, GL_RGBA, GL_UNSIGNED_BYTE, bottom_up.data());
  // GL's origin is bottom-left, an image's is top-left.
  img.rgba.resize(bottom_up.size());
  for (int y = 0; y < height_px; ++y) {
    std::memcpy(&img.rgba[static_cast<std::size_t>(y) * row],
                &bottom_up[static_cast<std::size_t>(height_px - 1 - y) * row], row);
  }
  // The clear colour and ImGui's blending leave alpha below 1 in places; a screenshot is opaque.
  for (std::size_t i = 3; i < img.rgba.size(); i += 4) img.rgba[i] = 255;
  return img;
}

OffscreenTarget::~OffscreenTarget() {
  if (colour_ != 0) glDeleteRenderbuffers(1, &colour_);
  if (fbo_ != 0) glDeleteFramebuffers(1, &fbo_);
}

bool OffscreenTarget::Resize(int width_px, int height_px, std::string* error) {
  if (fbo_ != 0 && width_px == width_px_ && height_px == height_px_) return true;
  if (fbo_ == 0) {
    glGenFramebuffers(1, &fbo_);
    glGenRenderbuffers(1, &colour_);
  }
  glBindRenderbuffer(GL_RENDERBUFFER, colour_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width_px, height_px);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, colour_);
  const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  if (status != GL_FRAMEBUFFER_COMPLETE) {
    if (error) *error = "framebuffer incomplete (status 0x" + std::to_string(status) + ")";
    return false;
  }
  width_px_ = width_px;
  height_px_ = height_px;
  return true;
}

void OffscreenTarget::Bind() const { glBindFramebuffer(GL_FRAMEBUFFER, fbo_); }

}  // namespace boomdamp::hmi::gl
