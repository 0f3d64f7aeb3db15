#include "nn/image_preprocess.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <vector>

namespace cow::nn {
namespace {

const std::filesystem::path kFixtures = COW_CLIP_FIXTURES;

std::vector<char> readBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in.good()) << path;
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// PIL's results (tests/data/clip/make_text_image_fixtures.py), exact after the uint8 resize.
TEST(ImagePreprocess, MatchesPil) {
  std::ifstream in(kFixtures / "preprocess-cases.json");
  ASSERT_TRUE(in.good());
  const nlohmann::json cases = nlohmann::json::parse(in);
  ASSERT_EQ(cases.size(), 5u);
  for (const auto& c : cases) {
    SCOPED_TRACE(c.at("name").get<std::string>());
    const auto width = c.at("width").get<int32_t>();
    const auto height = c.at("height").get<int32_t>();
    const auto size = c.at("size").get<int32_t>();
    const std::vector<char> input = readBytes(kFixtures / c.at("input").get<std::string>());
    ASSERT_EQ(input.size(), static_cast<size_t>(width) * height * 3);
    const std::vector<char> expected_bytes =
        readBytes(kFixtures / c.at("output").get<std::string>());
    ASSERT_EQ(expected_bytes.size(), static_cast<size_t>(3) * size * size * sizeof(float));
    std::vector<float> expected(expected_bytes.size() / sizeof(float));
    std::memcpy(expected.data(), expected_bytes.data(), expected_bytes.size());

    const std::span<const uint8_t> rgb(reinterpret_cast<const uint8_t*>(input.data()),
                                       input.size());
    std::vector<float> out(expected.size());
    if (c.at("region").is_null()) {
      clipPreprocess(rgb, width, height, size, out);
    } else {
      const std::vector<int32_t> r = c.at("region").get<std::vector<int32_t>>();
      clipPreprocess(rgb, width, height, PixelRect{r[0], r[1], r[2], r[3]}, size, out);
    }
    float max_diff = 0.0f;
    for (size_t i = 0; i < out.size(); ++i)
      max_diff = std::max(max_diff, std::fabs(out[i] - expected[i]));
    EXPECT_LE(max_diff, 1e-5f);
    EXPECT_EQ(max_diff, 0.0f);  // same uint8 pixels, same float operations
  }
}

TEST(ImagePreprocess, UniformImageStaysUniform) {
  const int32_t w = 50, h = 30, size = 16;
  std::vector<uint8_t> rgb(static_cast<size_t>(w) * h * 3);
  for (size_t i = 0; i < rgb.size(); ++i)
    rgb[i] = static_cast<uint8_t>(i % 3 == 0 ? 200 : i % 3 == 1 ? 0 : 255);
  std::vector<float> out(3 * size * size);
  clipPreprocess(rgb, w, h, size, out);
  const uint8_t values[3] = {200, 0, 255};
  for (int c = 0; c < 3; ++c) {
    const float v = (values[c] / 255.0f - kClipMean[c]) / kClipStd[c];
    for (int i = 0; i < size * size; ++i) ASSERT_EQ(out[c * size * size + i], v);
  }
}

// A region is the same as preprocessing the cropped pixels; outside the image is black.
TEST(ImagePreprocess, RegionEqualsCroppedImage) {
  const int32_t w = 40, h = 36;
  std::vector<uint8_t> rgb(static_cast<size_t>(w) * h * 3);
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>((i * 37) % 251);
  const PixelRect region{5, 7, 21, 17};
  std::vector<uint8_t> crop;
  for (int32_t y = region.y; y < region.y + region.height; ++y) {
    for (int32_t x = region.x; x < region.x + region.width; ++x) {
      for (int c = 0; c < 3; ++c) crop.push_back(rgb[(static_cast<size_t>(y) * w + x) * 3 + c]);
    }
  }
  std::vector<float> a(3 * 12 * 12), b(a.size());
  clipPreprocess(rgb, w, h, region, 12, a);
  clipPreprocess(crop, region.width, region.height, 12, b);
  EXPECT_EQ(a, b);

  // Half outside: as if padded with zeros.
  const PixelRect outside{w - 10, h - 10, 20, 20};
  std::vector<uint8_t> padded(20 * 20 * 3, 0);
  for (int32_t y = 0; y < 10; ++y) {
    for (int32_t x = 0; x < 10; ++x) {
      for (int c = 0; c < 3; ++c) {
        padded[(static_cast<size_t>(y) * 20 + x) * 3 + c] =
            rgb[(static_cast<size_t>(outside.y + y) * w + outside.x + x) * 3 + c];
      }
    }
  }
  clipPreprocess(rgb, w, h, outside, 12, a);
  clipPreprocess(padded, 20, 20, 12, b);
  EXPECT_EQ(a, b);
}

}  // namespace
}  // namespace cow::nn
