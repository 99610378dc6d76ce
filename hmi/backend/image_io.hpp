// PNG in and out (stb from libstb-dev), and the pixel comparison the golden tests use.
#pragma once

#include <string>

#include "backend.hpp"

namespace boomdamp::hmi {

bool WritePng(const std::string& path, const Image& image, std::string* error);
bool ReadPng(const std::string& path, Image* image, std::string* error);

struct ImageDiff {
  bool same_size = false;
  long differing_px = 0;  // pixels where any channel differs by more than the threshold
  long total_px = 0;
  int max_channel_delta = 0;
  double DifferingFraction() const {
    return total_px > 0 ? static_cast<double>(differing_px) / static_cast<double>(total_px) : 1.0;
  }
};

// Compares RGB (alpha ignored: snapshots are opaque). If `diff_image` is given it gets the
// expected image dimmed to a third, with each differing pixel painted magenta.
ImageDiff CompareImages(const Image& expected, const Image& actual, int channel_threshold,
                        Image* diff_image);

}  // namespace boomdamp::hmi
