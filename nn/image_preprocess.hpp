// CLIP's image preprocessing, as its reference pipeline does it with PIL: bicubic resize of the
// short side to `size` (PIL's antialiased bicubic, a = -0.5), centre crop size x size, scale to
// [0, 1], normalize with CLIP's mean and std. Input is [H, W, 3] uint8 RGB; output [3, size, size].
#pragma once

#include <cstdint>
#include <span>

namespace cow::nn {

inline constexpr float kClipMean[3] = {0.48145466f, 0.4578275f, 0.40821073f};
inline constexpr float kClipStd[3] = {0.26862954f, 0.26130258f, 0.27577711f};

struct PixelRect {
  int32_t x = 0, y = 0, width = 0, height = 0;
};

// The whole image.
void clipPreprocess(std::span<const uint8_t> rgb, int32_t width, int32_t height, int32_t size,
                    std::span<float> out);
// A sub-rectangle of the image, as if it had been cropped out first (k-Patch's crops).
void clipPreprocess(std::span<const uint8_t> rgb, int32_t width, int32_t height, PixelRect region,
                    int32_t size, std::span<float> out);

}  // namespace cow::nn
