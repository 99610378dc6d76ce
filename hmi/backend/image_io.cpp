// libstb-dev ships stb_image and stb_image_write compiled into libstb.so, so this file only
// includes the declarations: defining STB_IMAGE_WRITE_IMPLEMENTATION here as well would put a
// second copy of the same functions into our binary.
#include "image_io.hpp"

#include <stb/stb_image.h>
#include <stb/stb_image_write.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>

namespace boomdamp::hmi {

bool WritePng(const std::string& path, const Image& image, std::string* error) {
  // Best compression: goldens live in the repository.
  stbi_write_png_compression_level = 9;
  if (stbi_write_png(path.c_str(), image.width_px, image.height_px, 4, image.rgba.data(),
                     image.width_px * 4) == 0) {
    if (error) *error = "cannot write PNG " + path;
    return false;
  }
  return true;
}

bool ReadPng(const std::string& path, Image* image, std::string* error) {
  int w = 0, h = 0, channels = 0;
  unsigned char* data = stbi_load(path.c_str(), &w, &h, &channels, 4);
  if (data == nullptr) {
    if (error) *error = "cannot read PNG " + path + ": " + stbi_failure_reason();
    return false;
  }
  image->width_px = w;
  image->height_px = h;
  image->rgba.assign(data, data + static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 4);
  stbi_image_free(data);
  return true;
}

ImageDiff CompareImages(const Image& expected, const Image& actual, int channel_threshold,
                        Image* diff_image) {
  ImageDiff d;
  d.same_size = expected.width_px == actual.width_px && expected.height_px == actual.height_px;
  d.total_px = static_cast<long>(expected.width_px) * expected.height_px;
  if (!d.same_size) {
    d.differing_px = d.total_px;
    return d;
  }
  if (diff_image != nullptr) *diff_image = expected;
  for (std::size_t i = 0; i < expected.rgba.size(); i += 4) {
    int delta = 0;
    for (std::size_t c = 0; c < 3; ++c) {
      delta = std::max(delta, std::abs(int{expected.rgba[i + c]} - int{actual.rgba[i + c]}));
    }
    d.max_channel_delta = std::max(d.max_channel_delta, delta);
    const bool differs = delta > channel_threshold;
    if (differs) ++d.differing_px;
    if (diff_image != nullptr) {
      std::uint8_t* p = &diff_image->rgba[i];
      if (differs) {
        p[0] = 255, p[1] = 0, p[2] = 255;
      } else {
        for (std::size_t c = 0; c < 3; ++c) p[c] = static_cast<std::uint8_t>(p[c] / 3);
      }
      p[3] = 255;
    }
  }
  return d;
}

}  // namespace boomdamp::hmi
