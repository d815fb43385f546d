#pragma once
// 8-bit RGB images and PNG files (libpng).
#include <cstdint>
#include <string>
#include <vector>

#include "io/output_path.h"

namespace flow4d::io {

struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // row-major, 3 bytes per pixel
  Image() = default;
  Image(int w, int h, uint8_t r = 0, uint8_t g = 0, uint8_t b = 0);
  uint8_t* at(int x, int y) { return &rgb[(size_t(y) * width + x) * 3]; }
  const uint8_t* at(int x, int y) const { return &rgb[(size_t(y) * width + x) * 3]; }
};

void write_png(const std::string& path, const Image& image, Existing existing);
Image read_png(const std::string& path);

}  // namespace flow4d::io
