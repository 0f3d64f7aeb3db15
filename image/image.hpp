// Images as the engine holds them: RGB8, row 0 at the top. One decoder for image files (the
// CLIP commands' inputs) and image bytes (catalog textures), so both refuse the same inputs.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string_view>
#include <vector>

namespace cow {

struct RgbImage {
  int32_t width = 0, height = 0;
  std::vector<uint8_t> rgb;  // [Size: height * width * 3]
  bool empty() const { return rgb.empty(); }
};

// Decodes PNG, JPEG, BMP or PNM bytes. An empty image for any other format, for bytes the
// decoder cannot read, and for a header claiming more than 64 MP (checked before decoding: a
// header claiming 100000 x 100000 pixels allocates nothing). An image with a side longer than
// `max_side` (0: no limit) is scaled down, area-averaged, to fit.
RgbImage decodeImage(std::string_view bytes, int32_t max_side = 0);

// PNG bytes of an RGB8 image (lossless: decodeImage gives it back).
std::vector<uint8_t> encodePng(const RgbImage& image);

// An image file, decoded by decodeImage. Throws cow::Error(path, ...) for a missing file or
// one it refuses.
RgbImage readImage(const std::filesystem::path& path);

}  // namespace cow
