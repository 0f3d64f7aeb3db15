#include "nn/image_preprocess.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "engine/error.hpp"

namespace cow::nn {
namespace {

// Filter weights are fixed point with 22 fractional bits, as PIL's 8-bit resampler: the
// rounding of each pass to uint8 is then exactly PIL's.
constexpr int kPrecisionBits = 22;

// The bicubic kernel with a = -0.5 (support 2).
double cubic(double x) {
  constexpr double a = -0.5;
  x = std::fabs(x);
  if (x < 1.0) return ((a + 2.0) * x - (a + 3.0)) * x * x + 1.0;
  if (x < 2.0) return (((x - 5.0) * x + 8.0) * x - 4.0) * a;
  return 0.0;
}

// The taps of one output pixel along one axis.
struct Taps {
  int32_t first = 0;
  std::vector<int32_t> weights;
};

// Antialiased resampling from `in` to `out` samples: when shrinking, the kernel is stretched by
// the scale so that every input sample contributes; weights are normalized per output sample.
// Only outputs [begin, end) are computed.
std::vector<Taps> taps(int32_t in, int32_t out, int32_t begin, int32_t end) {
  const double scale = static_cast<double>(in) / out;
  const double filter_scale = std::max(scale, 1.0);
  const double support = 2.0 * filter_scale;
  std::vector<Taps> result;
  std::vector<double> w;
  for (int32_t o = begin; o < end; ++o) {
    const double center = (o + 0.5) * scale;
    // Truncation toward zero, then clamping, as the reference computes the window.
    const int32_t lo = std::max(static_cast<int32_t>(center - support + 0.5), 0);
    const int32_t hi = std::min(static_cast<int32_t>(center + support + 0.5), in);
    w.assign(static_cast<size_t>(std::max(hi - lo, 0)), 0.0);
    double total = 0.0;
    for (int32_t k = 0; k < hi - lo; ++k) {
      w[k] = cubic((k + lo - center + 0.5) / filter_scale);
      total += w[k];
    }
    Taps t;
    t.first = lo;
    t.weights.resize(w.size());
    for (size_t k = 0; k < w.size(); ++k) {
      const double v = (total != 0.0 ? w[k] / total : w[k]) * (1 << kPrecisionBits);
      t.weights[k] = static_cast<int32_t>(v < 0.0 ? v - 0.5 : v + 0.5);
    }
    result.push_back(std::move(t));
  }
  return result;
}

uint8_t roundToByte(int64_t acc) {
  const int64_t v = (acc + (int64_t{1} << (kPrecisionBits - 1))) >> kPrecisionBits;
  return static_cast<uint8_t>(std::clamp<int64_t>(v, 0, 255));
}

// An RGB uint8 image: rows of `stride` bytes.
struct View {
  const uint8_t* rgb = nullptr;
  int32_t width = 0, height = 0;
  size_t stride = 0;
};

void preprocess(const View& image, int32_t size, std::span<float> out) {
  COW_ASSERT(size > 0 && image.width > 0 && image.height > 0);
  COW_ASSERT(out.size() == static_cast<size_t>(3) * size * size);
  // Short side to `size`, the long side scaled and truncated (torchvision's Resize(int)).
  int32_t w = image.width, h = image.height;
  const int32_t short_side = std::min(w, h), long_side = std::max(w, h);
  if (short_side != size) {
    const auto scaled = static_cast<int32_t>(static_cast<double>(size) * long_side / short_side);
    w = image.width <= image.height ? size : scaled;
    h = image.width <= image.height ? scaled : size;
  }
  // Centre crop, Python's round() (half to even) on the offset.
  const auto left = static_cast<int32_t>(std::nearbyint((w - size) / 2.0));
  const auto top = static_cast<int32_t>(std::nearbyint((h - size) / 2.0));
  COW_ASSERT(left >= 0 && top >= 0);

  // Only the output pixels inside the crop are computed: the separable passes are independent
  // per output pixel. Horizontal pass first (on the input rows the vertical pass reads).
  const bool resize_x = w != image.width, resize_y = h != image.height;
  const std::vector<Taps> tx =
      resize_x ? taps(image.width, w, left, left + size) : std::vector<Taps>{};
  const std::vector<Taps> ty =
      resize_y ? taps(image.height, h, top, top + size) : std::vector<Taps>{};
  int32_t row_lo = top, row_hi = top + size;  // input rows needed
  if (resize_y) {
    row_lo = ty.front().first;
    row_hi = 0;
    for (const Taps& t : ty) {
      row_lo = std::min(row_lo, t.first);
      row_hi = std::max(row_hi, t.first + static_cast<int32_t>(t.weights.size()));
    }
  }
  const int32_t rows = row_hi - row_lo;
  std::vector<uint8_t> horizontal(static_cast<size_t>(rows) * size * 3);
  for (int32_t r = 0; r < rows; ++r) {
    const uint8_t* src = image.rgb + static_cast<size_t>(row_lo + r) * image.stride;
    uint8_t* dst = horizontal.data() + static_cast<size_t>(r) * size * 3;
    for (int32_t x = 0; x < size; ++x) {
      if (!resize_x) {
        std::copy_n(src + static_cast<size_t>(left + x) * 3, 3, dst + x * 3);
        continue;
      }
      const Taps& t = tx[x];
      int64_t acc[3] = {0, 0, 0};
      for (size_t k = 0; k < t.weights.size(); ++k) {
        const uint8_t* p = src + (t.first + k) * 3;
        for (int c = 0; c < 3; ++c) acc[c] += int64_t{p[c]} * t.weights[k];
      }
      for (int c = 0; c < 3; ++c) dst[x * 3 + c] = roundToByte(acc[c]);
    }
  }

  const size_t plane = static_cast<size_t>(size) * size;
  for (int32_t y = 0; y < size; ++y) {
    for (int32_t x = 0; x < size; ++x) {
      uint8_t v[3];
      if (!resize_y) {
        std::copy_n(horizontal.data() + (static_cast<size_t>(y) * size + x) * 3, 3, v);
      } else {
        const Taps& t = ty[y];
        int64_t acc[3] = {0, 0, 0};
        for (size_t k = 0; k < t.weights.size(); ++k) {
          const uint8_t* p =
              horizontal.data() + ((t.first - row_lo + k) * static_cast<size_t>(size) + x) * 3;
          for (int c = 0; c < 3; ++c) acc[c] += int64_t{p[c]} * t.weights[k];
        }
        for (int c = 0; c < 3; ++c) v[c] = roundToByte(acc[c]);
      }
      // ToTensor then Normalize, in float as the reference does.
      for (int c = 0; c < 3; ++c) {
        out[c * plane + static_cast<size_t>(y) * size + x] =
            (static_cast<float>(v[c]) / 255.0f - kClipMean[c]) / kClipStd[c];
      }
    }
  }
}

}  // namespace

void clipPreprocess(std::span<const uint8_t> rgb, int32_t width, int32_t height, int32_t size,
                    std::span<float> out) {
  clipPreprocess(rgb, width, height, PixelRect{0, 0, width, height}, size, out);
}

void clipPreprocess(std::span<const uint8_t> rgb, int32_t width, int32_t height, PixelRect region,
                    int32_t size, std::span<float> out) {
  COW_ASSERT(width > 0 && height > 0);
  COW_ASSERT(rgb.size() == static_cast<size_t>(width) * height * 3);
  COW_ASSERT(region.width > 0 && region.height > 0);
  const size_t stride = static_cast<size_t>(width) * 3;
  if (region.x >= 0 && region.y >= 0 && region.x + region.width <= width &&
      region.y + region.height <= height) {
    const uint8_t* origin = rgb.data() + region.y * stride + static_cast<size_t>(region.x) * 3;
    return preprocess(View{origin, region.width, region.height, stride}, size, out);
  }
  // As PIL's crop: pixels of the region outside the image are black.
  std::vector<uint8_t> padded(static_cast<size_t>(region.width) * region.height * 3, 0);
  for (int32_t y = 0; y < region.height; ++y) {
    const int32_t sy = region.y + y;
    if (sy < 0 || sy >= height) continue;
    const int32_t x0 = std::max(region.x, 0), x1 = std::min(region.x + region.width, width);
    if (x0 >= x1) continue;
    std::copy_n(rgb.data() + (static_cast<size_t>(sy) * width + x0) * 3, (x1 - x0) * 3,
                padded.data() + (static_cast<size_t>(y) * region.width + (x0 - region.x)) * 3);
  }
  preprocess(
      View{padded.data(), region.width, region.height, static_cast<size_t>(region.width) * 3}, size,
      out);
}

}  // namespace cow::nn
