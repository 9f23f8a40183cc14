#pragma once
// Raster images for the report: an RGB image, PNG encoding and decoding (libpng) and base64, so
// that a picture too dense for vector drawing (a void label grid) goes into an SVG as a PNG.
#include <cstdint>
#include <string>
#include <vector>

namespace grainlab {

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  // row-major from the top row, 3 bytes per pixel
  void resize(int w, int h, std::uint8_t fill = 255) {
    width = w;
    height = h;
    rgb.assign(static_cast<std::size_t>(w) * h * 3, fill);
  }
  std::uint8_t* at(int x, int y) { return rgb.data() + (static_cast<std::size_t>(y) * width + x) * 3; }
  const std::uint8_t* at(int x, int y) const { return rgb.data() + (static_cast<std::size_t>(y) * width + x) * 3; }
};

// PNG file bytes of the image (8-bit RGB).
std::string encode_png(const Image& img);
// The image in PNG bytes (any colour type and depth, converted to 8-bit RGB; alpha is composited
// on white). RunError when the bytes are not a PNG.
Image decode_png(const std::string& bytes);

std::string base64(const std::string& bytes);

}  // namespace grainlab
